"""The walking command between `cmd_vel` and the planner: saturation, timeout, rate limit.

A teleop (a joystick, a navigation stack) publishes `geometry_msgs/Twist` at its own rate and
may send anything: a step from 0 to `linear.x: 100`, three saturated axes at once, or nothing
at all when it crashes or its network link drops. `CommandShaper` turns that stream into the
velocity reference the gait planner is given every tick, in three stages, and a fourth, a
hold while the robot cannot walk yet:

1. Saturation (`saturate`). Each component is normalised by its limit in its direction,
   r = (vx / Vx, vy / Vy, wz / Wz) with Vx the forward limit for vx >= 0 and the backward one
   below, so that r = (1, 0, 0) is the fastest forward walk, (0, 0, -1) the fastest right
   turn. The planner's own saturation (`GaitPlanner`) clips each r_i to [-1, 1]: the box.
   Its corners are not walkable on the robot: (1, 1, 0) and (1, 0, 1) fall within 3-6 s
   (0.2 m/s forward with 0.1 m/s sideways or 0.6 rad/s), while every axis alone and
   (0.85, 0.85, 0.85), (0.9, 0.9, 0), (0.9, 0, 0.9), (0, 1, 1), (1, 0.5, 0), (1, 0, 0.5)
   walk 10 s (docs/commands-and-recovery.md). Here each r_i is clipped to [-1, 1] first (a
   teleop's axes are independent: `linear.x: 100, angular.z: 100` means full speed and full
   turn, whatever the units), then a command whose p-norm ||r||_p = (sum |r_i|^p)^(1/p)
   exceeds 1 is scaled by 1 / ||r||_p: it keeps its direction in r and lands on the unit
   sphere of the p-norm. Along an axis ||r||_p = |r_i| for every p, so the single-axis
   limits are the planner's; p -> inf is the box. With p = 6,
   the default, (1, 1, 0) becomes 0.891 (1, 1, 0), (1, 1, 1) becomes 0.833 (1, 1, 1), and
   the 80 % combinations (0.8, 0.8, 0.8) (||r||_6 = 0.961) pass unchanged. p = 0 turns the
   coupling off: each component is clipped to its limit alone (the planner's box).
   The unit ball of a p-norm with p >= 1 lies inside the box (||r||_inf <= ||r||_p), so the
   planner's own clipping never acts on the result.

2. Timeout. The target is the last accepted command until `timeout` seconds pass without a
   new one, then zero: a silent teleop stops the robot with the planner's normal stop, as
   ros2_controllers' diff_drive_controller does with its `cmd_vel_timeout`. Before any
   command the target is zero. A command that is not finite is refused (`receive` says why)
   and does not refresh the timeout: a stream of NaN is a silent teleop. Unlike a zero
   command, which the rate limit below slows down to, a timeout sets the reference to zero at
   once: the stop should not wait for a teleop that is gone, and the planner's stop (its
   closing step) is walkable from every walkable command (each limit scenario stops from its
   command in one step), so the robot stands within the timeout plus the step in progress
   and the closing step; the planner node passes the timeout's stop as urgent
   (`GaitPlanner.step`), which lands the step in progress staggered when a closing step beside
   the other foot is infeasible (`stop_stagger`): within the timeout plus one step.

3. Rate limit. The reference u moves towards the target g at bounded rates per component:
   while |u| grows (speeding up, from rest or on the same side of zero) at most the
   acceleration a, while |u| shrinks (slowing down, towards zero or a smaller value of the
   same sign) at most the deceleration d. A reversal (u and g of opposite signs) first
   decelerates to 0 at d, then accelerates at a, within the same update when the time
   allows. Over an update of length dt, from rest to a target g the reference reaches g
   after |g| / a; from u to a stop after |u| / d. The linear components vx, vy share the
   linear limits, wz has the angular ones; each component is limited on its own (the
   direction of a combined command may bend during the ramp when the components' ramps
   end at different times). An infinite limit is a step. As the components ramp on their
   own, the reference between two commands (from a full turn to full speed forward: vx
   grows at a, wz shrinks at d) could pass outside the p-ball although both commands are
   inside it; the growing components' increments are then scaled down to stay on its
   surface (`_within`), which only slows them: the reference stays walkable all along.

4. Hold (`CommandShaper.hold`). While the robot cannot walk yet (the whole-body controller
   below the planner is still standing it up, `ReadyGate`), the target is zero whatever
   arrives: the reference slows down to zero at the deceleration limits (from rest it stays
   at rest). Commands are still received and their timeout still runs; once released, the
   reference accelerates from where it is towards the last command at the acceleration
   limits, as from any stand.

So a step from standing to any command reaches the saturated command after at most
max_i |g_i| / a_i, a zero command is reached max_i |u_i| / d_i after it arrives, and a
silent teleop's robot is given a zero reference `timeout` after its last command; the
planner then closes the gait.

Times are the caller's clock [s] (the node clock: sim time under ROS and in the standalone
runtime). A time that goes backwards (a clock jump) makes the last command stale: the
reference is zero until a new command arrives (nothing old is held), and no time passes for
the rate limit.
"""

