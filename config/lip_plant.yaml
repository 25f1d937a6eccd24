# ros__parameters of the lip_plant node (the LIP simulation behind the robot's topics).
# com_height, reference_period and integration_period are not set here: the LIP is the
# planner's model, so every launcher takes them from the planner's parameter file
# (planner.com_height, planner.sampling_period; ismpc_ros.suite.description.lip_plant_overrides).
# A walk/com_ref whose z differs from com_height by more than 1 mm is logged as an error.
/**/lip_plant:  # any namespace (rcl wildcard), so namespace:=NS keeps these values
  ros__parameters:
    gravity: 9.81              # [m/s^2]
    mode: lip                  # lip: integrate on walk/zmp_ref; ideal: follow walk/com_ref
    mass: 5.3                  # [kg] for sim/push
    position_noise: 0.0        # [m] std on walk/com_state
    velocity_noise: 0.0        # [m/s] std on walk/com_state
    measurement_delay: 0.0     # [s] publish walk/com_state this late, stamped then (e.g. 0.02
                               # reproduces rclpy's loop delay in the standalone runtime)
    seed: 0
    fall_distance: 0.25        # [m] CoM-ZMP distance counted as a fall
