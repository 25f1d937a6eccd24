description: turning in place at 0.3 rad/s, then stop
duration: 12.0
commands:
  - {t: 0.0, wz: 0.0}
  - {t: 0.5, wz: 0.3}
  - {t: 9.0, wz: 0.0}
