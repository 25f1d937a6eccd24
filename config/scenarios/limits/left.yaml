description: 'speed limit left, (vx, vy, wz) = (0.000, 0.100, 0.000) for 10 s from standing, then stop (benchmarks/robot_limits.py --write-scenarios)'
duration: 13.5
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: 0.000, vy: 0.100, wz: 0.000}
  - {t: 10.5, vx: 0.0}
