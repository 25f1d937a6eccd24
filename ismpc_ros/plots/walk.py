"""PNG plots of a walk, in the style of the paper's Figs. 5-7: a top view and time series.

`ismpc walk` and `ismpc plot DIR` draw a bag (`plot_run`), `ismpc lip-walk` a LIP log
(`ismpc_ros.plots.lip_walk`); both go through one `WalkTrace`, so the two look alike:

- `top_view.png`: the odom xy plane at equal aspect, limits tight around the path; planned
  footsteps as soles coloured by touchdown time (every n-th numbered), actual soles (the
  simulator's, where known) dashed, the CoM and the planned ZMP, the measured CoP light, start
  and end of the CoM path, pushes as arrows at the CoM with their force and time;
- `time_series.png`: x and y of ZMP and CoM with the support region shaded; the mean velocity
  of each step against the command (vx, vy in m/s in the heading frame; wz in rad/s on its own
  axis); the planner's tick and solve time with the 10 ms control period drawn and every status
  other than OK shaded and named.

The per-step mean velocity is the CoM displacement from the touchdown before a step to the
touchdown after it (one gait cycle, two steps, so that the lateral sway cancels), divided by
that time and rotated into the heading at the middle of the window; wz is the heading change
over the same window.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
import textwrap

import matplotlib

matplotlib.use('Agg')  # files only, no display
from matplotlib import cm  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ismpc_core.geometry import convex_hull, rectangle_corners  # noqa: E402
from ismpc_ros.bags.reading import (  # noqa: E402
    CONTACT_HEIGHT,
    FOOT_LENGTH,
    FOOT_WIDTH,
    BagError,
    RunData,
    support_feet,
)

CONTROL_PERIOD_MS = 10.0  # the planner's sampling period: a tick must end within it
STATUS_NAMES = {0: 'OK', 1: 'INACCURATE', 2: 'FALLBACK', 3: 'STOPPED', 4: 'NO_STATE',
                5: 'FALLEN', 6: 'STANDING_UP'}
STATUS_COLOURS = {1: 'gold', 2: 'tab:red', 3: 'black', 4: 'tab:grey', 6: 'tab:cyan'}
MAX_NUMBERS = 16  # footstep labels on the top view at most


@dataclass
class WalkTrace:
    """What the walk plots draw (arrays over time; None = not available).

    Attributes:
        title: the figure title (what ran).
        t, com, com_velocity: CoM samples [s], (N, 2) [m], (N, 2) [m/s] in odom.
        zmp_t, zmp: the planned ZMP [s], (M, 2) [m].
        heading_t, heading: heading of the robot [s], [rad] (the velocity frame).
        command_t, command: piecewise-constant command [s], (C, 3) vx, vy [m/s], wz [rad/s].
        footsteps: planned footsteps as they became the support: (side, x, y, yaw, touchdown).
        actual: the simulated soles while on the ground: (side, x, y, yaw).
        pushes: (t [s], (x, y) where it acts [m], (fx, fy) [N or m/s], label).
        support_t, support: the support region's x and y extent over time [s],
            (S, 4) xmin, xmax, ymin, ymax [m]; support_label says what it is.
        cop_t, cop: the measured CoP [s], (K, 2) [m].
        status_t, status: planner status codes per tick (ismpc/MpcStatus values).
        tick_ms, solve_ms: per tick [ms] (solve_ms may be None).
        sole_half: half length and width of a sole [m].
    """

    title: str
    t: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    zmp_t: np.ndarray | None = None
    zmp: np.ndarray | None = None
    heading_t: np.ndarray | None = None
    heading: np.ndarray | None = None
    command_t: np.ndarray | None = None
    command: np.ndarray | None = None
    footsteps: list = field(default_factory=list)
    actual: list = field(default_factory=list)
    pushes: list = field(default_factory=list)
    support_t: np.ndarray | None = None
    support: np.ndarray | None = None
    support_label: str = 'support polygon'
    cop_t: np.ndarray | None = None
    cop: np.ndarray | None = None
    status_t: np.ndarray | None = None
    status: np.ndarray | None = None
    tick_ms: np.ndarray | None = None
    solve_ms: np.ndarray | None = None
    sole_half: tuple = (FOOT_LENGTH / 2, FOOT_WIDTH / 2)


class NothingToPlotError(BagError, ValueError):
    """The bag holds nothing a walk's plots draw (exit 2: the bag is the input at fault)."""


