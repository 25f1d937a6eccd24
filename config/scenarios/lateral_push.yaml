description: Fig. 7 - lateral push (10 N for 0.1 s, towards the swing foot) in left single support while walking at 0.08 m/s
duration: 10.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: 0.08}
pushes:
  - {t: 4.1, force: [0.0, -10.0, 0.0], duration: 0.1, link: ''}
