description: Fig. 5 - 0.08 m/s whose direction changes halfway (forward, then diagonal at 45 deg)
duration: 12.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: 0.08}
  - {t: 6.0, vx: 0.0566, vy: 0.0566}
