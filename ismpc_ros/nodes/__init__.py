"""The suite's nodes: thin shells over core code that run under rclpy and the runtime alike.

Each module defines a class taking a node handle (`rclpy.node.Node` or
`ismpc_ros.runtime.Node`) and a `main()` for `ros2 run ismpc <module>`.
"""

# reliable, keep-last 10, volatile: docs/interface.md's default for the suite's topics
QOS_DEPTH = 10
# On sim time, a node's clock can read up to this far behind the sensor data it is handed:
# after a stall of its process the data (reliable) come before the next /clock (best effort,
# depth 1: the ones sent meanwhile are lost), with the clock still at the stall's start. A
# stamp ahead by more is not a stale clock (a simulation restarted from 0 s).
STALE_CLOCK_LIMIT_NS = 1_000_000_000


def clock_lags(clock, ahead_ns: int) -> bool:
    """Whether data stamped `ahead_ns` after `clock` (a node's clock) mean that the clock
    lags (sim time, at most STALE_CLOCK_LIMIT_NS behind), not that the stamps' clock is
    ahead (an offset): on the wall clock never."""
    return 0 < ahead_ns <= STALE_CLOCK_LIMIT_NS and bool(
        getattr(clock, 'ros_time_is_active', False))


class _LatchedQos:
    """The runtime's stand-in for rclpy's QoSProfile(depth=1, TRANSIENT_LOCAL)."""

    depth = 1
    durability = 'transient_local'


def latched_qos(node):
    """Reliable, keep-last 1, transient local (a late subscriber gets the last message), for
    rclpy or the standalone runtime: /robot_description, walk/ready."""
    from ismpc_ros.runtime import Node as RuntimeNode
    if isinstance(node, RuntimeNode):
        return _LatchedQos()
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      reliability=ReliabilityPolicy.RELIABLE)


class WallClockPacer:
    """How a plant that publishes /clock keeps sim time on the wall clock.

    Start: sim time is held at 0 until /clock has `wanted` subscribers (the plant's
    `wait_for_clock_subscribers`: every node on sim time subscribes /clock). Nodes that start
    with the simulator (a launch file, `ismpc walk --middleware rclpy`) are discovered over
    DDS within a second or two; a plant that started stepping at once would run its first
    samples, the robot standing up, for nobody. 0 starts at once.

    Pace: the plant's wall timer may fire late (a loaded machine); a late tick is not lost but
    caught up: `steps()` is how many sim-time steps of `step` [s] bring sim time to where the
    wall clock says it should be (times `real_time_factor`), at most `max_burst` at once. Sim
    time that falls more than `max_lag` [s] behind is given up (the origin moves, the run goes
    on slower than real time, and the plant warns), rather than racing to catch up.
    """

    def __init__(self, publisher, wanted: int, logger, step: float, real_time_factor: float,
                 wall, max_burst: int = 6, max_lag: float = 0.1):
        """Args:
            publisher: the /clock publisher (its subscription count opens the start).
            wanted: subscribers to wait for (0: start at once).
            logger: the node's logger.
            step: [s] of sim time a step.
            real_time_factor: sim seconds per wall second.
            wall: `() -> float` [s], the wall clock: the plant node's own clock (its
                use_sim_time is false), so that the standalone runtime can play it in tests.
            max_burst: steps at most per call.
            max_lag: [s] of sim time given up beyond, either way (a clock jump).
        """
        self._publisher = publisher
        self._wanted = int(wanted)
        self._log = logger
        self._step = float(step)
        self._rate = float(real_time_factor)
        self._max_burst = int(max_burst)
        self._max_lag = float(max_lag)
        self._wall = wall
        self._origin = None  # (wall time, sim steps done then)
        self._done = 0       # sim steps done since the start
        self.started = False

    def _start(self) -> bool:
        if self._wanted > 0:
            have = self._publisher.get_subscription_count()
            if have < self._wanted:
                self._log.info(f'holding sim time at 0: /clock has {have} of {self._wanted} '
                               'subscribers', throttle_duration_sec=2.0)
                return False
            self._log.info(f'/clock has {have} subscribers: starting sim time')
        self.started = True
        self._origin = (self._wall(), 0)
        return True

    def steps(self) -> int:
        """Sim-time steps to take now (call once per timer tick; 0 while holding)."""
        if not self.started and not self._start():
            return 0
        wall, done = self._origin
        # the first step is due at the start (the first timer tick), then one per `step`
        due = int((self._wall() - wall) * self._rate / self._step + 1e-9) + 1 - \
            (self._done - done)
        if abs(due * self._step) > self._max_lag:  # far behind, or the wall clock jumped
            self._log.warning(f'sim time is {due * self._step:.3f} s behind the wall clock: '
                              'running slower than real time', throttle_duration_sec=5.0)
            self._origin = (self._wall(), self._done)  # this call does its first step
            due = 1
        due = max(1, min(due, self._max_burst)) if due > 0 else 0
        self._done += due
        return due