from dataclasses import dataclass
import math

from ismpc_core.types import VelocityReference

ZERO = VelocityReference()


def _limit(name: str, value: float, allow_inf: bool = True) -> float:
    value = float(value)
    if math.isnan(value) or value < 0.0 or (not allow_inf and math.isinf(value)):
        raise ValueError(f'{name} must be a non-negative number{"" if allow_inf else ", finite"}'
                         f', got {value}')
    return value


@dataclass(frozen=True)
class CommandLimits:
    """What a command may be and how fast it may change (see the module docstring).

    Attributes:
        max_forward: vx limit forward [m/s] (the planner's max_forward_velocity).
        max_backward: -vx limit walking backwards [m/s].
        max_lateral: |vy| limit [m/s].
        max_yaw_rate: |wz| limit [rad/s].
        exponent: p of the combined saturation ||r||_p <= 1 (>= 1), 0 = each component
            clipped alone (the planner's box).
        linear_acceleration: bound on d|v|/dt of vx and vy while |v| grows [m/s^2] (inf: none).
        linear_deceleration: while |v| shrinks [m/s^2].
        angular_acceleration: bound on d|wz|/dt while |wz| grows [rad/s^2].
        angular_deceleration: while |wz| shrinks [rad/s^2].
    """

    max_forward: float
    max_backward: float
    max_lateral: float
    max_yaw_rate: float
    exponent: float = 6.0
    linear_acceleration: float = math.inf
    linear_deceleration: float = math.inf
    angular_acceleration: float = math.inf
    angular_deceleration: float = math.inf

    def __post_init__(self):
        for name in ('max_forward', 'max_backward', 'max_lateral', 'max_yaw_rate'):
            _limit(name, getattr(self, name), allow_inf=False)
        for name in ('linear_acceleration', 'linear_deceleration', 'angular_acceleration',
                     'angular_deceleration'):
            if _limit(name, getattr(self, name)) == 0.0:
                raise ValueError(f'{name} must be positive (inf: no limit), got 0')
        p = float(self.exponent)
        if not (p == 0.0 or 1.0 <= p < math.inf):
            raise ValueError(f'exponent must be 0 (off) or a finite p >= 1, got {p}')

    @classmethod
    def from_planner(cls, config, **rates) -> 'CommandLimits':
        """The velocity limits of a GaitPlannerConfig (`max_*_velocity`, `max_yaw_rate`),
        with the exponent and rate limits given as keywords."""
        return cls(config.max_forward_velocity, config.max_backward_velocity,
                   config.max_lateral_velocity, config.max_yaw_rate, **rates)


def _clip(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


def saturate(command: VelocityReference, limits: CommandLimits) -> VelocityReference:
    """The command within the limits: step 1 of the module docstring.

    Raises:
        ValueError: a component is not finite.
    """
    values = (float(command.vx), float(command.vy), float(command.wz))
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f'command not finite: {values}')
    scales = (limits.max_forward if values[0] >= 0.0 else limits.max_backward,
              limits.max_lateral, limits.max_yaw_rate)
    # the box (an axis of limit 0 is 0); with the exponent 0, that is all
    values = tuple(_clip(v, -s, s) for v, s in zip(values, scales))
    if limits.exponent == 0.0:
        return VelocityReference(*values)
    size = norm(VelocityReference(*values), limits)
    if size <= 1.0:
        return VelocityReference(*values)
    # r_i / ||r||_p in [-1, 1] exactly (|r_i| <= ||r||_p, and division rounds correctly), so
    # the result is within each limit
    return VelocityReference(*(_clip((v / s) / size, -1.0, 1.0) * s if s > 0.0 else 0.0
                               for v, s in zip(values, scales)))


