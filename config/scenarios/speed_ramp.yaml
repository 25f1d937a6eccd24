description: Fig. 6 - coast-ramp-coast forward speed (steps lengthen within their 0.05 m bound)
duration: 14.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: 0.04}
  - {t: 4.0, vx: 0.06}
  - {t: 5.0, vx: 0.08}
  - {t: 6.0, vx: 0.10}
  - {t: 7.0, vx: 0.12}
  - {t: 8.0, vx: 0.14}
