"""`lip_plant` node: a Linear Inverted Pendulum standing in for the robot behind the same topics.

Consumes the planner's `walk/zmp_ref` (mode `lip`: the LIP's ZMP moves to each reference over
`reference_period` at constant velocity, the planner's own model, eq. (4)) or `walk/com_ref`
(mode `ideal`: the CoM is wherever the reference says), and `sim/push` (the force acts on the
CoM for its duration). Publishes `walk/com_state` (the state estimate the planner closes its
loop on, with optional seeded noise) and, as a simulator may, `sim/ground_truth/com` and
`sim/ground_truth/cop` (the LIP's ZMP).

`measurement_delay` makes `walk/com_state` a transport delay: each step publishes the state the
LIP had that long before, stamped with that earlier time (the ground truth stays undelayed).
So the standalone runtime, which delivers every message at once, reproduces deterministically
the loop delay of one to two samples that rclpy's delivery adds.

The LIP is the planner's model: its `com_height`, `reference_period` and `integration_period`
come from the planner's parameter file (`suite.description.lip_plant_overrides`, applied by
every launcher). As a guard, a `walk/com_ref` whose z (the planner's LIP height) differs from
`com_height` by more than 1 mm is logged as an error (at most every 10 s).

Under the standalone runtime the runtime's clock drives it. Under ROS with `publish_clock` true
it is the simulator: it runs on its own (wall-clock) timer, keeps simulated time itself and
publishes `/clock`, so the other nodes run with use_sim_time.
"""

import collections
from dataclasses import dataclass

import numpy as np

from ismpc_core.errors import StateError
from ismpc_core.lip import LipModel
from ismpc_ros.nodes import QOS_DEPTH, WallClockPacer
from ismpc_ros.params.declaration import declare_parameters, parameter, watch_parameters
from ismpc_ros.wire import conversions, msgs

NODE_NAME = 'lip_plant'
COM_HEIGHT_TOLERANCE = 1e-3  # [m] walk/com_ref z against com_height


@dataclass(frozen=True)
class LipPlantParameters:
    """Parameters of the LIP plant."""

    com_height: float = parameter(0.26, 'constant CoM height of the LIP [m]', minimum=0.05,
                                  maximum=2.0, read_only=True)
    gravity: float = parameter(9.81, 'gravitational acceleration [m/s^2]', minimum=0.1,
                               maximum=30.0, read_only=True)
    integration_period: float = parameter(0.01, 'simulation step [s]', minimum=1e-4,
                                          maximum=0.1, read_only=True)
    reference_period: float = parameter(
        0.01, 'time over which the ZMP reaches each walk/zmp_ref (the planner period) [s]',
        minimum=1e-4, maximum=1.0)
    mode: str = parameter('lip', 'lip: integrate the LIP on walk/zmp_ref; ideal: follow '
                          'walk/com_ref exactly', choices=('lip', 'ideal'), read_only=True)
    mass: float = parameter(5.3, 'robot mass, for sim/push forces [kg]', minimum=0.1,
                            maximum=500.0)
    initial_x: float = parameter(0.0, 'initial CoM x in odom [m]', read_only=True)
    initial_y: float = parameter(0.0, 'initial CoM y in odom [m]', read_only=True)
    position_noise: float = parameter(0.0, 'std of the noise on walk/com_state position [m]',
                                      minimum=0.0, maximum=0.1)
    velocity_noise: float = parameter(0.0, 'std of the noise on walk/com_state velocity '
                                      '[m/s]', minimum=0.0, maximum=1.0)
    seed: int = parameter(0, 'seed of the measurement noise', minimum=0, read_only=True)
    fall_distance: float = parameter(
        0.25, 'the LIP has fallen when its CoM is this far from its ZMP [m]', minimum=0.01,
        maximum=10.0)
    measurement_delay: float = parameter(
        0.0, 'walk/com_state is the state this long ago, stamped then (a transport delay) [s]',
        minimum=0.0, maximum=1.0, read_only=True)
    publish_clock: bool = parameter(False, 'be the clock: keep sim time, publish /clock (ROS)',
                                    read_only=True)
    wait_for_clock_subscribers: int = parameter(
        0, 'with publish_clock: hold sim time at 0 and publish nothing until /clock has this '
        'many subscribers (the nodes on sim time)', minimum=0, maximum=1000, read_only=True)
    frame_id: str = parameter('odom', 'frame of the published states', read_only=True)


