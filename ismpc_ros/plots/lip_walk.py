"""Plots of a LIP walk (`ismpc lip-walk`): the same top view and time series as a robot run.

The LIP log becomes an `ismpc_ros.plots.walk.WalkTrace`: the CoM and ZMP of the pendulum, the
footsteps as they became the contact, the command, the planner's status and tick time. The
shaded support region is the planner's ZMP constraint (the contact's square, the hull of both
squares in double support, `ismpc_core.sim.lip_walk.support_extent`). A push on the LIP is a
jump of the CoM velocity: its arrow is the velocity change (m/s), not a force.
"""

import numpy as np

from ismpc_ros.plots.walk import WalkTrace, write_plots
from ismpc_ros.wire.sole import FOOT_LENGTH, FOOT_WIDTH

SOLE = (FOOT_LENGTH / 2, FOOT_WIDTH / 2)  # NAO sole half sizes [m]


def lip_trace(log, title: str) -> WalkTrace:
    """The WalkTrace of an `ismpc_core.sim.lip_walk.LipWalkLog`."""
    pushes = []
    for t, dv in log.pushes:
        i = min(int(np.searchsorted(log.times, t)), len(log.times) - 1)
        dv = np.asarray(dv, dtype=float)[:2]
        pushes.append((t, log.com[i, :2], dv, f'dv {np.hypot(*dv):.2f} m/s at {t:.1f} s'))
    support = getattr(log, 'support', None)
    displacement = float(np.linalg.norm(log.com[-1, :2] - log.com[0, :2]))
    full = (f'{title} - LIP, {log.times[-1] - log.times[0]:.1f} s, CoM moved '
            f'{displacement:.2f} m, {len(log.landed)} footsteps'
            f'{", " + str(len(pushes)) + " push(es)" if pushes else ""}')
    return WalkTrace(
        title=full, t=log.times, com=log.com[:, :2], com_velocity=log.com_velocity[:, :2],
        zmp_t=log.times, zmp=log.zmp[:, :2], heading_t=log.times, heading=log.heading,
        command_t=log.times, command=np.asarray(log.reference, dtype=float),
        footsteps=[tuple(f) for f in log.landed], pushes=pushes,
        support_t=log.times if support is not None else None, support=support,
        support_label='ZMP constraint (contact squares), x / y extent',
        status_t=log.times, status=np.asarray(log.status),
        tick_ms=np.asarray(log.tick_time) * 1e3, sole_half=SOLE)


def plot_walk(directory, log, title: str) -> None:
    """Write top_view.png and time_series.png of a LipWalkLog into directory."""
    write_plots(lip_trace(log, title), directory)
