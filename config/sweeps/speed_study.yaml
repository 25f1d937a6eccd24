# `ismpc sweep config/sweeps/speed_study.yaml --out out/speed_study`: a parameter study,
# 12 walks of the robot: commanded forward speed x CoM height of the planner, 8 s each.
description: forward speed x planner CoM height, straight walk
scenario: ../scenarios/straight.yaml
duration: 8.0
axes:
  commands[1].vx: {values: [0.04, 0.08, 0.12]}          # [m/s]
  planner.com_height: {range: [0.23, 0.26], count: 4}   # [m]
metrics: [fell, fall_time, distance, velocity_error, cop_in_support, mpc_tick_p99]
timeout: 300
