# ros__parameters of the lip_plant node (the LIP simulation behind the robot's topics).
# com_height and reference_period must match the planner's planner.com_height and
# planner.sampling_period (`ismpc walk` sets them from the planner configuration).
/**/lip_plant:  # any namespace (rcl wildcard), so namespace:=NS keeps these values
  ros__parameters:
    com_height: 0.26           # [m]
    gravity: 9.81              # [m/s^2]
    integration_period: 0.01   # [s]
    reference_period: 0.01     # [s] the planner's sampling period
    mode: lip                  # lip: integrate on walk/zmp_ref; ideal: follow walk/com_ref
    mass: 5.3                  # [kg] for sim/push
    position_noise: 0.0        # [m] std on walk/com_state
    velocity_noise: 0.0        # [m/s] std on walk/com_state
    seed: 0
    fall_distance: 0.25        # [m] CoM-ZMP distance counted as a fall
