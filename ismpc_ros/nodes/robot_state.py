"""`robot_state` node: the robot's link frames on `/tf` and its model on `/robot_description`.

What robot_state_publisher does, on the suite's message transport (so that it also runs in the
standalone runtime and `ismpc walk`'s bag holds it):

- `/robot_description` (std_msgs/String, reliable, transient local, published once at start):
  the URDF text, read at start-up from the `urdf` parameter's file (empty: the PyBullet NAO
  model of `ismpc_sim_bridge.model`, so the bridge and the viewers show one robot);
- `/tf` (tf2_msgs/TFMessage) at `publish_rate`: the transform of every joint of the URDF, fixed
  ones included (parent link -> child link, `ismpc_ros.nodes.urdf_tree`), from the latest
  `joint_states` and stamped with its stamp. The tree is re-rooted at `root_frame`
  (`base_link`), the frame the state estimator's `odom -> base_link` ends in, so that every
  link hangs from `odom` (TF allows one parent per frame; the NAO URDF's root is `torso`).

Joints that `joint_states` lacks are at 0, mimic joints follow their leader (RHipYawPitch =
LHipYawPitch); a joint state with a non-finite position is skipped (the previous transforms
stay; reported at most once a second).
"""

from dataclasses import dataclass
import math
from pathlib import Path

from ismpc_ros.nodes import QOS_DEPTH, latched_qos
from ismpc_ros.nodes.urdf_tree import PoseSolver, UrdfError, UrdfTree
from ismpc_ros.params.declaration import ParameterError, declare_parameters, parameter
from ismpc_ros.wire import fast_cdr, msgs
from ismpc_ros.wire.conversions import time_from_msg

NODE_NAME = 'robot_state'
TF_TOPIC = '/tf'
DESCRIPTION_TOPIC = '/robot_description'


@dataclass(frozen=True)
class RobotStateParameters:
    """Parameters of the robot state publisher."""

    urdf: str = parameter('', 'robot URDF file (empty: the NAO model of '
                          'ismpc_sim_bridge.model, the one the bridge simulates)',
                          read_only=True)
    publish_rate: float = parameter(30.0, 'rate of the link transforms on /tf [Hz]',
                                    minimum=1.0, maximum=200.0, read_only=True)
    root_frame: str = parameter('base_link', 'link the tree hangs from (the child of the '
                                "estimator's odom -> base_link)", read_only=True)


def read_description(urdf: str) -> str:
    """The URDF text of the `urdf` parameter (empty: the bridge's NAO model).

    Raises:
        ParameterError: the file cannot be read.
    """
    if not urdf:
        from ismpc_sim_bridge.model import urdf_path
        urdf = urdf_path()
    try:
        return Path(urdf).read_text(encoding='utf-8')
    except OSError as exc:
        raise ParameterError(f'urdf: cannot read {urdf}: {exc}') from exc


def transforms_msg(solver: PoseSolver, positions: dict, stamp):
    """tf2_msgs/TFMessage of every joint's transform at `positions`, stamped `stamp`."""
    new_transform = msgs.constructor('geometry_msgs/msg/Transform')
    new_stamped = msgs.constructor('geometry_msgs/msg/TransformStamped')
    new_header = msgs.constructor('std_msgs/msg/Header')
    new_vector = msgs.constructor('geometry_msgs/msg/Vector3')
    new_quaternion = msgs.constructor('geometry_msgs/msg/Quaternion')
    return msgs.constructor('tf2_msgs/msg/TFMessage')([
        new_stamped(new_header(stamp, parent), child,
                    new_transform(new_vector(*translation), new_quaternion(*rotation)))
        for parent, child, translation, rotation in solver.poses(positions)])


_ENCODED: dict[str, tuple[int, bytes]] = {}  # frame name -> (UTF-8 length, bytes)


