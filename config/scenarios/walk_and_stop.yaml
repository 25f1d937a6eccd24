description: start from standstill, walk at 0.08 m/s for 6 s, stop (ends standing, feet side by side)
duration: 10.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 1.0, vx: 0.08}
  - {t: 7.0, vx: 0.0}