def heading_at(trace: WalkTrace, times) -> np.ndarray:
    """[rad] the trace's heading at `times` (0 without a heading), unwrapped and interpolated."""
    times = np.asarray(times, dtype=float)
    if trace.heading is None or len(trace.heading) == 0:
        return np.zeros_like(times)
    return np.interp(times, trace.heading_t, np.unwrap(trace.heading))


def step_velocities(trace: WalkTrace) -> tuple[np.ndarray, np.ndarray]:
    """Per step: (window middle [s], (vx, vy, wz)) of the CoM over touchdown k-1 .. k+1.

    See the module docstring; empty arrays when the trace holds fewer than three touchdowns.
    """
    touchdowns = np.unique(np.round([f[4] for f in trace.footsteps
                                     if math.isfinite(f[4])], 6))
    touchdowns = touchdowns[(touchdowns >= trace.t[0]) & (touchdowns <= trace.t[-1])]
    mids, values = [], []
    for start, end in zip(touchdowns[:-2], touchdowns[2:]):
        i, j = np.searchsorted(trace.t, [start, end])
        j = min(j, len(trace.t) - 1)
        if j <= i or trace.t[j] - trace.t[i] < 1e-6:
            continue
        dt = trace.t[j] - trace.t[i]
        h0, h1 = heading_at(trace, [trace.t[i], trace.t[j]])
        mid = 0.5 * (h0 + h1)
        c, s = math.cos(mid), math.sin(mid)
        d = (trace.com[j] - trace.com[i]) / dt
        mids.append(0.5 * (trace.t[i] + trace.t[j]))
        values.append((c * d[0] + s * d[1], -s * d[0] + c * d[1], (h1 - h0) / dt))
    return np.array(mids), np.array(values).reshape(-1, 3)


def _limits(trace: WalkTrace, pad: float = 0.02):
    points = [trace.com]
    for f in trace.footsteps + trace.actual:
        points.append(rectangle_corners((f[1], f[2]), f[3], trace.sole_half))
    for _, at, vector, _ in trace.pushes:
        points.append(np.array([at, np.asarray(at) - _arrow(vector, trace)]))
    xy = np.vstack(points)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    low, high = xy.min(axis=0) - pad, xy.max(axis=0) + pad
    return low, high


def _arrow(vector, trace: WalkTrace) -> np.ndarray:
    """Arrow (x, y) [m] of a push: 0.1 m for the largest push of the trace."""
    largest = max(float(np.hypot(*v)) for _, _, v, _ in trace.pushes)
    return np.asarray(vector, dtype=float) * (0.1 / largest if largest > 0 else 0.0)


def plot_top_view(trace: WalkTrace, path: Path, dpi: int = 110) -> Path:
    """The top view (see the module docstring) into `path`."""
    low, high = _limits(trace)
    span = high - low
    width = 11.0
    axes_height = float(np.clip(0.85 * width * span[1] / span[0], 1.6, 8.5))
    fig, ax = plt.subplots(figsize=(width, axes_height + 1.8), layout='constrained')
    times = [f[4] for f in trace.footsteps]
    norm = Normalize(vmin=min(times, default=0.0), vmax=max(max(times, default=1.0),
                                                          min(times, default=0.0) + 1e-3))
    def colours(value):  # viridis without its last, pale yellow, sixth
        return cm.viridis(0.85 * value)
    every = max(1, math.ceil(len(trace.footsteps) / MAX_NUMBERS))
    every += 1 if every % 2 == 0 else 0  # odd: both feet get numbers
    for k, (_side, x, y, yaw, touchdown) in enumerate(trace.footsteps):
        colour = colours(norm(touchdown))
        corners = rectangle_corners((x, y), yaw, trace.sole_half)
        ax.add_patch(Polygon(corners, closed=True, facecolor=(*colour[:3], 0.07),
                             edgecolor=colour, lw=0.9, zorder=2))
        if k % every == 0 or k == len(trace.footsteps) - 1:
            ax.text(x, y, str(k), ha='center', va='center', fontsize=7, color=colour,
                    fontweight='bold', zorder=5)
    for _side, x, y, yaw in trace.actual:
        ax.add_patch(Polygon(rectangle_corners((x, y), yaw, trace.sole_half), closed=True,
                             fill=False, edgecolor='0.25', lw=0.7, ls=(0, (3, 2)), zorder=3))
    if trace.cop is not None and len(trace.cop):
        ax.plot(trace.cop[:, 0], trace.cop[:, 1], '.', color='tab:orange', ms=1.0, alpha=0.25,
                zorder=3, label='measured CoP')
    if trace.zmp is not None:
        ax.plot(trace.zmp[:, 0], trace.zmp[:, 1], color='tab:green', lw=1.0, zorder=4,
                label='planned ZMP')
    ax.plot(trace.com[:, 0], trace.com[:, 1], 'k-', lw=1.6, zorder=6, label='CoM')
    ax.plot(*trace.com[0], marker='o', ms=8, mfc='white', mec='k', zorder=7, ls='',
            label=f'start (t = {trace.t[0]:.1f} s)')
    ax.plot(*trace.com[-1], marker='s', ms=8, color='k', zorder=7, ls='',
            label=f'end (t = {trace.t[-1]:.1f} s)')
    for _t, at, vector, label in trace.pushes:
        arrow = _arrow(vector, trace)
        ax.annotate('', xy=at, xytext=np.asarray(at) - arrow, zorder=8,
                    arrowprops={'arrowstyle': '-|>', 'color': 'm', 'lw': 2.0})
        ax.text(*(np.asarray(at) - arrow), f' {label}', color='m', fontsize=8, zorder=8,
                ha='left', va='center')
    if trace.pushes:
        ax.plot([], [], color='m', lw=2.0, label='push (arrow into the CoM)')
    ax.plot([], [], color=colours(0.6), lw=1.1, label=f'planned footstep (number every '
            f'{every})' if every > 1 else 'planned footstep (numbered)')
    if trace.actual:
        ax.plot([], [], color='0.25', lw=0.7, ls=(0, (3, 2)), label='actual sole (simulator)')
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect('equal', adjustable='box')
    ax.set_xlabel('x [m] (odom)')
    ax.set_ylabel('y [m]')
    ax.set_title(_wrapped(trace.title), fontsize=10)
    ax.grid(True, alpha=0.3)
    cmap = matplotlib.colors.ListedColormap(cm.viridis(np.linspace(0.0, 0.85, 256)))
    bar = fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, pad=0.01,
                       shrink=min(1.0, 0.3 + axes_height / 10.0))
    bar.set_label('touchdown [s]')
    ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.12 * 4.0 / max(axes_height, 1.6)),
              ncol=4, fontsize=8, frameon=False)
    fig.savefig(path, dpi=dpi, bbox_inches='tight')  # nothing clipped, whatever the aspect
    plt.close(fig)
    return path


