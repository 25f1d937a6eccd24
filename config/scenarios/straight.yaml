description: straight walk at 0.08 m/s for 20 s (the paper's NAO speed), then stop
duration: 24.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 1.0, vx: 0.08}
  - {t: 21.0, vx: 0.0}
