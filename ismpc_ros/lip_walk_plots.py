"""Plots of a LIP walk (ismpc lip-walk): top view and time series."""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ismpc_ros.lip_plots import box_corners  # noqa: E402

SOLE = (0.08, 0.044)  # NAO sole half sizes [m]


def plot_walk(directory, log, title: str) -> None:
    """Write top_view.png and time_series.png of a LipWalkLog into directory."""
    directory = Path(directory)
    fig, ax = plt.subplots(figsize=(8, 6))
    for side, x, y, yaw, _ in log.landed:
        colour = 'tab:blue' if side == 0 else 'tab:red'
        c = box_corners((x, y), yaw, SOLE)
        ax.fill(c[:, 0], c[:, 1], fill=False, edgecolor=colour, lw=0.8)
        s = box_corners((x, y), yaw, (0.01, 0.01))
        ax.fill(s[:, 0], s[:, 1], color=colour, alpha=0.3)
    ax.plot(log.zmp[:, 0], log.zmp[:, 1], 'g-', lw=0.8, label='ZMP')
    ax.plot(log.com[:, 0], log.com[:, 1], 'k-', lw=1.2, label='CoM')
    for t, dv in log.pushes:
        i = int(np.searchsorted(log.times, t))
        ax.annotate('', xy=log.com[i] + 0.2 * dv, xytext=log.com[i],
                    arrowprops={'arrowstyle': '->', 'color': 'm'})
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(title, fontsize=9)
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(directory / 'top_view.png', dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    t = log.times
    for i, name in enumerate(('x', 'y')):
        axes[i].plot(t, log.com[:, i], 'k-', label=f'CoM {name}')
        axes[i].plot(t, log.zmp[:, i], 'g-', lw=0.8, label=f'ZMP {name}')
        axes[i].set_ylabel(f'{name} [m]')
        axes[i].legend(loc='best', fontsize=8)
    c, s = np.cos(log.heading), np.sin(log.heading)
    v_fwd = c * log.com_velocity[:, 0] + s * log.com_velocity[:, 1]
    v_lat = -s * log.com_velocity[:, 0] + c * log.com_velocity[:, 1]
    axes[2].plot(t, v_fwd, 'k-', lw=0.8, label='CoM vx (heading frame)')
    axes[2].plot(t, v_lat, 'c-', lw=0.6, label='CoM vy')
    axes[2].plot(t, log.reference[:, 0], 'k--', label='ref vx')
    axes[2].plot(t, log.reference[:, 1], 'c--', label='ref vy')
    axes[2].set_ylabel('[m/s]')
    axes[2].legend(loc='best', fontsize=8)
    axes[3].plot(t, log.heading, 'b-', label='heading')
    axes[3].set_ylabel('[rad]')
    axes[3].set_xlabel('t [s]')
    axes[3].legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(directory / 'time_series.png', dpi=120)
    plt.close(fig)
