"""The suite's nodes: thin shells over core code that run under rclpy and the runtime alike.

Each module defines a class taking a node handle (`rclpy.node.Node` or
`ismpc_ros.runtime.Node`) and a `main()` for `ros2 run ismpc <module>`.
"""

QOS_DEPTH = 10  # reliable, keep-last 10, volatile: INTERFACE.md's default for the suite's topics



class ClockStartGate:
    """A plant that publishes /clock holds sim time at 0 until /clock has its subscribers.

    Nodes that start with the simulator (a launch file, `ismpc walk --middleware rclpy`) are
    discovered over DDS within a second or two; a plant that started stepping at once would
    run its first samples, the robot standing up, for nobody. With `wanted` subscribers (the
    plant's `wait_for_clock_subscribers`: every node on sim time subscribes /clock) the plant
    starts when they are all matched. 0 starts at once.
    """

    def __init__(self, publisher, wanted: int, logger):
        self._publisher = publisher
        self._wanted = int(wanted)
        self._log = logger
        self.started = self._wanted <= 0

    def waiting(self) -> bool:
        """True while sim time must stay at 0 (call once per timer tick)."""
        if self.started:
            return False
        have = self._publisher.get_subscription_count()
        if have < self._wanted:
            self._log.info(f'holding sim time at 0: /clock has {have} of {self._wanted} '
                           'subscribers', throttle_duration_sec=2.0)
            return True
        self.started = True
        self._log.info(f'/clock has {have} subscribers: starting sim time')
        return False
