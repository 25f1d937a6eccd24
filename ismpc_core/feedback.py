"""From the observation to the state the QP plans from: delay, feedback, re-anchoring.

The gait planner (ismpc_core.planner) plans every tick from a state s_k; this module makes it
from what it observes (`StateFeedback`), and corrects the reference by what it measures of the
walk (`HeadingFeedback`, `VelocityIntegral`).

Two additions to the paper's loop, both parameters: integral action per step on the velocity
error (`velocity_integral_gain`, see `VelocityIntegral`), and how the measured state enters
(`feedback_mode`, gains `state_feedback_position/velocity`, see `StateFeedback.state`):

- 'state' (the paper, and the LIP plant's configuration with gains 1): the QP starts from
      s_k = s_pred,k + K (s_meas,k - s_pred,k),
  s_pred,k the planner's own prediction of tick k (eq. (4) with the ZMP it commanded), K = 1
  the measured state every tick, K = 0 the planner's own LIP;
- 'disturbance' (the robot's configuration, config/gait_planner.yaml): a kinematic whole-body
  controller puts its CoM where it is told, a few cycles late (the lag L = feedback_delay),
  and the robot's measured CoM is that plus what the controller cannot see (a tilt over a
  sole edge after a push, compliance, slip). The disturbance is the measurement against the
  reference sent L earlier, r_(k-L), minus its slow mean b (time constant
  `feedback_bias_time_constant`: estimator drift, a steady tracking offset), beyond a dead band
  beta (`feedback_deadband_*`: the tracking noise), times the gain K:
      d_k = m_k - r_(k-L),  b_k = b_(k-1) + a (d_k - b_(k-1)),  a = delta / (tau + delta)
      e_k = K dz_beta(d_k - b_k),  dz_beta(x) = sign(x) max(|x| - beta, 0)
  The QP plans from s_k = r_k + e_k (r_k: the planner's own state, which the controller is
  tracking), so the footsteps and the ZMP answer the push; the reference the controller is
  sent is the plan minus the disturbance, r_(k+1) = s_(k+1|k) - e_k, so the controller does not
  chase a displacement it did not cause (that chase, fed back again L later, is what integrates
  the lag with K = 1 in 'state' mode), and d_k never counts a correction twice. Below the dead
  band, e_k = 0 and the walk is planned exactly as with K = 0. Optionally the divergent
  component (DCM) xi = x + xdot / omega, the quantity of the stability constraint (14), is fed
  back alone (`state_feedback_dcm` K_xi, dead band `feedback_deadband_dcm` beta_xi; 0 = off,
  in the robot's configuration, where it measured no better: see docs/push-recovery.md):
      e_xi = K_xi dz_beta_xi(d_c + d_v / omega),  e_k += (e_xi / 2, omega e_xi / 2)
  (d_c, d_v: the bias-free position and velocity rows of d_k - b_k), so that the planned DCM
  moves by e_xi and the convergent component x - xdot / omega not at all. This is for a
  kinematically controlled robot, which puts its CoM where it is told: a plant that
  integrates the ZMP itself (the LIP plant) never receives the correction and runs away from
  the plan after a push; it needs 'state'.

The paper measures the state at t_k and plans at t_k. Through a middleware the state arrives
late: an observation stamped t_s < t_k (`PlannerObservation.stamp`) is first predicted to t_k
with the ZMP the planner itself commanded over [t_s, t_k] (`ZmpHistory`, exact LIP
propagation), and only then compared with the planner's own prediction by the feedback gains
(`delay_compensation`; see `StateFeedback.state`). A stamp more than half a sample after t_k,
or older than the horizon, is not used (the planner plans from its own prediction and says
so).

After the tick the planner's own next state is re-anchored (`StateFeedback.advance`): the
state the plan reaches at t_(k+1), minus e_k in 'disturbance' mode, is the prediction the next
tick's feedback compares with, and the reference the controller is sent.
"""

import collections
import math

import numpy as np

from ismpc_core.footsteps import wrap_angle
from ismpc_core.gait import SupportKind, rotation, wrap_float
from ismpc_core.lip import lip_transition
from ismpc_core.types import VelocityReference

# e_k = 0, shared: the offset of every tick that feeds nothing back ('state' mode, or before
# the disturbance feedback starts). Read-only; `StateFeedback.offset is NO_OFFSET` tells its
# readers that subtracting it would change nothing (x - (+0.0) is x for every float)
NO_OFFSET = np.zeros((2, 2))
NO_OFFSET.flags.writeable = False


