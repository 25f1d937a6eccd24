"""Figures of LIP runs (Figs. 2-4 style): x-y plane with footsteps, and x, y over time."""

import matplotlib

matplotlib.use('Agg')
from matplotlib.patches import Polygon  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def box_corners(centre, yaw: float, half_sizes) -> np.ndarray:
    """Corners (4, 2) of a yawed box [m]."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    hx, hy = half_sizes
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return np.asarray(centre) + local @ R.T


def draw_footsteps(ax, centres, yaws, half_sizes, foot_half_sizes=None):
    """ZMP boxes (filled) and, optionally, sole outlines of the footsteps."""
    for c, yaw in zip(centres, yaws):
        ax.add_patch(Polygon(box_corners(c, yaw, half_sizes), closed=True, color='0.75',
                             zorder=1))
        if foot_half_sizes is not None:
            ax.add_patch(Polygon(box_corners(c, yaw, foot_half_sizes), closed=True,
                                 fill=False, ec='0.6', lw=0.6, zorder=1))


def plot_lip_pair(path, runs, title: str):
    """One figure per horizon: each run a row (x-y plane | x(t) | y(t)).

    Args:
        path: output PNG.
        runs: list of (label, log, plan, box_size) with log a RunLog.
        title: figure title.
    """
    fig, axes = plt.subplots(len(runs), 3, figsize=(15, 3.6 * len(runs)), squeeze=False,
                             gridspec_kw={'width_ratios': [2.2, 1, 1]})
    for row, (label, log, plan, box) in enumerate(runs):
        half = (box / 2.0, box / 2.0)
        ax = axes[row, 0]
        t_end = log.times[-1] if log.times.size else 0.0
        used = np.concatenate([[True], plan.touchdowns <= t_end + 0.3])
        draw_footsteps(ax, plan.centres[used][1:], plan.yaws[used][1:], half)
        ax.plot(log.zmp[:, 0], log.zmp[:, 1], color='tab:red', lw=1.0, label='ZMP')
        ax.plot(log.com[:, 0], log.com[:, 1], color='tab:blue', lw=1.4, label='CoM')
        status = 'bounded' if log.diverged_at is None else f'diverged at {log.diverged_at:.2f} s'
        ax.set_title(f'{label}: {status}', fontsize=10)
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.set_aspect('equal', adjustable='datalim')
        ax.legend(loc='upper left', fontsize=8)
        for col, axis_name in ((1, 'x'), (2, 'y')):
            ax = axes[row, col]
            i = col - 1
            half_box = box / 2.0
            ax.fill_between(log.times, log.zmp_centre[:, i] - half_box,
                            log.zmp_centre[:, i] + half_box, color='0.8', step='mid',
                            label='ZMP bounds')
            ax.plot(log.times, log.zmp[:, i], color='tab:red', lw=1.0, label='ZMP')
            ax.plot(log.times, log.com[:, i], color='tab:blue', lw=1.4, label='CoM')
            ax.set_xlabel('t [s]')
            ax.set_ylabel(f'{axis_name} [m]')
            if axis_name == 'y' and log.diverged_at is None:
                lim = max(0.1, float(np.max(np.abs(log.zmp_centre[:, 1]))) * 2.0)
                ax.set_ylim(-lim, lim)
            ax.legend(loc='upper left', fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
