# `ismpc sweep config/sweeps/push_map.yaml --out out/push_map`: the largest survivable push
# of the walking robot (0.08 m/s) per direction and phase of the step, by bisection on the
# force (0.1 s pushes), drawn as a polar map of impulses (push_map.png).
description: push-recovery map of the robot walking at 0.08 m/s, 0.1 s pushes, 8 directions x 3 phases of the left foot's step
scenario: ../scenarios/lateral_push.yaml
duration: 6.0
parameters:
  pushes[0].force[1]: 0.0   # the scenario's own push off
push:
  step_start: 3.85          # [s] a touchdown of the left foot (0.5 s start + 0.1 + 13 x 0.25)
push_map:
  directions: 8             # every 45 deg from 0 (forward); 90 = left = away from the swing foot
  phases: [0.1, 0.5, 0.833]    # of the 0.25 s step: mid double support (0.05 s), early and late single support
  duration: 0.1             # [s]
  max_force: 64.0           # [N]
  tolerance: 2.0            # [N]
metrics: [fell, fall_time, cop_in_support]
timeout: 300