def dead_zone(x, band: float) -> np.ndarray:
    """dz_beta(x) = sign(x) max(|x| - beta, 0), per component."""
    return np.sign(x) * np.maximum(np.abs(x) - band, 0.0)


def _xy(values) -> np.ndarray:
    """np.asarray(values, dtype=float).reshape(-1)[:2]: a float (2,) array itself (never
    written: its values are copied wherever they go)."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.shape == (2,):
        return values
    return np.asarray(values, dtype=float).reshape(-1)[:2]


def _copy2(values) -> np.ndarray:
    """np.array(values, dtype=float).reshape(2): for a float (2,) array its copy() (the same
    array, a third of the calls)."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.shape == (2,):
        return values.copy()
    return np.array(values, dtype=float).reshape(2)


class ZmpHistory:
    """The ZMP trajectory the planner commanded, to predict a late measurement to the tick time.

    Each tick j at time t_j starts the ZMP at z_j with the first control sample u_j of its plan
    (xdot_z^j of Xdot_z^j, step 2 of the paper's Sect. III-C), held for one sampling period
    delta: z(t) = z_j + (t - t_j) u_j, eq. (5) (the planner's model, and what the LIP plant
    does with walk/zmp_ref); then the ZMP rests until the next tick (a held or late tick). So
    z(t) is piecewise linear, and on every piece between the breakpoints {t_j, t_j + delta}
    the ZMP velocity is constant. Before the first recorded tick the ZMP is taken at rest at
    the first recorded z (the planner starts standing).

    On a piece of length h with constant u the LIP + ZMP-velocity system (eq. (1)-(4)),
    d/dt (x_c, xdot_c, x_z) = [[0, 1, 0], [w^2, 0, -w^2], [0, 0, 0]] s + (0, 0, 1) u, has the
    exact solution s(t + h) = A(h) s(t) + B(h) u (`ismpc_core.lip.lip_transition`: the matrix
    exponential in closed form, for any h > 0, not only the grid's delta). A measurement
    taken at t_s is carried to t_k by composing these transitions over the pieces of
    [t_s, t_k]: exact for the LIP, for stamps anywhere (timer jitter), with no external force.

    Args:
        sampling_period: delta [s].
        length: ticks kept (the oldest are dropped).
    """

    def __init__(self, sampling_period: float, length: int):
        self.period = float(sampling_period)
        self._ticks = collections.deque(maxlen=int(length))  # (t_j [s], z_j (2,), u_j (2,))
        self._transitions = {}  # (omega, h) -> lip_transition(omega, h), never written

    def clear(self) -> None:
        """Forget every tick (a reset)."""
        self._ticks.clear()

    def record(self, time: float, zmp, zmp_velocity) -> None:
        """A tick at `time` [s] commanded the ZMP from `zmp` [m] at `zmp_velocity` [m/s].

        A tick at or before a recorded one replaces it and everything after it.
        """
        while self._ticks and self._ticks[-1][0] >= time:
            self._ticks.pop()
        self._ticks.append((float(time), _copy2(zmp), _copy2(zmp_velocity)))

    def zmp_at(self, t: float, default) -> np.ndarray:
        """The commanded ZMP at time t [s] (`default` when nothing is recorded)."""
        if not self._ticks:
            return np.array(default, dtype=float).reshape(2)
        # the last tick at or before t: the times increase (`record`), and t is usually a
        # tick or two back, so the search runs from the newest tick
        for tick in reversed(self._ticks):
            if not tick[0] > t:  # (not <=: a NaN t takes the newest tick, as a forward scan)
                t_j, z_j, u_j = tick
                return z_j + u_j * min(t - t_j, self.period)
        return self._ticks[0][1].copy()

    def pieces(self, t_from: float, t_to: float) -> list[tuple[float, np.ndarray]]:
        """(duration [s], ZMP velocity [m/s]) of the constant-velocity pieces of [t_from, t_to].

        The timeline, in order: at rest before the first tick, then per tick its ramp (until
        the next tick at the latest) and its rest until the next tick. Only the ticks from
        the last one at or before t_from to the first one at or after t_to can overlap the
        interval (every piece before ends by t_from, every piece after starts at t_to), so
        only those are walked: the same pieces as the whole timeline's, in the same order.
        """
        result = []
        ticks = self._ticks
        n = len(ticks)
        rest = np.zeros(2)
        start = n - 1
        while start > 0 and ticks[start][0] > t_from:
            start -= 1
        if n == 0:
            timeline = [(-math.inf, math.inf, rest)]
        else:
            timeline = [(-math.inf, ticks[0][0], rest)] if start == 0 else []
        for j in range(max(start, 0), n):
            t_j, _, u_j = ticks[j]
            if t_j >= t_to:
                break
            t_next = ticks[j + 1][0] if j + 1 < n else math.inf
            ramp_end = min(t_j + self.period, t_next)
            timeline += [(t_j, ramp_end, u_j), (ramp_end, t_next, rest)]
        for a, b, u in timeline:
            h = min(b, t_to) - max(a, t_from)
            if h > 1e-12:  # [s] below this a piece is rounding, not time
                result.append((h, u))
        return result

    def propagate(self, omega: float, com_position, com_velocity, zmp, t_from: float,
                  t_to: float) -> np.ndarray:
        """The LIP state at t_to of a CoM measured at t_from, under the commanded ZMP motion.

        Args:
            omega: w of eq. (1) [1/s].
            com_position: CoM (x, y) at t_from [m].
            com_velocity: CoM (vx, vy) at t_from [m/s].
            zmp: the ZMP (x, y) at t_from [m] (usually `zmp_at(t_from, ...)`).
            t_from: the measurement's time [s].
            t_to: the prediction's time [s], >= t_from.

        Returns:
            Rows (CoM position, CoM velocity, ZMP) at t_to, columns (x, y).
        """
        state = np.empty((3, 2))  # (the rows as np.stack would stack them, at a third of
        state[0], state[1], state[2] = com_position, com_velocity, zmp  # its cost)
        transitions = self._transitions
        for h, u in self.pieces(t_from, t_to):
            # s(t + h) = A(h) s(t) + B(h) u, eq. (4) exact; a loop at a steady delay has the
            # same few piece lengths every tick, so their (A, B) are kept
            found = transitions.get((omega, h))
            if found is None:
                if len(transitions) >= 64:
                    transitions.clear()
                found = transitions[omega, h] = lip_transition(omega, h)
                for a in found:
                    a.flags.writeable = False
            A, B = found
            state = A @ state + np.outer(B, u)
        return state


