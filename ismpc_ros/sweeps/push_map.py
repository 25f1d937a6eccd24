"""Push-recovery maps: the largest survivable push per direction and phase, by bisection.

For each cell (variant, direction, phase) the bracket [lo, hi] holds a force the robot
survived (lo, 0 at first) and one it did not (hi). Round 0 tries `max_force` in every cell
(a cell that survives it is censored: its limit is at least max_force). Each later round
tries k forces evenly inside every open bracket, `lo + j (hi - lo) / (k + 1)`, j = 1..k, all
cells' points at once, so one round is as many parallel walks as there are open cells times
k. The new bracket is the first fall f and the largest survived force below it (survival is
not assumed monotone beyond that: a force that survives above a fall is not trusted). With
k points per round the bracket shrinks by (k + 1) per round, so a cell needs
ceil(log(max_force / tolerance) / log(k + 1)) rounds after round 0. A walk that errors or
times out counts as a fall (and makes `ismpc sweep` exit 1): read `results.csv` then.

The API that benchmarks use (`largest_survivable_pushes`) takes the cells, a base scenario,
fixed parameters and an executor, and returns one `PushLimit` per cell. `bisect_limits` is
the bisection alone, on any `evaluate(points) -> survived` function.
"""

from dataclasses import dataclass
import math
from pathlib import Path

from ismpc_ros.sweeps.spec import SweepError


@dataclass(frozen=True)
class PushCell:
    """One cell of a map: a push direction [deg] and phase, for a named variant."""

    direction: float
    phase: float
    variant: str = ''


@dataclass(frozen=True)
class PushLimit:
    """The bisection's result in one cell.

    Attributes:
        cell: the cell.
        force: [N] the largest force survived (0 if none was).
        fall_force: [N] the smallest force that fell above it (None: censored).
        duration: [s] of the push.
        walks: how many walks this cell took.
    """

    cell: PushCell
    force: float
    fall_force: float | None
    duration: float
    walks: int

    @property
    def impulse(self) -> float:
        """[N s] force times duration of the largest survived push."""
        return self.force * self.duration

    @property
    def censored(self) -> bool:
        """True if the robot survived max_force: the limit is at least that."""
        return self.fall_force is None


def bisect_limits(cells, evaluate, *, max_force: float, tolerance: float,
                  points_per_round: int = 1, on_round=None) -> dict:
    """Bisect every cell's largest survivable force, a round's points evaluated together.

    Args:
        cells: the cells.
        evaluate: `evaluate([(cell, force), ...]) -> [survived, ...]` (one round).
        max_force: [N] tried first; a cell surviving it is censored.
        tolerance: [N] a bracket narrower than this is closed.
        points_per_round: forces tried per open cell per round (k >= 1).
        on_round: optional `on_round(index, open_cells)` before each round.

    Returns:
        `{cell: (largest survived [N], smallest fall above it [N] or None, walks)}`.
    """
    if points_per_round < 1:
        raise SweepError(f'points_per_round must be >= 1, got {points_per_round}')
    cells = list(dict.fromkeys(cells))
    lo = dict.fromkeys(cells, 0.0)
    hi: dict = dict.fromkeys(cells, None)
    walks = dict.fromkeys(cells, 0)
    if on_round is not None:
        on_round(0, len(cells))
    for cell, survived in zip(cells, evaluate([(c, max_force) for c in cells])):
        walks[cell] += 1
        if survived:
            lo[cell] = max_force
        else:
            hi[cell] = max_force
    index = 0
    while True:
        open_cells = [c for c in cells if hi[c] is not None and hi[c] - lo[c] > tolerance]
        if not open_cells:
            break
        index += 1
        if on_round is not None:
            on_round(index, len(open_cells))
        points = [(c, lo[c] + j * (hi[c] - lo[c]) / (points_per_round + 1))
                  for c in open_cells for j in range(1, points_per_round + 1)]
        outcome = dict(zip(points, evaluate(points)))
        for cell in open_cells:
            forces = [f for c, f in points if c == cell]
            walks[cell] += len(forces)
            falls = [f for f in forces if not outcome[(cell, f)]]
            if falls:
                hi[cell] = min(falls)
            survived = [f for f in forces if outcome[(cell, f)] and f < hi[cell]]
            if survived:
                lo[cell] = max(survived)
    return {c: (lo[c], hi[c], walks[c]) for c in cells}