def transforms_cdr(solver: PoseSolver, positions: dict, stamp) -> bytes:
    """The CDR of `transforms_msg(solver, positions, stamp)`, packed from the poses without
    message objects (`fast_cdr.Codecs.packer`): a TFMessage of thirty transforms is about a
    hundred objects to build, then to serialise, thirty times a second."""
    sec, nanosec = int(stamp.sec), int(stamp.nanosec)
    poses = solver.poses(positions)
    lengths = [len(poses)]
    values = [fast_cdr.CDR_LE_HEADER, len(poses)]
    for parent, child, translation, rotation in poses:
        parent_length, parent_bytes = _ENCODED.get(parent) or _encode(parent)
        child_length, child_bytes = _ENCODED.get(child) or _encode(child)
        lengths += (parent_length, child_length)
        values += (sec, nanosec, parent_length + 1, parent_bytes, child_length + 1, child_bytes,
                   *translation, *rotation)
    return msgs.packer('tf2_msgs/msg/TFMessage', tuple(lengths)).pack(*values)


def _encode(name: str) -> tuple[int, bytes]:
    encoded = str(name).encode()
    if len(_ENCODED) >= 1024:
        _ENCODED.clear()
    _ENCODED[name] = (len(encoded), encoded)
    return _ENCODED[name]


class RobotStateNode:
    """Publishes /robot_description once and the link transforms of the latest joint state."""

    def __init__(self, node):
        """Read the URDF, publish it, subscribe to joint_states, create the timer.

        Args:
            node: rclpy Node or ismpc_ros.runtime Node.

        Raises:
            ParameterError: a parameter is out of range, the URDF cannot be read or parsed,
                or `root_frame` is not one of its links.
        """
        self.node = node
        self.params = p = declare_parameters(node, RobotStateParameters)
        self._log = node.get_logger()
        self.description = read_description(p.urdf)
        try:
            self.tree = UrdfTree.from_text(self.description).rooted_at(p.root_frame)
        except UrdfError as exc:
            raise ParameterError(f'{node.get_fully_qualified_name()}: urdf: {exc}') from exc
        self._solver = PoseSolver(self.tree)
        self._joint_state = None
        self._sent_stamp = None
        self._cdr = msgs.packs_cdr()
        self.published = 0
        self.skipped = 0
        self._pub_tf = node.create_publisher(msgs.get('tf2_msgs/msg/TFMessage'), TF_TOPIC,
                                             QOS_DEPTH)
        self._pub_description = node.create_publisher(msgs.get('std_msgs/msg/String'),
                                                      DESCRIPTION_TOPIC, latched_qos(node))
        description = msgs.get('std_msgs/msg/String')()
        description.data = self.description
        self._pub_description.publish(description)
        node.create_subscription(msgs.get('sensor_msgs/msg/JointState'), 'joint_states',
                                 self._on_joint_state, QOS_DEPTH)
        node.create_timer(1.0 / p.publish_rate, self._publish)

    def _on_joint_state(self, msg) -> None:
        if len(msg.name) != len(msg.position) or \
                not all(math.isfinite(v) for v in msg.position):
            self.skipped += 1
            self._log.warning('joint state with non-finite positions or mismatched names: '
                              'link transforms held', throttle_duration_sec=1.0)
            return
        self._joint_state = msg

    def _publish(self) -> None:
        msg = self._joint_state
        if msg is None:
            return
        stamp = time_from_msg(msg.header.stamp)
        if stamp == self._sent_stamp:  # no new joint state since the last publication
            return
        try:
            positions = dict(zip(msg.name, (float(v) for v in msg.position)))
            # CDR bytes where the messages are the runtime's, objects on rclpy's own classes
            self._pub_tf.publish((transforms_cdr if self._cdr else transforms_msg)(
                self._solver, positions, msg.header.stamp))
        except Exception as exc:  # a malformed message must not stop the node
            self._log.error(f'cannot publish the link transforms: {exc}',
                            throttle_duration_sec=1.0)
            return
        self._sent_stamp = stamp
        self.published += 1


def main(args=None) -> int:
    """`ros2 run ismpc robot_state`."""
    from ismpc_ros.ros.adapter import run_node
    return run_node(RobotStateNode, NODE_NAME, args)