class StateFeedback:
    """The state the QP starts from at each tick, and the prediction it is compared with.

    Args:
        config: the planner's parameters (ismpc_core.planner.GaitPlannerConfig: the timing,
            `feedback_mode`, its gains, dead bands, delay and bias time constant,
            `delay_compensation`).
        model: the planner's LIP (ismpc_core.lip.LipModel).
    """

    def __init__(self, config, model):
        self.config = config
        self.dt = dt = config.sampling_period
        self.model = model
        self.omega = model.omega
        N = config.horizon_steps
        # K of the 'state' feedback per row (CoM position, CoM velocity), see state
        self._state_gains = np.array([[config.state_feedback_position],
                                      [config.state_feedback_velocity]])
        self._state_gains_list = self._state_gains[:, 0].tolist()  # (K_position, K_velocity)
        # the 'disturbance' feedback's gains and dead bands per row, the same columns
        self._feedback_gains = self._state_gains
        self._feedback_bands = np.array([[config.feedback_deadband_position],
                                         [config.feedback_deadband_velocity]])
        # an observation may be at most one horizon old: 2 N ticks cover that with room for
        # ticks closer than delta (a timer catching up)
        self.max_observation_age = N * dt  # [s]
        self.history = ZmpHistory(dt, 2 * N + 2)
        self.n_delay = int(round(config.feedback_delay / dt))
        # disturbance feedback: the state planned from at each of the last ticks (see state)
        self._planned_states = collections.deque(maxlen=max(self.n_delay, 1))
        self.reset(np.zeros(2))

    def reset(self, zmp, keep_frame: bool = False, frame_offset=None) -> None:
        """Standing, the ZMP at `zmp` (x, y) [m]; nothing observed or planned yet.
        `keep_frame`: keep the learnt offset of the measurement from the plan's frame
        (`frame_offset`): a restart in the same frame (from the feet whole_body stands on),
        whose first measured state is then taken in the plan's frame, not the odometry's.
        `frame_offset`: that offset as it is now, rows (CoM position, velocity), when the
        caller knows it (the measured CoM minus where whole_body has it): it replaces the
        learnt one, which a stall of the controller has pulled towards the plan's runaway."""
        bias = self._deviation_bias if keep_frame and hasattr(self, '_deviation_bias') \
            else None
        if frame_offset is not None:
            given = np.array(frame_offset, dtype=float).reshape(2, 2)
            bias = given if np.all(np.isfinite(given)) else bias
        self.zmp = np.array(zmp, dtype=float)  # the commanded ZMP at the next tick [m]
        self.last_state = None  # the planner's own state at the next tick (see advance)
        self.history.clear()
        self._planned_states.clear()
        self.offset = np.zeros((2, 2))  # e_k: (position, velocity) rows
        self._deviation_bias = bias
        self.divergence = 0.0  # [m] |measured - planned CoM| of the last tick (see state)
        self.replanned = False  # the last tick planned from the measured state
        self._replan_reason = ''  # request_replan's, for the next tick
        # the last plan's remaining ZMP velocities, its state s_(k+1|k) at _plan_time, and the
        # e_k taken off it (catch_up)
        self._plan_controls = np.zeros((0, 2))
        self._plan_time = None
        self._plan_state = None
        self._plan_offset = np.zeros((2, 2))

    def observation_age(self, observation, time: float) -> tuple[float, str]:
        """How old an observation is at the tick `time` [s], and why it is unusable ('' = ok).

        The age is time - stamp (0 without a stamp). Ages within 1 us of 0 are 0 (float
        rounding of equal clock readings), so an undelayed loop is planned bit for bit as
        without stamps. A stamp up to half a sample after `time` is the same sample (0);
        later, it is from the future: a clock mismatch, not a measurement of this tick. Older
        than the horizon, the planner has nothing to predict it with.
        """
        stamp = getattr(observation, 'stamp', None)
        if stamp is None:
            return 0.0, ''
        try:
            age = float(time) - float(stamp)
        except (TypeError, ValueError):
            return 0.0, f'observation stamp {stamp!r} is not a time'
        if not math.isfinite(age):
            return 0.0, f'observation stamp {stamp!r} is not finite'
        if age < -0.5 * self.dt:
            return age, (f'observation stamped {-age:.4f} s after the tick time {time:.4f} s '
                         f'(a clock mismatch)')
        if age > self.max_observation_age:
            return age, (f'observation {age:.4f} s old, older than the horizon '
                         f'{self.max_observation_age:.2f} s')
        return (age if age > 1e-6 else 0.0), ''

    def state(self, observation, time: float) -> tuple[np.ndarray, list[str]]:
        """The state the QP starts from at the tick `time`: measured, delayed, fed back.

        A measurement stamped t_s = time - age (age > 0: the loop's delay) is first carried
        to t_k = time with the ZMP the planner commanded over [t_s, t_k] (`ZmpHistory`: the
        exact LIP transition per piece, eq. (4)), so that the feedback compares like with
        like: s = s_pred(t_k) + K (s_meas(t_k | t_s) - s_pred(t_k)). Without that, K = 1
        plans from where the CoM was `age` ago as if it were there now (at 20 ms and 0.1 m/s,
        2 mm behind), every tick.

        In 'disturbance' mode (module docstring) the comparison is with the state planned
        `feedback_delay` earlier instead, and the fed-back part e_k is kept in `offset`:
        `advance` subtracts it from the reference sent and from the planner's next state.
        Until a full delay of planned states exists (after a reset), nothing is fed back.
        """
        notes = []
        self.offset = NO_OFFSET  # e_k: (position, velocity) rows
        self.replanned = False
        gap = self.catch_up(time)
        if gap:
            notes.append(f'{gap} ticks missed: the plan followed through them')
        if observation is None:  # nothing measured (a stalled estimator): the plan goes on
            return self.predicted_state(), ['no observation: planning from the predicted state']
        zmp = self.zmp
        observed_zmp = None
        try:
            com, vel = _xy(observation.com_position), _xy(observation.com_velocity)
            if observation.zmp is not None:
                measured = np.asarray(observation.zmp, dtype=float).reshape(-1)[:2]
                if np.all(np.isfinite(measured)):
                    zmp = observed_zmp = measured
                else:
                    notes.append('observed ZMP not finite: using the planned one')
        except (AttributeError, TypeError, ValueError):
            com = vel = np.full(2, np.nan)
        com_list, vel_list = com.tolist(), vel.tolist()
        if com.size != 2 or vel.size != 2 or not (
                math.isfinite(sum(com_list) + sum(vel_list))  # (a finite sum: all finite)
                or all(math.isfinite(v) for v in com_list + vel_list)):
            predicted = self.predicted_state()
            notes.append('observation not usable (non-finite or misshaped): planning from the '
                         'predicted state')
            return predicted, notes
        age, problem = self.observation_age(observation, time)
        if problem:
            notes.append(f'{problem}: planning from the predicted state')
            return self.predicted_state(), notes
        if age > 0.0 and self.config.delay_compensation:
            t_s = time - age
            # the ZMP at t_s: measured, else commanded (before any command: the reset's)
            z_s = observed_zmp if observed_zmp is not None else \
                self.history.zmp_at(t_s, self.zmp)
            late = self.history.propagate(self.omega, com, vel, z_s, t_s, time)
            com, vel = late[0], late[1]
            if observed_zmp is not None:
                zmp = late[2]
        predicted = self.last_state
        c = self.config
        if c.feedback_mode == 'state' and predicted is not None and age == 0.0 and \
                predicted.shape == (3, 2):
            # the paper's loop, in Python floats: the same IEEE operations, element by
            # element, as the array code below (which a delayed observation takes), at a
            # third of the numpy calls
            (mx, my), (mvx, mvy) = com_list, vel_list
            (px, py), (pvx, pvy), _ = predicted.tolist()
            self.divergence = math.hypot(mx - px, my - py)
            if self._diverged(notes):
                return np.array([com_list, vel_list, np.asarray(zmp, dtype=float).tolist()]), \
                    notes
            kp, kv = self._state_gains_list
            used = np.empty((3, 2))  # (entry by entry: a third of np.array's cost)
            used[0, 0] = px + kp * (mx - px)
            used[0, 1] = py + kp * (my - py)
            used[1, 0] = pvx + kv * (mvx - pvx)
            used[1, 1] = pvy + kv * (mvy - pvy)
            used[2] = zmp
            return used, notes
        measured = np.empty((3, 2))  # (np.stack costs three times as much)
        measured[0], measured[1], measured[2] = com, vel, zmp
        if predicted is None:
            # nothing planned to compare with (the start, or a gap beyond the last plan):
            # the measured state, in the plan's frame (minus the bias, if one was learnt)
            measured[:2] -= self.frame_offset()
            return measured, notes
        # s = s_pred + K (s_meas - s_pred) on the CoM position and velocity: K = 1 is the
        # paper's loop (the state is measured every tick); K < 1 filters what a kinematic
        # controller's tracking error and a noisy estimator feed back into the plan
        used = measured
        if c.feedback_mode == 'state':
            self.divergence = math.hypot(*(measured[0] - predicted[0]).tolist())
            if self._diverged(notes):
                return measured, notes
            # both rows at once: row r is predicted[r] + K_r (measured[r] - predicted[r])
            used[:2] = predicted[:2] + self._state_gains * (measured[:2] - predicted[:2])
            return used, notes
        used[0], used[1] = predicted[0], predicted[1]
        if self.n_delay == 0:
            lagged = predicted
        elif len(self._planned_states) < self.n_delay:
            return used, notes
        else:
            lagged = self._planned_states[0]
        deviation = np.empty((2, 2))  # rows (CoM, velocity); np.stack costs three times this
        deviation[0], deviation[1] = com, vel
        deviation -= lagged[:2]
        if c.feedback_bias_time_constant > 0.0:
            # slow part of the deviation (estimator drift, a steady tracking offset) is bias,
            # not a disturbance: low-pass it (alpha = delta / (tau + delta)) and remove it
            if self._deviation_bias is None:
                self._deviation_bias = deviation.copy()
            alpha = self.dt / (c.feedback_bias_time_constant + self.dt)
            self._deviation_bias += alpha * (deviation - self._deviation_bias)
            deviation = deviation - self._deviation_bias
        self.divergence = math.hypot(*deviation[0].tolist())
        if self._diverged(notes):
            # the plan restarts from the robot: what was planned before no longer compares.
            # The robot's state in the plan's frame is the measurement minus the bias b (the
            # estimator's odometry drifts against the plan's frame; b is that offset, plus
            # a steady tracking offset): s_k = m_k - b_k. Planned from m_k itself, the
            # reference would jump by b (5 cm after a long walk) and the controller with it.
            self._planned_states.clear()
            used[0], used[1] = com, vel
            used[:2] -= self.frame_offset()
            return used, notes
        # K_r dz(d_r) of both rows at once (per element, the same floats as row by row)
        self.offset = self._feedback_gains * dead_zone(deviation, self._feedback_bands)
        if c.state_feedback_dcm > 0.0:
            # divergent component only: e_xi = K_xi dz(d_c + d_v / omega) split so that the
            # planned DCM moves by e_xi and the convergent component x - xdot / omega not:
            # (e_c, e_v) = (e_xi / 2, omega e_xi / 2)
            dcm = dead_zone(deviation[0] + deviation[1] / self.omega, c.feedback_deadband_dcm)
            e_dcm = c.state_feedback_dcm * dcm
            self.offset[0] += 0.5 * e_dcm
            self.offset[1] += 0.5 * self.omega * e_dcm
        used[:2] = predicted[:2] + self.offset
        return used, notes

    def request_replan(self, reason: str) -> None:
        """Plan the next tick from the measured state whatever the divergence (the support
        was re-anchored on a foot that is not where the plan had it: the CoM planned for
        that step is not where the robot is either). `reason` goes into the notes."""
        self._replan_reason = str(reason)

    def frame_offset(self) -> np.ndarray:
        """The measurement's offset from the plan's frame, rows (CoM position, velocity) [m,
        m/s]: the slow mean b_k of the 'disturbance' feedback (module docstring), zero in
        'state' mode (the plan starts from the measurement there) or before any deviation.
        A measured position minus its first row is where the plan's frame has it."""
        if self.config.feedback_mode != 'disturbance' or self._deviation_bias is None:
            return np.zeros((2, 2))
        return self._deviation_bias.copy()

    def _diverged(self, notes: list) -> bool:
        """Whether the measured CoM is beyond `replan_divergence` from the planned one: the
        plan then starts from the measured state this tick (the paper's loop, Fig. 7: a
        push moves the state and the QP re-plans from it; here also a step not taken, or a
        controller that held while the plan went on). Until then the feedback's gain and
        dead band filter what a kinematic controller's tracking and the estimator's noise
        feed back. The next states are the planner's own again, from the measured one."""
        reason, self._replan_reason = self._replan_reason, ''
        if reason:
            self.replanned = True
            notes.append(f'{reason}: planned from the measured state')
            return True
        bound = self.config.replan_divergence
        if bound <= 0.0 or not self.divergence > bound:
            return False
        self.replanned = True
        notes.append(f'measured CoM {self.divergence * 1e3:.0f} mm from the plan (> '
                     f'replan_divergence {bound * 1e3:.0f} mm): planned from the measured '
                     'state')
        return True

    def catch_up(self, time: float) -> int:
        """Carry the planner's own state along its last plan to the tick `time` [s].

        The state the next tick compares with (`last_state`, r_(k+1)) is for t_k + delta. A
        tick that comes later (the planner's process stalled, a timer that fell behind) has
        missed ticks in between, during which the controller followed the last plan: the
        whole-body node plays `walk/com_prediction`, the LIP plant the ZMP it was sent. So
        the planner's state at t_(k+m) is the last plan's, eq. (4) applied with its own
        controls u_(k+1), ..., u_(k+m-1) of the horizon, minus the e_k that tick took off
        (0 in 'state' mode), as the reference of every tick is (`advance`):
            s_(j+1|k) = A s_(j|k) + B u_j,  r_j = s_(j|k) - e_k,  j = k+1, ..., k+m,
        which is the CoM the planner published as `walk/com_prediction` at tick k. Each of
        these ticks enters the ZMP history (the delay compensation of a measurement stamped
        in the gap) and the lagged states of the 'disturbance' feedback, as if the planner
        had ticked with e_j = e_k. Beyond the horizon the whole-body node holds the posture
        the prediction ended in: the state is that end, at rest, the ZMP under the CoM.
        Without this a stalled planner resumed from the state it had before the stall,
        `m delta` behind the robot and its own footstep schedule (which runs on the clock),
        and re-planned a step with the CoM where it was (a 0.3 s stall: 25 mm behind; the
        next steps 65 mm wide: a fall).

        Returns:
            The number of ticks carried over (0: on time).
        """
        last, t = self.last_state, self._plan_time
        if last is None or t is None or not isinstance(time, (int, float)) or \
                not math.isfinite(time):
            return 0
        missed = int(round((time - t) / self.dt))
        if missed <= 0:
            return 0
        controls = self._plan_controls
        beyond = missed > len(controls) + 1
        plan, offset = self._plan_state, self._plan_offset
        disturbance = self.config.feedback_mode == 'disturbance'
        for j in range(min(missed, len(controls) + 1)):
            u = controls[j] if j < len(controls) else np.zeros(2)
            if disturbance:
                virtual = plan.copy()
                virtual[:2] -= offset
                self._planned_states.append(virtual)
            self.history.record(t + j * self.dt, plan[2], u)
            plan = self.model.integrate(plan, u, self.dt)
        if beyond:
            # beyond the last plan's horizon the controller held the posture the plan ended
            # in (whole_body holds once the prediction ends): standing there, at rest, the
            # ZMP under the CoM; a fresh estimate then corrects it, a step that went on in
            # the schedule meanwhile is re-planned from whole_body's walk/contacts
            plan = plan.copy()
            plan[1] = 0.0
            plan[2] = plan[0]
            self._planned_states.clear()
            self.history.record(t + missed * self.dt - self.dt, plan[2], np.zeros(2))
        self._plan_controls = controls[missed:]
        self._plan_time = t + missed * self.dt
        self._plan_state = plan
        state = plan.copy()
        state[:2] -= offset
        self.last_state = state
        self.zmp = state[2].copy()
        return missed

    def predicted_state(self) -> np.ndarray:
        """The planner's own state at this tick (before any: at rest over the ZMP)."""
        last = self.last_state
        if last is None:
            return np.stack([self.zmp, np.zeros(2), self.zmp])
        return last

    def advance(self, time: float, state: np.ndarray, control, controls=None) -> np.ndarray:
        """The planner's state at the next tick: from `state` at `time` [s] with the ZMP
        velocity `control` [m/s] over delta (eq. (4)), re-anchored. `controls`: the whole
        plan's ZMP velocities (`control` first), kept for `catch_up` after missed ticks.

        In 'disturbance' mode the fed-back e_k is taken off again, r_(k+1) = s_(k+1|k) - e_k
        (module docstring), and the state planned from, minus e_k, is kept for the comparison
        `feedback_delay` later. The commanded ZMP goes into the history (delay compensation).

        Returns:
            The next state (3, 2): the reference to send and the next tick's prediction.
        """
        nxt = self.model.integrate(state, control, self.dt)
        self.zmp = nxt[2].copy()
        self._plan_state = nxt
        # (NO_OFFSET is read-only: kept as it is)
        self._plan_offset = self.offset if self.offset is NO_OFFSET else self.offset.copy()
        if self.config.feedback_mode == 'disturbance':
            virtual = state.copy()
            virtual[:2] -= self.offset
            self._planned_states.append(virtual)
            nxt = nxt.copy()
            nxt[:2] -= self.offset
        self.last_state = nxt
        self._plan_time = float(time) + self.dt
        # (a view: each tick's controls are a fresh array the planner does not write again)
        if controls is None:
            self._plan_controls = np.zeros((0, 2))
        elif type(controls) is np.ndarray and controls.dtype == np.float64 and \
                controls.ndim == 2 and controls.shape[1] == 2:
            self._plan_controls = controls[1:]  # (the planner's (N, 2) controls: a view)
        else:
            self._plan_controls = np.asarray(controls, dtype=float).reshape(-1, 2)[1:]
        self.history.record(time, state[2], control)
        return nxt

    def hold(self, time) -> None:
        """The ZMP is held where it is from `time` [s] on (an emergency stop)."""
        self._plan_controls = np.zeros((0, 2))  # the ZMP rests: no plan to follow
        if isinstance(time, (int, float)) and math.isfinite(time):
            self.history.record(time, np.asarray(self.zmp, dtype=float), np.zeros(2))