def _legend(ax, **kwargs) -> None:
    """A legend, when the panel has anything labelled (a bag may lack a topic)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


def _wrapped(title: str) -> str:
    return '\n'.join(textwrap.wrap(title, 120)) or ' '


def _mark_pushes(axes, trace: WalkTrace) -> None:
    for k, (t, _, _, label) in enumerate(trace.pushes):
        for i, ax in enumerate(axes):
            ax.axvline(t, color='m', ls=':', lw=1.2,
                       label='push' if i == 0 and k == 0 else None)
        axes[0].annotate(f' {label}', xy=(t, 0.45), xycoords=('data', 'axes fraction'),
                         color='m', fontsize=7, ha='left')


def _shade_support(ax, trace: WalkTrace, axis: int) -> None:
    if trace.support is None or not len(trace.support):
        return
    ax.fill_between(trace.support_t, trace.support[:, 2 * axis], trace.support[:, 2 * axis + 1],
                    step='post', color='tab:green', alpha=0.15, lw=0, label=trace.support_label)


def _status_spans(ax, trace: WalkTrace) -> None:
    """Shade every run of ticks whose status is not OK; the legend names each status with its
    number of ticks."""
    if trace.status is None or not len(trace.status):
        return
    status = trace.status.astype(int)
    t = trace.status_t
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    changes = np.flatnonzero(np.diff(status)) + 1
    starts = np.concatenate([[0], changes])
    ends = np.concatenate([changes, [len(status)]])
    named = set()
    for a, b in zip(starts, ends):
        code = int(status[a])
        if code == 0:
            continue
        label = None
        if code not in named:
            count = int(np.sum(status == code))
            label = f'{STATUS_NAMES.get(code, code)}: {count} tick{"s" if count > 1 else ""}'
            named.add(code)
        ax.axvspan(t[a], t[b - 1] + period, color=STATUS_COLOURS.get(code, 'tab:purple'),
                   alpha=0.35, lw=0, label=label)


def plot_time_series(trace: WalkTrace, path: Path, dpi: int = 100) -> Path:
    """The time series (see the module docstring) into `path`."""
    fig, axes = plt.subplots(5, 1, figsize=(11, 12.5), sharex=True, layout='constrained',
                             height_ratios=[1.2, 1.2, 1.0, 0.7, 0.9])
    fig.suptitle(_wrapped(trace.title), fontsize=10)
    for axis, (ax, name) in enumerate(zip(axes[:2], 'xy')):
        _shade_support(ax, trace, axis)
        if trace.cop is not None and len(trace.cop):
            ax.plot(trace.cop_t, trace.cop[:, axis], color='tab:orange', lw=0.6, alpha=0.6,
                    label='measured CoP')
        if trace.zmp is not None:
            ax.plot(trace.zmp_t, trace.zmp[:, axis], color='tab:green', lw=1.0,
                    label='planned ZMP')
        ax.plot(trace.t, trace.com[:, axis], 'k-', lw=1.3, label='CoM')
        ax.set_ylabel(f'{name} [m] (odom)')
        _legend(ax, loc='upper left', fontsize=7, ncol=4)
    _mark_pushes(axes, trace)
    mids, per_step = step_velocities(trace)
    c_t = trace.command_t
    ax = axes[2]
    h = heading_at(trace, trace.t)
    c, s = np.cos(h), np.sin(h)
    v = trace.com_velocity
    ax.plot(trace.t, c * v[:, 0] + s * v[:, 1], color='tab:blue', lw=0.5, alpha=0.25,
            label='CoM vx (instantaneous)')
    for i, (name, colour) in enumerate((('vx', 'tab:blue'), ('vy', 'tab:red'))):
        if c_t is not None:
            ax.step(c_t, trace.command[:, i], where='post', color=colour, ls='--', lw=1.2,
                    label=f'command {name}')
        if len(mids):
            ax.plot(mids, per_step[:, i], 'o-', color=colour, ms=2.5, lw=0.9,
                    label=f'{name}, mean over each gait cycle')
    ax.set_ylabel('velocity [m/s]\n(heading frame)')
    _legend(ax, loc='best', fontsize=7, ncol=3)
    ax = axes[3]
    if c_t is not None:
        ax.step(c_t, trace.command[:, 2], where='post', color='tab:purple', ls='--', lw=1.2,
                label='command wz')
    if len(mids):
        ax.plot(mids, per_step[:, 2], 'o-', color='tab:purple', ms=2.5, lw=0.9,
                label='wz, mean over each gait cycle')
    ax.set_ylabel('yaw rate [rad/s]')
    _legend(ax, loc='best', fontsize=7, ncol=2)
    ax = axes[4]
    _status_spans(ax, trace)
    if trace.tick_ms is not None:
        ax.plot(trace.status_t, trace.tick_ms, lw=0.6, color='tab:blue', label='tick time')
    if trace.solve_ms is not None:
        ax.plot(trace.status_t, trace.solve_ms, lw=0.6, color='tab:cyan', alpha=0.8,
                label='solve time')
    ax.axhline(CONTROL_PERIOD_MS, color='tab:red', ls='--', lw=1.0,
               label=f'{CONTROL_PERIOD_MS:g} ms budget (control period)')
    if trace.tick_ms is not None and len(trace.tick_ms):
        ax.set_ylim(0.0, max(CONTROL_PERIOD_MS * 1.3, float(np.nanmax(trace.tick_ms)) * 1.1))
    ax.set_ylabel('planner [ms]')
    ax.set_xlabel('time [s]')
    _legend(ax, loc='upper left', fontsize=7, ncol=4)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=dpi, bbox_inches='tight')  # nothing clipped, whatever the aspect
    plt.close(fig)
    return path


def write_plots(trace: WalkTrace, out_dir: Path | str) -> list[Path]:
    """top_view.png and time_series.png of a trace into out_dir; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [plot_top_view(trace, out_dir / 'top_view.png'),
            plot_time_series(trace, out_dir / 'time_series.png')]