class LipPlantNode:
    """The plant's logic on a node handle (rclpy's Node or the runtime's)."""

    def __init__(self, node):
        """Declare parameters, create the topics and the simulation timer.

        Raises:
            ParameterError: a parameter is out of range.
        """
        self.node = node
        self.params = declare_parameters(node, LipPlantParameters)
        watch_parameters(node, LipPlantParameters, lambda: self.params, self._apply)
        p = self.params
        self.model = LipModel(p.com_height, p.gravity)
        self._rng = np.random.default_rng(p.seed)
        self._log = node.get_logger()
        self._clock = node.get_clock()
        # invariant: rows (CoM position, CoM velocity, ZMP), columns (x, y), odom frame
        self.state = np.array([[p.initial_x, p.initial_y], [0.0, 0.0],
                               [p.initial_x, p.initial_y]])
        self._zmp_velocity = np.zeros(2)
        self._zmp_motion_left = 0.0  # [s] the current ZMP motion lasts this much longer
        self._com_ref = None
        self._zmp_ref = None
        self._pushes: list[tuple[float, np.ndarray]] = []  # (end time [s], acceleration)
        self.fallen = False
        self.fall_time = None
        self._sim_time_ns = self._clock.now().nanoseconds if not p.publish_clock else 0
        # (time [ns], position, velocity, acceleration) of the published states, for the
        # delayed walk/com_state; the initial state is the state at the start
        self._measurements = collections.deque()
        self._delay_ns = int(round(p.measurement_delay * 1e9))
        self._remember(self._now_ns())

        com_state = msgs.get('ismpc/msg/CoMState')
        self._pub_state = node.create_publisher(com_state, 'walk/com_state', QOS_DEPTH)
        self._pub_true_com = node.create_publisher(com_state, 'sim/ground_truth/com', QOS_DEPTH)
        self._pub_true_cop = node.create_publisher(msgs.get('geometry_msgs/msg/PointStamped'),
                                                   'sim/ground_truth/cop', QOS_DEPTH)
        self._pub_clock = (node.create_publisher(msgs.get('rosgraph_msgs/msg/Clock'), '/clock',
                                                 QOS_DEPTH) if p.publish_clock else None)
        node.create_subscription(msgs.get('geometry_msgs/msg/PointStamped'), 'walk/zmp_ref',
                                 self._on_zmp_ref, QOS_DEPTH)
        # lip mode: walk/com_ref only for the com_height guard; ideal mode follows it
        node.create_subscription(com_state, 'walk/com_ref', self._on_com_ref, QOS_DEPTH)
        node.create_subscription(msgs.get('ismpc/msg/Push'), 'sim/push', self._on_push,
                                 QOS_DEPTH)
        self._pacer = (WallClockPacer(self._pub_clock, p.wait_for_clock_subscribers,
                                      self._log, p.integration_period, 1.0,
                                      lambda: self._clock.now().nanoseconds * 1e-9)
                       if p.publish_clock else None)
        self._timer = node.create_timer(p.integration_period, self._step)

    def _apply(self, params: LipPlantParameters) -> None:
        self.params = params

    def now(self) -> float:
        """The plant's simulated time [s]."""
        return self._now_ns() * 1e-9

    def _now_ns(self) -> int:
        if self.params.publish_clock:
            return self._sim_time_ns
        return self._clock.now().nanoseconds

    def _on_zmp_ref(self, msg) -> None:
        target = np.array([msg.point.x, msg.point.y])
        if not np.all(np.isfinite(target)):
            self._log.warning('ignoring a non-finite walk/zmp_ref', throttle_duration_sec=1.0,
                              throttle_time_source_type=self._clock)
            return
        # Piecewise-constant ZMP velocity reaching the target in one planner period, eq. (4).
        period = self.params.reference_period
        self._zmp_velocity = (target - self.state[2]) / period
        self._zmp_motion_left = period
        self._zmp_ref = target

    def _on_com_ref(self, msg) -> None:
        height = self.params.com_height
        if not abs(msg.position.z - height) <= COM_HEIGHT_TOLERANCE:
            self._log.error(
                f'walk/com_ref z = {msg.position.z} m (the LIP height of the planner) but '
                f'com_height = {height} m here: the planner plans for another pendulum; take '
                f'com_height from the parameter file of the planner (planner.com_height)',
                throttle_duration_sec=10.0, throttle_time_source_type=self._clock)
        if self.params.mode == 'ideal':
            self._com_ref = msg

    def _on_push(self, msg) -> None:
        force = np.array([msg.force.x, msg.force.y])
        if not (np.all(np.isfinite(force)) and np.isfinite(msg.duration) and msg.duration >= 0):
            self._log.warning('ignoring a non-finite sim/push')
            return
        self._pushes.append((self.now() + msg.duration, force / self.params.mass))
        self._log.info(f'push {force.tolist()} N for {msg.duration} s on '
                       f'{msg.link or "torso"}')

    def _push_acceleration(self, now: float) -> np.ndarray:
        self._pushes = [(end, acc) for end, acc in self._pushes if end > now + 1e-12]
        total = np.zeros(2)
        for _, acceleration in self._pushes:
            total += acceleration
        return total

    def _integrate(self, h: float, now: float) -> None:
        if self.params.mode == 'ideal':
            if self._com_ref is not None:
                position, velocity, _ = conversions.com_state_arrays(self._com_ref)
                self.state[0], self.state[1] = position[:2], velocity[:2]
            if self._zmp_ref is not None:
                self.state[2] = self._zmp_ref
            return
        moving = min(h, self._zmp_motion_left)
        if moving > 0.0:
            self.state = self.model.integrate(self.state, self._zmp_velocity, moving)
            self._zmp_motion_left -= moving
        if h - moving > 1e-12:
            self.state = self.model.integrate(self.state, np.zeros(2), h - moving)
        # External force on the CoM, applied as a velocity change over the step.
        self.state[1] += self._push_acceleration(now) * h

    def _step(self) -> None:
        """The timer: one period on the runtime's clock; with publish_clock, the periods the
        wall clock asks for (`WallClockPacer`)."""
        if self.params.publish_clock:
            for _ in range(self._pacer.steps()):
                self._advance()
            return
        self._advance()

    def _advance(self) -> None:
        """One integration period: /clock (with publish_clock), the LIP, walk/com_state."""
        h = self.params.integration_period
        if self.params.publish_clock:
            self._sim_time_ns += int(round(h * 1e9))
            clock = msgs.get('rosgraph_msgs/msg/Clock')()
            clock.clock = conversions.time_to_msg(self.now())
            self._pub_clock.publish(clock)
        now = self.now()
        if not self.fallen:
            try:
                self._integrate(h, now)
            except StateError as exc:
                self._fall(now, str(exc))
            offset = np.abs(self.state[0] - self.state[2])
            if not self.fallen and np.max(offset) > self.params.fall_distance:
                self._fall(now, f'CoM {offset.tolist()} m from the ZMP')
        self._publish(now)

    def _fall(self, now: float, why: str) -> None:
        self.fallen = True
        self.fall_time = now
        self._log.error(f'the LIP fell at t = {now:.3f} s: {why}; holding its state')

    def _remember(self, now_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Keep the current state for the delayed walk/com_state; returns its 3-vectors."""
        z = self.params.com_height
        position = np.array([self.state[0, 0], self.state[0, 1], z])
        velocity = np.array([self.state[1, 0], self.state[1, 1], 0.0])
        acc_xy = self.model.com_acceleration(self.state)
        acceleration = np.array([acc_xy[0], acc_xy[1], 0.0])
        self._measurements.append((now_ns, position, velocity, acceleration))
        return position, velocity, acceleration

    def _delayed(self, now_ns: int):
        """The newest kept state at least measurement_delay old (None: none yet)."""
        due = now_ns - self._delay_ns
        kept = self._measurements
        while len(kept) > 1 and kept[1][0] <= due:
            kept.popleft()
        return kept[0] if kept and kept[0][0] <= due else None

    def _publish(self, now: float) -> None:
        frame = self.params.frame_id
        now_ns = self._now_ns()
        position, velocity, acceleration = self._remember(now_ns)
        self._pub_true_com.publish(conversions.com_state_msg(now, frame, position, velocity,
                                                             acceleration))
        self._pub_true_cop.publish(conversions.point_stamped_msg(now, frame, self.state[2]))
        measured = self._delayed(now_ns)
        if measured is None:  # the delay has not elapsed since the start
            return
        stamp_ns, position, velocity, acceleration = measured
        position, velocity = position.copy(), velocity.copy()
        p = self.params
        if p.position_noise > 0.0:
            position[:2] += self._rng.normal(0.0, p.position_noise, 2)
        if p.velocity_noise > 0.0:
            velocity[:2] += self._rng.normal(0.0, p.velocity_noise, 2)
        self._pub_state.publish(conversions.com_state_msg(stamp_ns * 1e-9, frame, position,
                                                          velocity, acceleration))


def main(args=None) -> int:
    """`ros2 run ismpc lip_plant`."""
    from ismpc_ros.ros.adapter import run_node
    return run_node(LipPlantNode, NODE_NAME, args)
