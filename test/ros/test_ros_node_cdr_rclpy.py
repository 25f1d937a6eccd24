"""Under rclpy's classes (the rosidl transport) the bridge and the state estimator make message
objects, as before they packed CDR; those carry the messages that the rosbags backend packs
(skipped where rclpy is not installed). Compared as messages: rclpy's serialisation leaves its
padding bytes uninitialised, so its bytes differ from rosbags' there."""

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('pybullet')

from ismpc_ros.wire import msgs  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.usefixtures('rclpy_classes')]
CYCLE_NS = 12_000_000


def _on_rosbags(function, *args):
    """`function(*args)` with the rosbags backend selected for the call."""
    msgs.select_backend('rosbags')
    try:
        return function(*args)
    finally:
        msgs.select_backend('rclpy')


def _message(data: bytes, cls):
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, cls)


def test_the_bridge_cycle_under_rclpy_is_the_packed_cycle(nao_cycle_samples):
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    samples = nao_cycle_samples
    covariances = bridge.imu_covariances(0.01, 0.02, 0.03)
    types = dict(zip(('sensors/joint_positions', 'sensors/joint_stiffnesses', 'sensors/fsr',
                      'sensors/accelerometer', 'sensors/gyroscope', 'sensors/angle', 'imu',
                      'sim/ground_truth/odom', 'sim/ground_truth/com', 'sim/ground_truth/cop',
                      'sim/ground_truth/feet', 'joint_states'), bridge._CYCLE_TYPES))
    for sample in samples:
        rosidl = bridge.CycleMessages('odom', 'base_link', 'imu_é', covariances, 'rclpy')
        packed = bridge.CycleMessages('odom', 'base_link', 'imu_é', covariances, 'rosbags')
        theirs = rosidl(sample, 7 * CYCLE_NS)
        ours = _on_rosbags(packed, sample, 7 * CYCLE_NS)
        assert [topic for topic, _ in theirs] == [topic for topic, _ in ours]
        assert len(ours) == 12  # standing: the cop too
        for (topic, data), (_, packed_data) in zip(theirs, ours):
            cls = msgs.rclpy_class(types[topic])
            assert _message(data, cls) == _message(packed_data, cls), topic


def test_the_estimator_publishes_objects_under_rclpy_with_the_packed_bytes():
    pytest.importorskip('pinocchio')
    from ismpc_core.estimation import EstimatorOutput
    from ismpc_ros.nodes.state_estimator import StateEstimatorNode, estimate_cdr
    from ismpc_ros.wire import conversions
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('state_estimator', context=context)
    try:
        estimator = StateEstimatorNode(node)
        published = []
        for publisher in (estimator._pub_state, estimator._pub_odom, estimator._pub_tf):
            publisher.publish = published.append
        rng = np.random.default_rng(1)
        orientation = rng.normal(size=4)
        estimate = EstimatorOutput(1.5, rng.normal(size=3), rng.normal(size=3),
                                   rng.normal(size=3), orientation / np.linalg.norm(orientation),
                                   rng.normal(size=3), rng.normal(size=3), None, None)
        t_ns = 1_500_000_000
        estimator._publish(t_ns, estimate)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert [type(m) for m in published] == [msgs.rclpy_class(name) for name in (
        'ismpc/msg/CoMState', 'nav_msgs/msg/Odometry', 'tf2_msgs/msg/TFMessage')]
    com_state = _on_rosbags(conversions.com_state_cdr, t_ns * 1e-9, 'odom',
                            estimate.com_position, estimate.com_velocity)
    odometry, transform = _on_rosbags(estimate_cdr, t_ns, 'odom', 'base_link', estimate)
    assert published == [_message(data, type(m)) for data, m in zip(
        (com_state, odometry, transform), published)]
