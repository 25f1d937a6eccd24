description: backwards at 0.05 m/s, then sideways to the left at 0.04 m/s, then stop
duration: 14.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: -0.05}
  - {t: 5.5, vx: 0.0, vy: 0.04}
  - {t: 10.5, vy: 0.0}
