"""The same node classes on rclpy (skipped where rclpy is not installed, as on the dev machine).

No sleeps: the nodes are driven by spin_once with timeouts only as upper bounds, and every
assertion is on data, never on elapsed time.
"""

import pytest

rclpy = pytest.importorskip('rclpy')

from fake_planner import FakeConfig, FakePlanner  # noqa: E402

from ismpc_ros.nodes.gait_planner import GaitPlannerNode  # noqa: E402
from ismpc_ros.params.declaration import ParameterError  # noqa: E402
from ismpc_ros.wire import msgs  # noqa: E402

# rosidl's classes (the standalone runtime's tests use rosbags' in the same process)
pytestmark = [pytest.mark.ros, pytest.mark.usefixtures('rclpy_classes')]


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _node(context, name, **overrides):
    from rclpy.parameter import Parameter
    return rclpy.create_node(name, context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


def test_facade_returns_rosidl_classes():
    assert msgs.backend() == 'rclpy'
    from geometry_msgs.msg import Twist
    assert msgs.get('geometry_msgs/msg/Twist') is Twist
    assert msgs.type_name(Twist()) == 'geometry_msgs/msg/Twist'


def test_gait_planner_declares_described_parameters(context):
    node = _node(context, 'gait_planner')
    try:
        shell = GaitPlannerNode(node, config_cls=FakeConfig, planner_cls=FakePlanner)
        descriptor = node.describe_parameter('state_timeout')
        assert descriptor.floating_point_range[0].to_value == 10.0
        assert node.describe_parameter('planner.sampling_period').read_only
        from rclpy.parameter import Parameter
        result = node.set_parameters([Parameter('state_timeout', value=50.0)])[0]
        assert not result.successful
        assert node.set_parameters([Parameter('state_timeout', value=0.1)])[0].successful
        assert shell.params.state_timeout == 0.1
    finally:
        node.destroy_node()


def test_out_of_range_override_refuses_to_start(context):
    node = _node(context, 'gait_planner', state_timeout=-1.0)
    try:
        with pytest.raises(ParameterError, match='state_timeout'):
            GaitPlannerNode(node, config_cls=FakeConfig, planner_cls=FakePlanner)
    finally:
        node.destroy_node()


def test_holds_without_state_in_rclpy(context):
    node = _node(context, 'gait_planner')
    probe = _node(context, 'probe')
    received = []
    try:
        GaitPlannerNode(node, config_cls=FakeConfig, planner_cls=FakePlanner)
        probe.create_subscription(msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status',
                                  received.append, 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(probe)
        for _ in range(200):
            executor.spin_once(timeout_sec=0.05)
            if len(received) >= 3:
                break
        assert received and all(s.status == s.NO_STATE for s in received)
    finally:
        node.destroy_node()
        probe.destroy_node()


def test_real_planner_closes_the_loop_on_the_lip_plant_in_rclpy(context):
    # The classes of `ismpc walk`, on rclpy: every planner topic flows, with rosidl messages
    # built by ismpc_ros.wire.conversions (msgs.constructor's rclpy branch included).
    pytest.importorskip('ismpc_core.planner')
    from ismpc_ros.nodes.lip_plant import LipPlantNode
    plant_node = _node(context, 'lip_plant')
    planner_node = _node(context, 'gait_planner', wait_for_ready=False)  # (no whole_body)
    probe = _node(context, 'probe')
    received = {'walk/mpc_status': [], 'walk/footsteps': [], 'walk/com_prediction': []}
    types = {'walk/mpc_status': 'ismpc/msg/MpcStatus', 'walk/footsteps': 'ismpc/msg/FootstepPlan',
             'walk/com_prediction': 'nav_msgs/msg/Path'}
    try:
        LipPlantNode(plant_node)
        GaitPlannerNode(planner_node)
        for topic, queue in received.items():
            probe.create_subscription(msgs.get(types[topic]), topic, queue.append, 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        for node in (plant_node, planner_node, probe):
            executor.add_node(node)
        for _ in range(2000):  # an upper bound, not a timing: stop at 20 planned ticks
            executor.spin_once(timeout_sec=0.05)
            if sum(s.status == s.OK for s in received['walk/mpc_status']) >= 20:
                break
        assert sum(s.status == s.OK for s in received['walk/mpc_status']) >= 20
        assert received['walk/footsteps'] and received['walk/footsteps'][-1].steps
        assert received['walk/com_prediction'][-1].poses
    finally:
        for node in (plant_node, planner_node, probe):
            node.destroy_node()


def test_cdr_transport_carries_the_same_messages_as_rosidl(context):
    # FastTransportNode publishes our CDR bytes and reads raw ones: a rosidl subscriber and a
    # rosidl publisher on the other side see and send the very same messages.
    import numpy as np

    from ismpc_ros.ros.adapter import CpuAccounts, FastTransportNode
    from ismpc_ros.wire import conversions
    ours, theirs = _node(context, 'ours'), _node(context, 'theirs')
    accounts = CpuAccounts()
    accounts.open()  # the transport counts its writes, publishes and reads in the window
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(ours)
    executor.add_node(theirs)
    received_rosidl, received_ours = [], []
    try:
        msgs.select_backend('rosbags')
        fast = FastTransportNode(ours, accounts)
        path_cls = msgs.get('nav_msgs/msg/Path')
        publisher = fast.create_publisher(path_cls, 'paths', 10)
        fast.create_subscription(path_cls, 'back', received_ours.append, 10)
        sent = conversions.path_msg(1.25, 'odom', np.arange(7) * 0.01,
                                    np.linspace(0.0, 1.0, 14).reshape(7, 2))
        rosidl_path = msgs.rclpy_class('nav_msgs/msg/Path')
        theirs.create_subscription(rosidl_path, 'paths', received_rosidl.append, 10)
        back = theirs.create_publisher(rosidl_path, 'back', 10)
        for _ in range(400):  # an upper bound: stop once both directions arrived
            if publisher.get_subscription_count() and back.get_subscription_count():
                if not received_rosidl:
                    publisher.publish(sent)
                if received_rosidl and not received_ours:
                    back.publish(received_rosidl[0])
            executor.spin_once(timeout_sec=0.02)
            if received_ours:
                break
        assert received_rosidl and received_ours
        got = received_rosidl[0]
        assert got.header.frame_id == 'odom' and len(got.poses) == 7
        assert [p.pose.position.y for p in got.poses] == pytest.approx(
            [p.pose.position.y for p in sent.poses])
        assert type(received_ours[0]) is path_cls      # read back into our classes
        assert msgs.serialize(received_ours[0]) == msgs.serialize(sent)
        accounts.close()
        report = accounts.report()
        assert report['publishes'] == 1 and report['messages_read'] == len(received_ours)
        assert report['serialise_cpu_seconds'] > 0.0 and report['publish_cpu_seconds'] > 0.0
        assert report['deserialise_cpu_seconds'] > 0.0
    finally:
        msgs.select_backend('rclpy')
        ours.destroy_node()
        theirs.destroy_node()
