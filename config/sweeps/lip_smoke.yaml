# `ismpc sweep config/sweeps/lip_smoke.yaml --out out/lip_smoke`: 4 short walks on the LIP
# plant (seconds): the quickest check that sweeps work on a machine.
description: LIP plant, lateral push force x seed
scenario: ../scenarios/lateral_push.yaml
plant: lip
duration: 5.0
axes:
  pushes[0].force[1]: {values: [-10.0, -20.0]}   # [N] the scenario's own push, at 4.1 s
  seed: {values: [0, 1]}
metrics: [fell, fall_time, distance, velocity_error, mpc_fallbacks]
timeout: 120