# --- a recorded run ------------------------------------------------------------------------

def actual_soles(run: RunData, minimum_contact: float = 0.05) -> list:
    """(side, x, y, yaw) of each true sole contact of at least `minimum_contact` [s], at the
    middle of the contact (sim/ground_truth/feet)."""
    feet = run.true_feet
    if feet is None or not len(feet):
        return []
    result = []
    for side, key in ((0, 'left'), (1, 'right')):
        values = feet.values[key]
        down = values[:, 2] < CONTACT_HEIGHT
        edges = np.flatnonzero(np.diff(np.concatenate([[0], down.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            if feet.t[b - 1] - feet.t[a] >= minimum_contact:
                m = (a + b - 1) // 2
                result.append((feet.t[a], side, *values[m, :2], values[m, 3]))
    return [r[1:] for r in sorted(result)]


def _landed_with_touchdowns(run: RunData) -> list:
    seen, result = set(), []
    for t, phase, steps in run.plans:
        for side, x, y, yaw, touchdown, _ in steps[:2 if phase == 2 else 1]:
            key = (side, round(x, 4), round(y, 4))
            if key not in seen:
                seen.add(key)
                result.append((side, x, y, yaw, touchdown if math.isfinite(touchdown) and
                               touchdown > 0 else t))
    return result


def _support_extent(run: RunData, times) -> tuple[np.ndarray, np.ndarray]:
    plan_times = np.array([p[0] for p in run.plans])
    rows, kept = [], []
    for t in times:
        i = int(np.searchsorted(plan_times, t + 1e-9, side='right')) - 1
        if i < 0:
            continue
        feet = support_feet(run.plans[i])
        corners = np.vstack([rectangle_corners((f[1], f[2]), f[3],
                                               (FOOT_LENGTH / 2, FOOT_WIDTH / 2))
                             for f in feet])
        hull = convex_hull(corners)
        rows.append((hull[:, 0].min(), hull[:, 0].max(), hull[:, 1].min(), hull[:, 1].max()))
        kept.append(t)
    return np.array(kept), np.array(rows).reshape(-1, 4)


def run_trace(run: RunData, title: str | None = None) -> WalkTrace:
    """The WalkTrace of a recorded run (the true CoM when the bag has it, else the estimate).

    Raises:
        NothingToPlotError: the bag has no CoM topic (nothing to draw).
    """
    com = run.true_com or run.com_state
    if com is None or len(com) < 2:
        raise NothingToPlotError('the bag has no walk/com_state or sim/ground_truth/com '
                            '(ismpc/msg/CoMState) with two messages: nothing to plot')
    status_t = run.status.t if run.status is not None else None
    support_t, support = (None, None)
    if run.plans:
        grid = np.arange(run.plans[0][0], com.t[-1], 0.01)
        support_t, support = _support_extent(run, grid)
    heading_t, heading = None, None
    if run.true_yaw is not None and len(run.true_yaw):
        heading_t, heading = run.true_yaw.t, run.true_yaw.values['yaw']
    elif run.plans:
        heading_t = np.array([p[0] for p in run.plans])
        heading = np.array([math.atan2(sum(math.sin(f[3]) for f in support_feet(p)),
                                       sum(math.cos(f[3]) for f in support_feet(p)))
                            for p in run.plans])
    trace = WalkTrace(
        title='', t=com.t, com=com.values['position'][:, :2],
        com_velocity=com.values['velocity'][:, :2],
        zmp_t=run.zmp_ref.t if run.zmp_ref is not None else None,
        zmp=run.zmp_ref.values['point'][:, :2] if run.zmp_ref is not None else None,
        heading_t=heading_t, heading=heading,
        command_t=run.cmd_vel.t if run.cmd_vel is not None else None,
        command=run.cmd_vel.values['command'] if run.cmd_vel is not None else None,
        footsteps=_landed_with_touchdowns(run), actual=actual_soles(run),
        support_t=support_t, support=support,
        support_label='support polygon (planned soles), x / y extent',
        cop_t=run.cop.t if run.cop is not None else None,
        cop=run.cop.values['point'][:, :2] if run.cop is not None else None,
        status_t=status_t,
        status=run.status.values['status'] if run.status is not None else None,
        tick_ms=run.status.values['tick_time'] * 1e3 if run.status is not None else None,
        solve_ms=run.status.values['solve_time'] * 1e3 if run.status is not None else None)
    for t, force, duration, _link in getattr(run, 'pushes', []) or []:
        i = min(int(np.searchsorted(com.t, t)), len(com.t) - 1)
        trace.pushes.append((t, trace.com[i], force[:2],
                             f'{np.hypot(*force[:2]):.0f} N, {duration:.2f} s at {t:.1f} s'))
    displacement = float(np.linalg.norm(trace.com[-1] - trace.com[0]))
    trace.title = title or ''
    trace.title += (f'{" - " if title else ""}{com.t[-1] - com.t[0]:.1f} s, CoM moved '
                    f'{displacement:.2f} m, {len(trace.footsteps)} footsteps'
                    f'{", " + str(len(trace.pushes)) + " push(es)" if trace.pushes else ""}')
    return trace


def plot_run(run: RunData, out_dir: Path | str, title: str | None = None) -> list[Path]:
    """Write top_view.png and time_series.png of a recorded run into out_dir.

    Args:
        run: the bag's contents (`ismpc_ros.bags.reading.read_run`).
        out_dir: where the PNGs go (created).
        title: what ran (e.g. the scenario and plant), put before the run's own numbers.

    Returns:
        The paths of the two PNGs.
    """
    return write_plots(run_trace(run, title), out_dir)
