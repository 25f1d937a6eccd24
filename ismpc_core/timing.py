"""Step timing adaptation: the current step's duration as a recovery (issue 29, item 1).

The rule is that of Smaldone, Scianca, Lanari and Oriolo, "Feasibility-driven step timing
adaptation for robust MPC-based gait generation in humanoids" (IEEE RA-L 2021): while the
gait planner's QP is feasible the timing stays as planned (the fixed grid of the IS-MPC paper,
one QP per tick); when a perturbation makes it infeasible, the duration of the current step is
changed, by the smallest amount that makes the QP feasible again. Here each candidate duration
is one QP on the same sparsity pattern (only values change, below), tried in order of the size
of the change, before the planner's wider fallbacks (the recovery plan over the real sole, the
shifted previous plan). The RA-L paper finds the duration from the feasibility region in
closed form; trying durations on a grid finds the smallest feasible one on that grid with the
planner's own constraints (ZMP regions, kinematic boxes, the stability constraint with its
tail), at the price of one QP per candidate on the ticks where the nominal QP fails.

Why the duration restores feasibility. The stability constraint (IS-MPC paper, eq. (9)) asks
the current divergent component x_u = x_c + xdot_c / omega to equal the bounded solution

    x_u*(t_k) = omega int_(t_k)^inf exp(-omega (tau - t_k)) x_z(tau) dtau,

the ZMP's future weighted by exp(-omega (tau - t_k)); eqs. (10)-(14) write it on the horizon's
ZMP velocities plus a tail. The ZMP is held in the region of the support active at each
sample, which is set by the touchdowns: within the current single support it stays in the
support foot's square, and only from the next touchdown T_1 on may it go to the landing foot.
A push moves x_u by dv / omega; x_u* can follow only as far as the regions let the weighted
average move, and the current support's region carries the weight 1 - exp(-omega (T_1 -
t_k)) of it, the landing foot's and the later ones (each within its kinematic box from the
one before) the rest. When no placement of the footsteps in their boxes brings that average
to x_u, the QP is infeasible. Moving T_1 earlier by d moves weight exp(-omega (T_1 - t_k))
(exp(omega d) - 1) from the support foot's region to the landing foot's and to the steps
after it: when the DCM has gone past the support foot towards where the landing foot can go
(a push towards the swing foot, or along the walk), the ZMP region gets under it sooner.
Moving T_1 later gives the support foot's region more weight: when the DCM is pushed out over
the support foot's outer edge (a push away from the swing foot), the landing foot, held
inside by the box (`lateral_distance_min`, no crossing), can only pull the average the wrong
way, and the support foot's sole (the recovery plan's wide region) is what holds it, until
the step after, the support foot again, can land outside. On the LIP (benchmarks/
step_timing.py) the first solved candidates are indeed shorter for the push towards the
swing foot and longer for the push away from it. Either way only T_1 and the
touchdowns after it, all shifted by d, change: the footsteps stay the decision variables.

Which touchdown moves. The gait's touchdowns are T_j = T_0 + j n_step (samples, n_step = T_step
/ delta); T_0 the touchdown of the last committed support (landed or frozen). The adaptation
changes the first future one, T_1 = T_0 + n_step + d, and with it every later one (the gait
goes on at its period after it): the duration of the step in progress when T_0 has landed,
else (T_0 frozen, landing within `freeze_time`) of the step after it. Its single support, from
lift-off at T_0 + n_ds to T_1, is kept within [T_min, T_max] (`single_support_min`, `_max`),
and T_1 stays more than n_freeze samples ahead of the tick (`freeze_time`: a touchdown closer
than that is frozen, and a swing needs that long to land where the QP put it).

Why the QP keeps its pattern. The ZMP region rows couple sample j only with the slots that can
have landed by then (ismpc_core.constraints.ZmpRegion): slot m lands at the earliest m n_step
samples after slot 0, and slot 0 after the tick. Slot 0 is T_1 > k + n_freeze, and the slots
after it follow every n_step samples, whatever d: the pattern holds, and S = ceil(N / n_step)
slots still hold every touchdown of (t_k, t_k + T_h]. Only values change (regions, kinematic
boxes, the periodic tail's weights are the nominal ones), so every candidate is solved by the
same OSQP set-up: no new factorisation pattern, no new QP object.

Once a candidate solves, its d is the plan (`GaitSchedule.timing`): the nominal QP of the next
ticks uses it, and the candidates are ordered by their distance from it. It lapses when the
step lands (the touchdown it is keyed on is no longer the last committed one). When the
nominal QP never fails the adaptation never acts, and the planner is the fixed-timing one bit
for bit.
"""

