"""PNG plots of a run (`ismpc plot DIR`, and `ismpc walk`): top view and time series."""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')  # files only, no display
from matplotlib.patches import Polygon  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
import numpy as np  # noqa: E402

from ismpc_ros.analysis import RunData, foot_corners, landed_footsteps  # noqa: E402

_SIDE_COLOURS = {0: 'tab:blue', 1: 'tab:red'}


def plot_top_view(run: RunData, path: Path) -> Path:
    """Footsteps, CoM path, planned ZMP and measured CoP in the odom xy plane."""
    fig, ax = plt.subplots(figsize=(8, 6))
    for side, x, y, yaw in landed_footsteps(run):
        ax.add_patch(Polygon(foot_corners(x, y, yaw), closed=True, fill=False,
                             edgecolor=_SIDE_COLOURS.get(side, 'grey'), linewidth=1.0))
    com = run.true_com or run.com_state
    if com is not None:
        ax.plot(com.values['position'][:, 0], com.values['position'][:, 1], 'k-', lw=1.5,
                label='CoM')
    if run.zmp_ref is not None:
        ax.plot(run.zmp_ref.values['point'][:, 0], run.zmp_ref.values['point'][:, 1],
                color='tab:green', lw=1.0, label='planned ZMP')
    if run.cop is not None:
        ax.plot(run.cop.values['point'][:, 0], run.cop.values['point'][:, 1], '.',
                color='tab:orange', ms=1.5, label='measured CoP')
    ax.plot([], [], color='tab:blue', label='left foot')
    ax.plot([], [], color='tab:red', label='right foot')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title('top view (odom)')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize='small')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_time_series(run: RunData, path: Path) -> Path:
    """CoM / ZMP / CoP per axis, CoM velocity vs command, and the planner's tick time."""
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    com = run.true_com or run.com_state
    for axis, (ax, name) in enumerate(zip(axes[:2], 'xy')):
        if com is not None:
            ax.plot(com.t, com.values['position'][:, axis], 'k-', lw=1.2, label=f'CoM {name}')
        if run.zmp_ref is not None:
            ax.plot(run.zmp_ref.t, run.zmp_ref.values['point'][:, axis], color='tab:green',
                    lw=1.0, label=f'planned ZMP {name}')
        if run.cop is not None:
            ax.plot(run.cop.t, run.cop.values['point'][:, axis], color='tab:orange', lw=0.8,
                    alpha=0.7, label=f'CoP {name}')
        ax.set_ylabel(f'{name} [m]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize='small')
    ax = axes[2]
    if com is not None:
        ax.plot(com.t, com.values['velocity'][:, 0], lw=1.0, label='CoM vx (odom)')
        ax.plot(com.t, com.values['velocity'][:, 1], lw=1.0, label='CoM vy (odom)')
    if run.cmd_vel is not None:
        for i, label in enumerate(('cmd vx', 'cmd vy', 'cmd wz [rad/s]')):
            ax.step(run.cmd_vel.t, run.cmd_vel.values['command'][:, i], where='post', lw=1.0,
                    ls='--', label=label)
    ax.set_ylabel('velocity [m/s]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize='small')
    ax = axes[3]
    if run.status is not None:
        tick_ms = run.status.values['tick_time'] * 1e3
        ax.plot(run.status.t, tick_ms, lw=0.8, label='tick time')
        ax.plot(run.status.t, run.status.values['solve_time'] * 1e3, lw=0.8, label='solve time')
        bad = run.status.values['status'] != 0
        if np.any(bad):
            ax.plot(run.status.t[bad], tick_ms[bad], 'rx', ms=3, label='status != OK')
        ax.legend(loc='best', fontsize='small')
    ax.set_ylabel('planner [ms]')
    ax.set_xlabel('time [s]')
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_run(run: RunData, out_dir: Path | str) -> list[Path]:
    """Write top_view.png and time_series.png into out_dir; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [plot_top_view(run, out_dir / 'top_view.png'),
            plot_time_series(run, out_dir / 'time_series.png')]