class HeadingFeedback:
    """Yaw-rate correction towards the commanded heading (see `correct`).

    Args:
        config: the planner's parameters (GaitPlannerConfig: `heading_feedback_gain`,
            `heading_feedback_deadband`, `max_yaw_rate`, the timing).
    """

    def __init__(self, config):
        self.config = config
        self.dt = dt = config.sampling_period
        # the errors of the last gait cycle [rad]
        self._errors = collections.deque(
            maxlen=max(int(round(2.0 * config.step_duration / dt)), 1))
        self.reset(0.0)

    def reset(self, yaw: float) -> None:
        """Facing `yaw` [rad], as commanded."""
        self.commanded = float(yaw)  # [rad] yaw plus the integral of the command
        self._errors.clear()

    def correct(self, observation, ref: VelocityReference, walk: bool,
                notes: list) -> VelocityReference:
        """Yaw-rate correction towards the commanded heading (heading_feedback_gain; 0 = off).

        The commanded heading integrates the yaw-rate command, psi_c,k+1 = psi_c,k + delta
        wz_ref (from the reset's yaw). A push that turns the robot on its support sole (slip,
        which the plan cannot see) leaves the measured heading psi behind psi_c; the plan then
        turns at wz_ref + k_psi dz(e_k), saturated at max_yaw_rate (dz: the dead band
        `heading_feedback_deadband`), until the robot faces where it was told to, so that the
        commanded velocity holds in the world frame. Only while walking; standing, psi_c
        follows psi (nothing to correct).

        e_k is the mean of wrap(psi_c,i - psi_i) over the last gait cycle (two steps,
        2 T_step / delta ticks; fewer just after the walk starts): the torso's yaw sways
        back and forth with every step, and fed back tick by tick, that sway (+-0.02 rad on
        the NAO) alternated the footsteps' yaws, which shifted every other footstep by
        +-4 mm along the walk (a limp: 0.024 / 0.016 m steps for 0.02). Over a whole cycle
        the sway averages out; a turn's lag does not enter, since psi_c and psi are taken at
        the same ticks. The mean lags a step change by half a cycle (0.25 s on the NAO).

        Args:
            observation: its `heading` [rad] (None: not measured, nothing corrected).
            ref: the reference to correct.
            walk: whether the planner walks this tick.
            notes: the tick's messages (appended to).
        """
        c = self.config
        heading = getattr(observation, 'heading', None)
        if c.heading_feedback_gain <= 0.0 or heading is None:
            return ref
        try:
            heading = float(heading)
        except (TypeError, ValueError):
            heading = math.nan
        if not math.isfinite(heading):
            notes.append('observed heading not finite: no heading correction')
            return ref
        if not walk:
            self.commanded = heading
            self._errors.clear()
            return ref
        # (wrap_float and min/max: wrap_angle's and np.clip's floats, for one float)
        self._errors.append(wrap_float(self.commanded - heading))
        error = math.fsum(self._errors) / len(self._errors)
        band = c.heading_feedback_deadband
        error = math.copysign(max(abs(error) - band, 0.0), error)
        self.commanded = wrap_float(self.commanded + self.dt * ref.wz)
        wz = float(min(max(ref.wz + c.heading_feedback_gain * error, -c.max_yaw_rate),
                       c.max_yaw_rate))
        return VelocityReference(ref.vx, ref.vy, wz)