def auto_points_per_round(cells: int, workers: int) -> int:
    """Forces per cell and round that keep `workers` busy (at least 1)."""
    return max(1, workers // max(1, cells))


def _survived(row: dict) -> bool:
    """A point counts as survived only if it walked to the end without falling."""
    return row['status'] == 'ok'


def map_cells(push_map) -> list[PushCell]:
    """Every (variant, direction, phase) of a `PushMapSpec`."""
    return [PushCell(d, p, v) for v in push_map.variants for d in push_map.directions
            for p in push_map.phases]


def run_push_map(spec, out_dir, *, executor, keep_bags: bool = False,
                 overwrite: bool = False, progress=None, cells=None,
                 plot: bool = False) -> list[PushLimit]:
    """Run (or resume) the push map of a spec with a `push_map` section.

    `cells` (default: every variant x direction x phase of the spec) picks the cells.

    Every walk is a row of `out_dir/results.csv` (resuming replays the bisection from it);
    the limits go to `out_dir/push_map.csv` (and, with `plot`, `out_dir/push_map.png`).

    Raises:
        SweepError: the spec has no push_map, or out_dir holds a different sweep.
    """
    from ismpc_ros.sweeps.run import open_run, table_columns
    push_map = spec.push_map
    if push_map is None:
        raise SweepError(f'{spec.source}: no push_map section')
    fixed = list(dict.fromkeys(
        [*spec.parameters, *(k for v in push_map.variants.values() for k in v)]))
    names = ['variant', *fixed, 'push.direction', 'push.phase', 'push.duration', 'push.force']
    run = open_run(spec, out_dir, table_columns(spec, names), executor=executor,
                   overwrite=overwrite, keep_bags=keep_bags, progress=progress)
    try:
        return _bisect(run, spec, cells, progress, plot)
    finally:
        run.close()


def _bisect(run, spec, cells, progress, plot) -> list[PushLimit]:
    """`run_push_map` in its locked output directory."""
    push_map = spec.push_map
    executor = run.executor
    cells = map_cells(push_map) if cells is None else list(cells)
    k = push_map.points_per_round or auto_points_per_round(len(cells), executor.workers)
    rounds = 1 + math.ceil(math.log(push_map.max_force / push_map.tolerance) / math.log(k + 1))
    if progress is not None:
        progress(f'push map: {len(cells)} cells, {k} force(s) per cell and round, at most '
                 f'{rounds} rounds, {executor.name} executor, {executor.workers} workers')
    label = ['']

    def on_round(index, open_cells):
        label[0] = f'round {index}/{rounds - 1}, {open_cells} open cells: '

    def evaluate(points):
        tasks = [run.task({**spec.parameters, **push_map.variants[cell.variant],
                           'push.direction': cell.direction, 'push.phase': cell.phase,
                           'push.duration': push_map.duration, 'push.force': float(force)},
                          labels={'variant': cell.variant})
                 for cell, force in points]
        return [_survived(row) for row in run.run(tasks, label[0])]

    found = bisect_limits(cells, evaluate, max_force=push_map.max_force,
                          tolerance=push_map.tolerance, points_per_round=k, on_round=on_round)
    limits = [PushLimit(c, *found[c][:2], push_map.duration, found[c][2]) for c in cells]
    write_limits(limits, run.will_write('push_map.csv'))
    if plot:
        plot_push_map(limits, run.will_write('push_map.png'), title=spec.description)
    return limits


def largest_survivable_pushes(scenario, cells, *, step_start: float, out_dir,
                              duration: float = 0.1, parameters: dict | None = None,
                              variants: dict | None = None, plant: str = 'pybullet',
                              max_force: float = 80.0, tolerance: float = 1.0,
                              points_per_round: int = 0, timeout: float = 600.0,
                              executor=None, progress=None) -> list[PushLimit]:
    """The largest survivable push per cell, for scripts (benchmarks/robot_limits.py).

    Args:
        scenario: the base scenario file.
        cells: `PushCell`s; their variants must be keys of `variants` ('' without variants).
        step_start: [s] a touchdown; a cell's push is at step_start + phase * step_duration.
        out_dir: where the walks and their table go (a rerun resumes).
        duration: [s] of each push.
        parameters: fixed parameters of every walk (`sweep_spec` names, e.g.
            `planner.state_feedback_position` or `pushes[0].force[1]`).
        variants: name -> more parameters (e.g. feedback on and off); default {'': {}}.
        plant: 'pybullet' or 'lip'.
        max_force, tolerance: [N] of the bisection.
        points_per_round: forces per cell and round (0 = enough to fill the workers).
        timeout: [s] of wall time per walk.
        executor: a `sweep_executors` executor (default: a local pool, closed after).
        progress: optional callable(str) given progress lines.

    Returns:
        One `PushLimit` per cell, in the order given.

    Raises:
        SweepError: bad parameters or cells.
    """
    from ismpc_ros.sweeps.executors import LocalExecutor
    from ismpc_ros.sweeps.spec import parse_spec
    cells = list(cells)
    spec = parse_spec({
        'scenario': str(Path(scenario).resolve()), 'plant': plant,
        'parameters': dict(parameters or {}), 'push': {'step_start': step_start},
        'metrics': ['fell', 'fall_time'], 'timeout': timeout,
        'push_map': {'directions': sorted({c.direction for c in cells}),
                     'phases': sorted({c.phase for c in cells}), 'duration': duration,
                     'max_force': max_force, 'tolerance': tolerance,
                     'points_per_round': points_per_round,
                     'variants': variants or {'': {}}}}, str(scenario))
    unknown = {c.variant for c in cells} - set(spec.push_map.variants)
    if unknown:
        raise SweepError(f'cells name variants {sorted(unknown)} that are not given')
    own = executor is None
    executor = executor or LocalExecutor()
    try:
        limits = run_push_map(spec, out_dir, executor=executor, progress=progress,
                              cells=cells)
    finally:
        if own:
            executor.close()
    return limits


def write_limits(limits, path: Path) -> None:
    """`push_map.csv`: variant, direction, phase, duration, force, fall force, impulse."""
    lines = ['variant,direction_deg,phase,duration_s,force_n,fall_force_n,impulse_ns,walks']
    for lim in limits:
        c = lim.cell
        fall = '' if lim.fall_force is None else repr(lim.fall_force)
        lines.append(f'{c.variant},{c.direction!r},{c.phase!r},{lim.duration!r},'
                     f'{lim.force!r},{fall},{lim.impulse!r},{lim.walks}')
    Path(path).write_text('\n'.join(lines) + '\n', encoding='utf-8')


def plot_push_map(limits, path, *, title: str = '') -> Path:
    """A polar map per variant, side by side: impulse [N s] against direction, a curve per
    phase (a hollow marker where the cell is censored: the limit is at least that)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    variants = list(dict.fromkeys(lim.cell.variant for lim in limits))
    fig, axes = plt.subplots(1, len(variants), subplot_kw={'projection': 'polar'},
                             figsize=(5.4 * len(variants), 5.9), squeeze=False)
    top = max((lim.impulse for lim in limits), default=1.0) * 1.1 or 1.0
    for ax, variant in zip(axes[0], variants):
        mine = [lim for lim in limits if lim.cell.variant == variant]
        for phase in dict.fromkeys(lim.cell.phase for lim in mine):
            curve = sorted((lim for lim in mine if lim.cell.phase == phase),
                           key=lambda lim: lim.cell.direction)
            theta = np.radians([lim.cell.direction for lim in curve])
            r = np.array([lim.impulse for lim in curve])
            closed = len(curve) > 2
            line, = ax.plot(np.append(theta, theta[0]) if closed else theta,
                            np.append(r, r[0]) if closed else r, '-o',
                            label=f'{phase:.2f}')
            censored = [lim.censored for lim in curve]
            if any(censored):
                ax.plot(theta[censored], r[censored], 'o', mfc='white',
                        color=line.get_color())
        ax.set_theta_zero_location('N')  # a top view: forward (+x) up, left (+y) to the left
        ax.set_ylim(0.0, top)
        ax.set_title(f'{variant + ": " if variant else ""}largest survivable push [N s]\n'
                     'by direction (0 deg = forward, 90 deg = left)', fontsize=9)
        ax.legend(title='phase of the step', loc='lower left', bbox_to_anchor=(-0.2, -0.17),
                  fontsize=8, title_fontsize=8)
    if title:
        import textwrap
        fig.suptitle(textwrap.fill(title, 60 * len(variants)), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
