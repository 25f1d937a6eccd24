"""`walk_visualizer` node: the planner's plan as markers on `walk/markers` for RViz and Foxglove.

Subscribes to what the gait planner publishes (`walk/footsteps`, `walk/com_prediction`,
`walk/zmp_prediction`, `walk/com_ref`, `walk/zmp_ref`), the state estimate `walk/com_state`
and `sim/push`, keeps the latest of each, and on its own timer (`publish_rate`, 15 Hz by
default: never inside the planner's tick) publishes the visualization_msgs/MarkerArray that
`nodes.markers.walk_markers` draws. The messages only the latest of which is drawn (all but
the footsteps, which number the steps, and the pushes) arrive raw and are read at the timer:
one in six or seven, not each of the planner's. Footsteps are numbered from the first support foot
of the run: the number grows by one each time the plan's first step changes.

No exception leaves a callback: a marker with a non-finite number is dropped (and reported at
most once a second), and a failure to draw is logged, never raised.
"""

from dataclasses import dataclass

from ismpc_ros.nodes import QOS_DEPTH
from ismpc_ros.nodes.markers import (
    MarkerStyle,
    WalkView,
    push_active,
    walk_markers,
    walk_markers_cdr,
)
from ismpc_ros.params.declaration import declare_parameters, parameter
from ismpc_ros.wire import msgs
from ismpc_ros.wire.sole import FOOT_LENGTH, FOOT_WIDTH  # the sole the analysis uses

NODE_NAME = 'walk_visualizer'


@dataclass(frozen=True)
class WalkVisualizerParameters:
    """Parameters of the walk visualizer."""

    publish_rate: float = parameter(15.0, 'rate of walk/markers [Hz]', minimum=1.0,
                                    maximum=50.0, read_only=True)
    frame_id: str = parameter('odom', "frame of the markers (the planner's frame)",
                              read_only=True)
    sole_length: float = parameter(FOOT_LENGTH, 'footstep box length, along the foot [m]',
                                   minimum=0.01, maximum=1.0, read_only=True)
    sole_width: float = parameter(FOOT_WIDTH, 'footstep box width, across the foot [m]',
                                  minimum=0.01, maximum=1.0, read_only=True)
    push_scale: float = parameter(0.01, 'push arrow length per newton [m/N]', minimum=1e-4,
                                  maximum=1.0, read_only=True)
    push_min_display: float = parameter(
        0.2, 'a push arrow is shown at least this long, so that a short push is seen [s]',
        minimum=0.0, maximum=5.0, read_only=True)


def _step_key(plan):
    """(side, x, y) of a plan's first step, rounded to 0.1 mm (None: empty plan)."""
    if not plan.steps:
        return None
    first = plan.steps[0]
    return (int(first.side), round(first.pose.position.x, 4), round(first.pose.position.y, 4))


class WalkVisualizerNode:
    """Keeps the latest plan and publishes walk/markers on a timer of its own."""

    def __init__(self, node):
        """Declare parameters, subscribe, create the timer.

        Args:
            node: rclpy Node or ismpc_ros.runtime Node.

        Raises:
            ParameterError: a parameter is out of range.
        """
        self.node = node
        self.params = p = declare_parameters(node, WalkVisualizerParameters)
        self._log = node.get_logger()
        self._clock = node.get_clock()
        self.view = WalkView()
        self.dropped = 0     # non-finite markers never published
        self.published = 0   # MarkerArray messages
        self._style = MarkerStyle(sole_length=p.sole_length, sole_width=p.sole_width,
                                  push_scale=p.push_scale)
        self._first_key = None
        self._cdr = msgs.packs_cdr()
        self._unread: dict[str, tuple[type, bytes]] = {}  # view field -> its latest raw message
        self._pub = node.create_publisher(msgs.get('visualization_msgs/msg/MarkerArray'),
                                          'walk/markers', QOS_DEPTH)
        for topic, type_name, field in (
                ('walk/com_prediction', 'nav_msgs/msg/Path', 'com_prediction'),
                ('walk/zmp_prediction', 'nav_msgs/msg/Path', 'zmp_prediction'),
                ('walk/com_ref', 'ismpc/msg/CoMState', 'com_ref'),
                ('walk/zmp_ref', 'geometry_msgs/msg/PointStamped', 'zmp_ref'),
                ('walk/com_state', 'ismpc/msg/CoMState', 'com_state')):
            node.create_subscription(msgs.get(type_name), topic,
                                     self._keeper(field, msgs.get(type_name)), QOS_DEPTH,
                                     raw=True)
        node.create_subscription(msgs.get('ismpc/msg/FootstepPlan'), 'walk/footsteps',
                                 self._on_footsteps, QOS_DEPTH)
        node.create_subscription(msgs.get('ismpc/msg/Push'), 'sim/push', self._on_push,
                                 QOS_DEPTH)
        node.create_timer(1.0 / p.publish_rate, self._publish)

    def _keeper(self, field: str, msg_type: type):
        def keep(data) -> None:
            self._unread[field] = (msg_type, data)
        return keep

    def _read(self) -> None:
        """Put the raw messages received since the last markers into the view."""
        unread, self._unread = self._unread, {}
        for field, (msg_type, data) in unread.items():
            setattr(self.view, field, msgs.deserialize(data, msg_type))

    def _on_footsteps(self, msg) -> None:
        key = _step_key(msg)
        if key is not None and self._first_key is not None and key != self._first_key:
            self.view.first_step_number += 1
        if key is not None:
            self._first_key = key
        self.view.footsteps = msg

    def _on_push(self, msg) -> None:
        self.view.pushes = self.view.pushes + (msg,)

    def _publish(self) -> None:
        try:
            self._read()
            now = self._clock.now().nanoseconds * 1e-9
            p = self.params
            self.view.pushes = tuple(m for m in self.view.pushes
                                     if push_active(m, now, p.push_min_display) or
                                     now < _stamp(m))
            # CDR bytes where the messages are the runtime's, objects on rclpy's own classes
            array, dropped = (walk_markers_cdr if self._cdr else walk_markers)(
                self.view, now, p.frame_id, self._style, p.push_min_display)
        except Exception as exc:  # a malformed message must not stop the node
            self._log.error(f'cannot draw the markers: {exc}', throttle_duration_sec=1.0)
            return
        if dropped:
            self.dropped += dropped
            self._log.warning(f'dropped {dropped} marker(s) with non-finite numbers',
                              throttle_duration_sec=1.0)
        self._pub.publish(array)
        self.published += 1


def _stamp(push) -> float:
    from ismpc_ros.wire.conversions import time_from_msg
    return time_from_msg(push.header.stamp)


def main(args=None) -> int:
    """`ros2 run ismpc walk_visualizer`."""
    from ismpc_ros.ros.adapter import run_node
    return run_node(WalkVisualizerNode, NODE_NAME, args)
