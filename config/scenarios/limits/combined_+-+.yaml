description: 'speed limit combined_+-+, (vx, vy, wz) = (0.160, -0.080, 0.480) for 10 s from standing, then stop (benchmarks/robot_limits.py --write-scenarios)'
duration: 13.5
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: 0.160, vy: -0.080, wz: 0.480}
  - {t: 10.5, vx: 0.0}
