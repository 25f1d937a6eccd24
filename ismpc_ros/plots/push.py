"""`push_response.png`: the plan just before each push and right after it (the paper's Fig. 7).

Scianca et al.'s Fig. 7 shows IS-MPC's answer to a lateral push: the prediction made before
the push (footsteps, ZMP and CoM, dashed) and the one made right after it (solid), adapted to
the perturbed state. This draws the same from any recorded run with `sim/push` messages, one
panel per push (at most `MAX_PUSHES`), in the planner's frame (the odom of walk/footsteps):

- before: the last walk/footsteps, walk/com_prediction and walk/zmp_prediction received at or
  before the push's start;
- after: the first of each received at or after the push's end (start + duration: the push
  has then given the robot all its momentum, and the plan has seen some of it through the
  estimator and the feedback);
- the footsteps that land after the push's start as soles (left blue, right red; the
  feet on the ground at the push grey), with how far each moved from the plan before to the
  plan after; the ZMP and CoM predictions over the planner's horizon; the estimated CoM
  (walk/com_state) from 0.3 s before the push to 1.5 s after it (thin grey); the push as an
  arrow at the CoM (its direction; the length grows with the force).

`ismpc walk` writes it beside the other plots when its scenario pushes, `ismpc plot DIR`
for any bag with pushes; a push the bag holds no plan or prediction for is left out (said in
its panel's place).
"""

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use('Agg')  # files only, no display
from matplotlib.patches import Polygon  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ismpc_core.geometry import rectangle_corners  # noqa: E402
from ismpc_ros.bags.reading import (  # noqa: E402
    FOOT_LENGTH,
    FOOT_WIDTH,
    RunData,
    plan_times,
    read_predictions,
)

MAX_PUSHES = 6
BEFORE_PATH = 0.3  # [s] of the estimated CoM drawn before the push
AFTER_PATH = 1.5  # [s] after it
ARROW_PER_NEWTON = 0.004  # [m/N] the push arrow's length
SIDE_COLOURS = {0: 'tab:blue', 1: 'tab:red'}  # Side.LEFT, Side.RIGHT


@dataclass
class PlanAt:
    """One plan as the bag has it: walk/footsteps and the two predictions around a time.

    Attributes:
        time: receive time of the footsteps [s].
        footsteps: [(side, x, y, yaw, touchdown, liftoff)] (`RunData.plans`' rows).
        com, zmp: (n, 2) predicted CoM and ZMP [m] (None: not in the bag).
    """

    time: float
    footsteps: list
    com: np.ndarray | None
    zmp: np.ndarray | None


@dataclass
class PushResponse:
    """A push and the plans before and after it (None: the bag has none there)."""

    time: float
    force: tuple
    duration: float
    before: PlanAt | None
    after: PlanAt | None


def _plan_at(run: RunData, predictions: dict, t: float, after: bool) -> PlanAt | None:
    """The last plan received at or before `t` (`after` False) or the first at or after it."""
    times = plan_times(run)
    if times.size == 0:
        return None
    if after:
        i = int(np.searchsorted(times, t - 1e-9, side='left'))
    else:
        i = int(np.searchsorted(times, t + 1e-9, side='right')) - 1
    if not 0 <= i < times.size:
        return None
    time = float(times[i])
    paths = {}
    for key, rows in predictions.items():
        stamps = [r[0] for r in rows]
        j = (int(np.searchsorted(stamps, time - 1e-9, side='left')) if after else
             int(np.searchsorted(stamps, time + 1e-9, side='right')) - 1)
        paths[key] = rows[j][3] if 0 <= j < len(rows) and abs(rows[j][0] - time) < 0.05 \
            else None
    return PlanAt(time, list(run.plans[i][2]), paths.get('com'), paths.get('zmp'))


def push_responses(run: RunData, bag: Path | str) -> list[PushResponse]:
    """The pushes of `run` (at most MAX_PUSHES, in order) with their plans (see the module
    docstring); `bag`: the bag (or run directory) `run` was read from."""
    out = []
    for t, force, duration, _link in sorted(run.pushes)[:MAX_PUSHES]:
        end = t + max(float(duration), 0.0)
        predictions = read_predictions(bag, t - 0.1, end + 0.1)
        out.append(PushResponse(float(t), tuple(force), float(duration),
                                _plan_at(run, predictions, t, after=False),
                                _plan_at(run, predictions, end, after=True)))
    return out


def _future(plan: PlanAt, t: float) -> list:
    """The plan's footsteps that land after `t` (those a push at `t` can still move)."""
    return [f for f in plan.footsteps if f[4] > t + 1e-9]


