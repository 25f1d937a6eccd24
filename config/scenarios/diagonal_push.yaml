description: a diagonal push (18 N along (+x, +y) for 0.1 s, in single support) that turns the robot on its sole while walking at 0.08 m/s; the heading feedback turns it back
duration: 9.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 0.5, vx: 0.08}
pushes:
  - {t: 4.1, force: [12.73, 12.73, 0.0], duration: 0.1, link: ''}
