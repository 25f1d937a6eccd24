# ros__parameters of the gait_planner node (sim.launch.py, robot.launch.py, ismpc run-graph).
# `ros2 param describe /gait_planner <name>` shows each parameter's range and unit. The planner.*
# parameters are ismpc_core.planner.GaitPlannerConfig's fields (read-only: restart to change).
/**/gait_planner:  # any namespace (rcl wildcard), so namespace:=NS keeps these values
  ros__parameters:
    frame_id: odom
    state_timeout: 0.05        # [s] an older walk/com_state is stale: hold, do not plan
    prediction_stride: 5       # publish every n-th predicted sample (and the last) on
                               # walk/*_prediction: 1 = all, 5 = every 50 ms
    planner:
      sampling_period: 0.01    # [s] the node's timer period
      com_height: 0.26         # [m]
      step_duration: 0.3       # [s]
      double_support_duration: 0.1  # [s]