def moved_footsteps(response: PushResponse) -> list[tuple[float, float]]:
    """[(touchdown [s], how far it moved [m])] of the footsteps landing after the push that
    both the plan before and the plan after it hold (matched by side and touchdown time
    within 0.02 s), in order; empty without both plans."""
    if response.before is None or response.after is None:
        return []
    out = []
    for side, x, y, _yaw, touchdown, _liftoff in _future(response.before, response.time):
        for s2, x2, y2, _y2, t2, _l2 in response.after.footsteps:
            if s2 == side and abs(t2 - touchdown) < 0.02:
                out.append((float(touchdown), float(np.hypot(x2 - x, y2 - y))))
                break
    return out


def _sole(ax, footstep, style: str, colour, width: float, label=None) -> np.ndarray:
    side, x, y, yaw = footstep[:4]
    corners = rectangle_corners((x, y), yaw, (FOOT_LENGTH / 2, FOOT_WIDTH / 2))
    ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor=colour, linestyle=style,
                         linewidth=width, label=label))
    return corners


def _draw_plan(ax, plan: PlanAt, t: float, dashed: bool, label: str) -> list:
    style = '--' if dashed else '-'
    points = []
    for i, footstep in enumerate(_future(plan, t)):
        points.append(_sole(ax, footstep, style, SIDE_COLOURS.get(int(footstep[0]), 'tab:grey'),
                            1.0 if dashed else 1.6,
                            f'footsteps {label}' if i == 0 else None))
    if plan.zmp is not None:
        ax.plot(plan.zmp[:, 0], plan.zmp[:, 1], style, color='tab:green', linewidth=1.3,
                label=f'ZMP {label}')
        points.append(plan.zmp)
    if plan.com is not None:
        ax.plot(plan.com[:, 0], plan.com[:, 1], style, color='black', linewidth=1.3,
                label=f'CoM {label}')
        points.append(plan.com)
    return points


def plot_push_response(run: RunData, bag: Path | str, path: Path | str,
                       dpi: int = 110) -> Path | None:
    """Write push_response.png (module docstring) to `path`; None (nothing written) when
    the run has no push."""
    responses = push_responses(run, bag)
    if not responses:
        return None
    n = len(responses)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(7.4 * cols, 4.6 * rows), squeeze=False)
    com = run.com_state
    for ax, r in zip(axes.flat, responses):
        magnitude = float(np.hypot(r.force[0], r.force[1]))
        ax.set_title(f'{magnitude:.1f} N for {r.duration:.2f} s at {r.time:.2f} s',
                     fontsize=10)
        if r.before is None or r.after is None:
            ax.text(0.5, 0.5, 'no plan in the bag around this push', ha='center',
                    transform=ax.transAxes)
            ax.set_axis_off()
            continue
        supports = [f for f in r.before.footsteps if f[4] <= r.time + 1e-9][:2]
        points = [_sole(ax, f, '-', '0.55', 1.0, 'on the ground at the push' if i == 0 else None)
                  for i, f in enumerate(supports)]
        points += _draw_plan(ax, r.before, r.time, True, f'before ({r.before.time:.2f} s)')
        points += _draw_plan(ax, r.after, r.time, False, f'after ({r.after.time:.2f} s)')
        moved = moved_footsteps(r)
        if moved:
            ax.text(0.02, 0.02, 'footsteps moved: ' + ', '.join(
                f'{d * 1e3:.0f} mm ({t:.2f} s)' for t, d in moved), transform=ax.transAxes,
                fontsize=8)
        if com is not None and len(com):
            keep = (com.t >= r.time - BEFORE_PATH) & (com.t <= r.time + AFTER_PATH)
            xy = com.values['position'][keep, :2]
            if len(xy):
                ax.plot(xy[:, 0], xy[:, 1], color='0.6', linewidth=0.8,
                        label='estimated CoM (walk/com_state)')
                i = int(np.clip(np.searchsorted(com.t, r.time), 0, len(com.t) - 1))
                at = com.values['position'][i, :2]
                arrow = np.array(r.force[:2], dtype=float) * ARROW_PER_NEWTON
                ax.annotate('', xy=at + arrow, xytext=at,
                            arrowprops=dict(arrowstyle='->', color='tab:purple', lw=1.8))
                points += [xy, np.array([at + arrow])]
        every = np.vstack([np.asarray(p, dtype=float).reshape(-1, 2) for p in points])
        every = every[np.all(np.isfinite(every), axis=1)]
        if len(every):
            lo, hi = every.min(axis=0) - 0.03, every.max(axis=0) + 0.03
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
        ax.set_aspect('equal', adjustable='box')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
        ax.grid(True, linewidth=0.3)
        ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    for ax in list(axes.flat)[n:]:
        ax.set_axis_off()
    fig.suptitle('the plan before a push (dashed) and right after it (solid); soles: left '
                 'blue, right red; the push: purple arrow', fontsize=11)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi, bbox_inches='tight')
    plt.close(fig)
    return path