def norm(command: VelocityReference, limits: CommandLimits) -> float:
    """||r||_p of a command (the infinity norm, the box's, when the exponent is 0; inf for a
    non-zero component of a zero limit), with the largest |r_i| factored out so that a
    1e300 command does not overflow."""
    values = (float(command.vx), float(command.vy), float(command.wz))
    scales = (limits.max_forward if values[0] >= 0.0 else limits.max_backward,
              limits.max_lateral, limits.max_yaw_rate)
    ratios = [abs(v) / s if s > 0.0 else (math.inf if v else 0.0)
              for v, s in zip(values, scales)]
    largest = max(ratios)
    if largest == 0.0 or math.isinf(largest) or limits.exponent == 0.0:
        return largest
    p = limits.exponent
    return largest * sum((r / largest) ** p for r in ratios) ** (1.0 / p)


def _within(now, moved, limits: CommandLimits, iterations: int = 40):
    """`moved` (each component rate limited from `now`), with the growing components'
    increments scaled by the largest s in [0, 1] (bisection) that keeps the reference in the
    p-ball ||r||_p <= 1 when `now` is in it: the components ramp on their own, so between two
    commands (full turn to full forward) their mix could leave the walkable set for a while.
    Scaling an increment down keeps every rate limit."""
    if limits.exponent == 0.0 or norm(VelocityReference(*moved), limits) <= 1.0:
        return moved
    growing = [abs(m) > abs(n) for n, m in zip(now, moved)]

    def mix(s):
        return VelocityReference(*(n + s * (m - n) if g else m
                                   for n, m, g in zip(now, moved, growing)))
    if norm(mix(0.0), limits) > 1.0:
        return tuple(getattr(mix(0.0), k) for k in ('vx', 'vy', 'wz'))  # (limits changed)
    low, high = 0.0, 1.0
    for _ in range(iterations):
        middle = 0.5 * (low + high)
        if norm(mix(middle), limits) <= 1.0:
            low = middle
        else:
            high = middle
    out = mix(low)
    return out.vx, out.vy, out.wz


def approach(current: float, target: float, acceleration: float, deceleration: float,
             dt: float) -> float:
    """One component after `dt` [s] of moving from `current` towards `target`: |value|
    grows at most at `acceleration`, shrinks at most at `deceleration` (step 3 of the module
    docstring; a reversal decelerates to 0 first)."""
    if current == target:
        return target
    remaining = max(dt, 0.0)  # (an infinite rate gets there in no time: a step)
    if current != 0.0 and (current * target < 0.0 or abs(target) < abs(current)):
        # |u| shrinks: to the target on the same side, else to 0
        stop = target if current * target > 0.0 else 0.0
        needed = abs(current - stop) / deceleration
        if needed > remaining:
            return current - math.copysign(deceleration * remaining, current)
        remaining -= needed
        current = stop
        if current == target:
            return target
    # |u| grows towards the target (u = 0 or on the target's side, |u| < |target|)
    if abs(target - current) / acceleration <= remaining:
        return target
    return current + math.copysign(acceleration * remaining, target - current)


