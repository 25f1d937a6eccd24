# ros__parameters of the gait_planner node closed on the LIP plant (plant:=lip, ismpc walk
# --plant lip, launch/lip_sim.graph.yaml; ismpc_ros.suite.config.planner_file('lip')). Same format
# and keys as gait_planner.yaml (the robot's); it differs in four places, three the paper's loop
# (and in the sole: the robot's file has the measured NAO sole, 88.8 mm wide, its centres
# 111 mm apart standing; here the planner's defaults, 88 mm and 100 mm):
# - state feedback 1: the LIP plant is the planner's own model, exactly, so the measured state
#   is fed back every tick (the paper's Sect. V loop). The robot's file feeds back a disturbance
#   instead (feedback_mode: disturbance) because its kinematic whole-body controller lags the
#   reference a few cycles; the LIP does not lag, and with feedback 0 the plan would never see
#   a push or the loop delay (it falls under rclpy). The robot's file also has its own timing
#   (0.25 s steps), command limits and step box.
# - com_height 0.26 m (the paper's NAO). The robot's 0.25 m keeps the PyBullet NAO's knees and
#   hip rolls off their torque limits, which the LIP does not have. The LIP plant takes its
#   com_height, reference_period and integration_period from this file
#   (ismpc_ros.suite.description.lip_plant_overrides), so the two pendulums cannot differ.
# - the paper's commands: a cmd_vel step reaches the planner as a step (rate limits 0: none) and
#   each axis is saturated alone (velocity_limit_exponent 0), as before the node had either: the
#   LIP walks the box's corners, and the paper's experiments (docs/paper.md) are steps. The
#   robot's file keeps the node defaults, which the PyBullet NAO needs
#   (docs/commands-and-recovery.md); cmd_vel_timeout is the same.
# - wait_for_ready false: the LIP plant has no whole-body node to stand a robot up (walk/ready).
# `ros2 param describe /gait_planner <name>` shows each parameter's range and unit.
/**/gait_planner:  # any namespace (rcl wildcard), so namespace:=NS keeps these values
  ros__parameters:
    frame_id: odom
    state_timeout: 0.05        # [s] an older walk/com_state is stale: hold, do not plan
    prediction_stride: 5       # publish every n-th predicted sample (and the last) on
                               # walk/*_prediction: 1 = all, 5 = every 50 ms
    max_linear_acceleration: 0.0     # no rate limit: the paper's steps (see above)
    max_linear_deceleration: 0.0
    max_angular_acceleration: 0.0
    max_angular_deceleration: 0.0
    velocity_limit_exponent: 0.0     # each axis saturated alone
    wait_for_ready: false      # no whole_body node publishes walk/ready on the LIP plant
    planner:
      sampling_period: 0.01    # [s] the node's timer period (and the LIP plant's steps)
      com_height: 0.26         # [m] the paper's NAO (the LIP plant's height too)
      step_duration: 0.3       # [s]
      double_support_duration: 0.1  # [s]
      horizon_duration: 0.6    # [s] T_h = 2 T_step, S = 2 footsteps (the paper)
      tail: periodic           # periodic (the paper), anticipative or truncated
      # the measured state every tick (the paper's loop), predicted from its stamp to the
      # tick time with the ZMP commanded since (the loop delay under rclpy: 10-20 ms)
      state_feedback_position: 1.0
      state_feedback_velocity: 1.0
      delay_compensation: true
      # no heading feedback: the LIP has no sole to slip on, and no odom to measure it (the
      # robot's file turns a push's yaw back at 1.5/s on the estimator's gyro yaw)
      heading_feedback_gain: 0.0
