# `ismpc sweep config/sweeps/lateral_push_grid.yaml --out out/lateral_push_grid`:
# 8 walks of the robot (about 1 min on 2 cores): lateral pushes of 0.1 s in the middle of the
# left foot's single support while walking at 0.08 m/s, 4 forces x 2 directions.
description: lateral push force x direction, mid left single support, 0.08 m/s
scenario: ../scenarios/lateral_push.yaml   # walk at 0.08 m/s from 0.5 s (its own 10 N push
duration: 6.0                              # at 4.1 s is replaced below), 6 s simulated
parameters:
  pushes[0].force[1]: 0.0                  # the scenario's own push off
axes:
  push.force: {values: [10.0, 20.0, 30.0, 40.0]}   # [N]
  push.direction: {values: [90.0, 270.0]}          # [deg] +y (left, away from the swing
                                                   # foot) and -y (towards it)
push:
  step_start: 3.85     # [s] a touchdown of the left foot: 0.5 s start + 0.1 s + 13 x 0.25 s
  phase: 0.667         # fraction of the 0.25 s step: 0.2 ends double support; 0.667 = 4.02 s
  duration: 0.1        # [s]
metrics: [fell, fall_time, distance, velocity_error, cop_in_support, mpc_tick_p99]
timeout: 300           # [s] of wall time per point