class CommandShaper:
    """The velocity reference of each planner tick from the received commands (module
    docstring): `receive` each command, `update` each tick.

    Args:
        limits: saturation and rate limits.
        timeout: [s] without a command after which the target is zero (0: never).
    """

    def __init__(self, limits: CommandLimits, timeout: float):
        self.limits = limits
        self.timeout = _limit('timeout', timeout, allow_inf=False)
        self._target = ZERO        # the last accepted command, saturated
        self._received = None      # [s] when it arrived (None: never)
        self._output = ZERO        # the reference of the last update
        self._time = None          # [s] of the last update
        self._held = False         # the target is zero whatever arrives (`hold`)

    def configure(self, limits: CommandLimits | None = None,
                  timeout: float | None = None) -> None:
        """New limits or timeout from now on (a live parameter change); the reference keeps
        its value and moves at the new rates. The last command is saturated anew."""
        if limits is not None:
            self.limits = limits
            self._target = saturate(self._target, limits)
        if timeout is not None:
            self.timeout = _limit('timeout', timeout, allow_inf=False)

    def receive(self, command: VelocityReference, time: float) -> str:
        """A command arrived at `time` [s]; '' when accepted, else why it was refused.

        The reference is first brought to `time` towards the previous target, so that the
        rate limit acts from the arrival on (the targets are piecewise constant in time).
        """
        try:
            target = saturate(command, self.limits)
        except (AttributeError, TypeError, ValueError) as exc:
            return str(exc)
        self._advance(float(time))
        self._target = target
        self._received = float(time)
        return ''

    def timed_out(self, time: float) -> bool:
        """Whether the last command is older than the timeout at `time` (or none came)."""
        if self._received is None or time < self._received:
            return True  # (before the command: the clock jumped back, the command is stale)
        return self.timeout > 0.0 and time - self._received > self.timeout

    def hold(self, held: bool) -> None:
        """Whether the target is zero from now on, whatever command arrives (step 4 of the
        module docstring: the robot is not standing yet); the last command is kept and its
        timeout runs, so that on release the reference ramps up towards it."""
        self._held = bool(held)

    @property
    def held(self) -> bool:
        """Whether the target is held at zero (`hold`)."""
        return self._held

    @property
    def target(self) -> VelocityReference:
        """The last accepted command, saturated (whether or not it has timed out)."""
        return self._target

    def update(self, time: float) -> VelocityReference:
        """The reference at `time` [s]: the target rate limited from the previous update's
        reference; zero at once after the timeout."""
        self._advance(float(time))
        return self._output

    def _advance(self, time: float) -> None:
        dt = 0.0 if self._time is None else max(time - self._time, 0.0)
        self._time = time
        if self.timed_out(time):
            self._output = ZERO  # a stop at once (module docstring)
            return
        target, u, lim = ZERO if self._held else self._target, self._output, self.limits
        now = (u.vx, u.vy, u.wz)
        moved = (
            approach(u.vx, target.vx, lim.linear_acceleration, lim.linear_deceleration, dt),
            approach(u.vy, target.vy, lim.linear_acceleration, lim.linear_deceleration, dt),
            approach(u.wz, target.wz, lim.angular_acceleration, lim.angular_deceleration, dt))
        self._output = VelocityReference(*_within(now, moved, lim))

    @property
    def reference(self) -> VelocityReference:
        """The reference of the last update."""
        return self._output

    def reset(self) -> None:
        """The reference back to zero (the robot was re-synchronised and stands): it ramps up
        again from rest towards the last command if that has not timed out."""
        self._output = ZERO
        self._time = None


class ReadyGate:
    """Whether the planner may walk on the command: only once the robot stands.

    The whole-body controller stands the robot up before it can walk (on the real NAO from
    the limp posture nao_lola_client starts it in: the stiffness ramp, then the CoM height
    to the walking height) and says when it is done on `walk/ready` (std_msgs/Bool, latched):
    false while it ramps, after a fall, after a reset or deactivation, true once it tracks
    the planner at the walking height. Until then the planner plans standing (a zero command
    through `CommandShaper.hold`, so that on readiness the acceleration limits apply) and
    reports why (`reason`). Without a whole-body controller (the LIP plant) `wait` is false:
    always ready.

    Args:
        wait: whether to wait for readiness at all.
    """

    def __init__(self, wait: bool):
        self.wait = bool(wait)
        self._ready = None  # the latest walk/ready (None: none received)
        self._said = None   # the reason last returned by `change` (None: nothing said yet)

    def receive(self, ready: bool) -> None:
        """A walk/ready arrived."""
        self._ready = bool(ready)

    @property
    def ready(self) -> bool:
        """Whether the planner may walk on the command."""
        return not self.wait or bool(self._ready)

    def reason(self) -> str:
        """Why the planner plans standing ('' = it walks on the command)."""
        if self.ready:
            return ''
        if self._ready is None:
            return ('waiting for whole_body to stand the robot up (no walk/ready received '
                    'yet): planning standing, cmd_vel is not walked on')
        return ('whole_body does not stand the robot (walk/ready false: starting up, or after a '
                'fall or a reset): planning standing, cmd_vel is not walked on')

    def change(self) -> str | None:
        """The reason when it differs from the last call's, '' when the wait has just ended;
        None when nothing changed (and before any wait: a planner that is ready from the
        start has nothing to say). Logged, it says the wait once and its end once."""
        reason = self.reason()
        if reason == self._said or (self._said is None and not reason):
            return None
        self._said = reason
        return reason