class VelocityIntegral:
    """Integral action per step on the velocity error (`velocity_integral_gain`; 0 = off).

    With the footsteps a, b, c of three consecutive STEPs, the gait's midline moved by
    (c - a) / 2 in one step: v_step = R(psi)' (c - a) / (2 T_step) in the heading frame (over
    the steps' own time from a's touchdown to c's when the step timing adaptation changed it).
    I += gain (v_ref - v_step), and the planner tracks v_ref + I. Cost (15) alone leaves a
    steady-state error (the plan keeps promising the velocity later in the horizon, most
    visibly sideways: 0.0137 of 0.02 m/s on the LIP); the integral removes it. I is
    bounded by half the reference plus 1 cm/s, and cleared when stopping.

    Args:
        config: the planner's parameters (GaitPlannerConfig: `velocity_integral_gain`,
            `step_duration`).
    """

    def __init__(self, config):
        self.gain = config.velocity_integral_gain
        self.step_duration = config.step_duration
        self.step_samples = config.step_samples
        self.dt = config.sampling_period
        self.value = np.zeros(2)  # I, in the heading frame [m/s]

    def clear(self) -> None:
        self.value = np.zeros(2)

    def update(self, steps, ref: VelocityReference, walk: bool) -> None:
        """One landed support: `steps`, the supports ending with it (ismpc_core.gait.Support;
        three consecutive STEPs count), under the command `ref` (walking when `walk`)."""
        gain = self.gain
        if gain <= 0.0 or len(steps) < 3 or not walk:
            return
        a, _, c = steps[-3:]
        if any(s.kind is not SupportKind.STEP for s in steps[-3:]):
            return
        psi = c.yaw + float(wrap_angle(a.yaw - c.yaw)) / 2.0
        # two steps of T_step; an adapted step (ismpc_core.timing) took its own time
        elapsed = c.touchdown - a.touchdown
        duration = 2.0 * self.step_duration if elapsed == 2 * self.step_samples else \
            elapsed * self.dt
        v_step = rotation(psi).T @ (np.asarray(c.position) - np.asarray(a.position)) / \
            duration
        command = np.array([ref.vx, ref.vy])
        bound = 0.5 * np.abs(command) + 0.01
        self.value = np.clip(self.value + gain * (command - v_step), -bound, bound)
