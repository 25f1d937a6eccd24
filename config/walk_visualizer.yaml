# walk_visualizer: walk/markers (visualization_msgs/MarkerArray) for RViz and Foxglove
/**/walk_visualizer:
  ros__parameters:
    publish_rate: 15.0        # [Hz] on its own timer, never inside the planner's tick
    frame_id: odom
    push_scale: 0.01          # [m/N] push arrow length
    push_min_display: 0.2     # [s] a short push stays visible this long
