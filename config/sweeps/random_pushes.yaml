# `ismpc sweep config/sweeps/random_pushes.yaml --out out/random_pushes [--limit N]`:
# 100 randomised walks of the robot: a push of random force, direction and phase during the
# walk, a random plant seed. How often does it fall?
description: random pushes while walking at 0.08 m/s
scenario: ../scenarios/straight.yaml
duration: 7.0
sampling: random
count: 100
sampling_seed: 0
axes:
  push.force: {range: [5.0, 35.0]}        # [N]
  push.direction: {range: [0.0, 360.0]}   # [deg] in odom (0 = forward, 90 = left)
  push.phase: {range: [0.0, 1.0]}         # of the step after the touchdown at step_start
  seed: {range: [0, 1000]}
push:
  step_start: 4.1      # [s] a touchdown: 1.0 s start + 0.1 s + 12 x 0.25 s
  duration: 0.1        # [s]
metrics: [fell, fall_time, velocity_error, cop_in_support, mpc_tick_p99]
timeout: 300
