description: walking a circle (vx 0.06 m/s, wz 0.2 rad/s)
duration: 16.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: 0.06, wz: 0.2}