import math

from ismpc_core.errors import ConfigError


def validate_timing(config) -> None:
    """Check the adaptation's parameters of a GaitPlannerConfig.

    T_min and T_max must be positive and ordered whether or not the adaptation is on (a file
    that switches it on later must not hold a wrong pair); with it on, the nominal single
    support (step_duration - double_support_duration) must lie in [T_min, T_max].

    Raises:
        ConfigError: naming the field.
    """
    t_min, t_max = config.single_support_min, config.single_support_max
    if not t_min > 0.0:
        raise ConfigError('single_support_min', f'must be > 0, got {t_min}')
    if t_min > t_max:
        raise ConfigError('single_support_min', f'must not exceed single_support_max '
                                                f'{t_max}, got {t_min}')
    if not config.timing_resolution > 0.0:
        raise ConfigError('timing_resolution', f'must be > 0, got {config.timing_resolution}')
    if config.step_timing_adaptation:
        nominal = config.step_duration - config.double_support_duration
        if not (t_min - 1e-9 <= nominal <= t_max + 1e-9):
            raise ConfigError('single_support_min', f'the nominal single support {nominal:g} s '
                                                    f'(step_duration - double_support_duration)'
                                                    f' must lie in [single_support_min, '
                                                    f'single_support_max] = [{t_min:g}, '
                                                    f'{t_max:g}]')


class StepTiming:
    """The candidate touchdown shifts d of the step after the last committed support.

    Args:
        config: the planner's parameters (GaitPlannerConfig: `single_support_min`, `_max`,
            `timing_resolution`, the timing, `freeze_time`).
    """

    def __init__(self, config):
        dt = config.sampling_period
        self.n_step = config.step_samples
        self.n_ds = config.double_support_samples
        self.n_freeze = max(1, int(round(config.freeze_time / dt)))
        # [samples]: T_min rounded up, T_max down (the bounds hold on the grid of delta)
        self.n_min = int(math.ceil(config.single_support_min / dt - 1e-9))
        self.n_max = int(math.floor(config.single_support_max / dt + 1e-9))
        self.n_resolution = max(1, int(round(config.timing_resolution / dt)))
        self.dt = dt

    def bounds(self, k: int, last_touchdown: int) -> tuple[int, int]:
        """(lowest, highest) shift d of T_1 = last_touchdown + n_step + d at tick k [samples].

        d_min makes the single support T_min long or T_1 = k + n_freeze + 1, whichever is
        later; d_max makes it T_max long. d_min > d_max: no shift is allowed.
        """
        nominal = self.n_step - self.n_ds   # the nominal single support [samples]
        lowest = max(self.n_min - nominal, k + self.n_freeze + 1 - last_touchdown - self.n_step)
        return lowest, self.n_max - nominal

    def candidates(self, k: int, last_touchdown: int, current: int) -> list[int]:
        """Shifts to try at tick k, after the plan's own (`current`) failed, in order.

        Every `timing_resolution` from the current shift both ways, plus the bounds
        themselves; the smallest change first, on a tie the shorter step (the cure of a push
        towards the swing foot or along the walk; away from it, a longer one: module
        docstring).
        """
        lowest, highest = self.bounds(k, last_touchdown)
        if lowest > highest:
            return []
        r = self.n_resolution
        shifts = {d for d in range(lowest, highest + 1) if (d - current) % r == 0}
        shifts.update((lowest, highest))
        shifts.discard(current)
        return sorted(shifts, key=lambda d: (abs(d - current), d))

    def single_support(self, shift: int) -> float:
        """The single support [s] of a step whose touchdown is shifted by `shift` samples."""
        return (self.n_step - self.n_ds + shift) * self.dt
