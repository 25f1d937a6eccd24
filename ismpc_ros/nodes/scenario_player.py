"""`scenario_player` node: plays a scenario file's commands on `cmd_vel` and pushes on `sim/push`.

The scenario (docs/scenarios.md) is loaded by `ismpc_core.scenario.load_scenario` from the
`scenario` parameter. `cmd_vel` is published at `command_rate` (as a teleop would) with the
command in force, except while a `silent` entry is (nothing then: a teleop that went quiet
without sending zero); each push is published once, at the first tick at or after its time.

Scenario times are simulated time (`use_sim_time`, and the standalone runtime): 0 is when the
simulator started. On the wall clock (`use_sim_time` false, e.g. beside a real robot) they
count from the player's start instead of the epoch.
"""

from dataclasses import dataclass

from ismpc_ros.nodes import QOS_DEPTH
from ismpc_ros.params.declaration import declare_parameters, parameter
from ismpc_ros.wire import conversions, msgs

NODE_NAME = 'scenario_player'


@dataclass(frozen=True)
class ScenarioPlayerParameters:
    """Parameters of the scenario player."""

    scenario: str = parameter('', 'scenario YAML file (config/scenarios/*.yaml)',
                              read_only=True)
    command_rate: float = parameter(20.0, 'rate of cmd_vel messages [Hz]', minimum=0.1,
                                    maximum=1000.0, read_only=True)
    push_check_period: float = parameter(0.01, 'resolution of push times [s]', minimum=1e-4,
                                         maximum=1.0, read_only=True)
    frame_id: str = parameter('odom', 'frame of the push forces', read_only=True)


class ScenarioPlayerNode:
    """Publishes a scenario's references and pushes on the node clock."""

    def __init__(self, node, scenario=None):
        """Load the scenario and create the timers.

        Args:
            node: rclpy Node or ismpc_ros.runtime Node.
            scenario: an already loaded scenario (else the `scenario` parameter's file).

        Raises:
            ParameterError: a parameter is out of range.
            ScenarioError: the scenario file is malformed.
        """
        self.node = node
        self.params = declare_parameters(node, ScenarioPlayerParameters)
        if scenario is None:
            from ismpc_core.scenario import load_scenario
            from ismpc_ros.params.declaration import ParameterError
            if not self.params.scenario:
                raise ParameterError(f'{node.get_fully_qualified_name()}: set the scenario '
                                     'parameter to a scenario file')
            scenario = load_scenario(self.params.scenario)
        self.scenario = scenario
        self._clock = node.get_clock()
        # rclpy's clock on the wall clock (no sim time): times count from our start
        wall = hasattr(self._clock, 'ros_time_is_active') and not self._clock.ros_time_is_active
        self._origin_ns = self._clock.now().nanoseconds if wall else 0
        self._pending_pushes = sorted(scenario.pushes, key=lambda p: p.t)
        self._pub_cmd = node.create_publisher(msgs.get('geometry_msgs/msg/Twist'), 'cmd_vel',
                                              QOS_DEPTH)
        self._pub_push = node.create_publisher(msgs.get('ismpc/msg/Push'), 'sim/push',
                                               QOS_DEPTH)
        node.create_timer(1.0 / self.params.command_rate, self._publish_command)
        if self._pending_pushes:
            self._push_timer = node.create_timer(self.params.push_check_period,
                                                 self._publish_pushes)
        self._publish_command()  # the first command holds from the start

    def _now(self) -> float:
        """[s] scenario time: sim time, or wall time since the player started."""
        return (self._clock.now().nanoseconds - self._origin_ns) * 1e-9

    def _publish_command(self) -> None:
        now = self._now()
        if self.scenario.silent_at(now):
            return
        self._pub_cmd.publish(conversions.twist_from_velocity_reference(
            self.scenario.reference_at(now)))

    def _publish_pushes(self) -> None:
        now = self._now()
        while self._pending_pushes and self._pending_pushes[0].t <= now + 1e-9:
            push = self._pending_pushes.pop(0)
            stamp = self._clock.now().nanoseconds * 1e-9  # the node clock, not scenario time
            self._pub_push.publish(conversions.push_msg(stamp, push.force, push.duration,
                                                        push.link, self.params.frame_id))
        if not self._pending_pushes:
            self._push_timer.cancel()


def main(args=None) -> int:
    """`ros2 run ismpc scenario_player --ros-args -p scenario:=FILE`."""
    from ismpc_ros.ros.adapter import run_node
    return run_node(ScenarioPlayerNode, NODE_NAME, args)
