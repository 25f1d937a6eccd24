"""Property tests (hypothesis) of the messages the bridge and the state estimator pack from the
values: for any floats and frame ids, the bytes of `msgs.serialize` of the message functions,
or the same exception. Derandomised (a fixed sequence of examples) and without a database.
"""

import numpy as np
import pytest

from ismpc_ros.wire import msgs

pytest.importorskip('hypothesis')
pytest.importorskip('pybullet')  # (the bridge's module imports the physics)
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

# any float: huge ones overflow the bridge's twist rotation to inf or NaN (numpy warns), as
# they would in the messages the object functions make; both are compared as they are
pytestmark = pytest.mark.filterwarnings('ignore:overflow encountered:RuntimeWarning',
                                        'ignore:invalid value encountered:RuntimeWarning')
SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, database=None)
FLOAT64 = st.floats(allow_nan=True, allow_infinity=True)
FLOAT32 = st.floats(width=32, allow_nan=True, allow_infinity=True)  # float32 fields
FRAMES = st.text(max_size=20)


def _array(elements, size: int):
    return st.lists(elements, min_size=size, max_size=size).map(np.array)


def _outcome(function, *args):
    try:
        return function(*args)
    except Exception as exc:  # noqa: BLE001 (comparing which exception, if any)
        return type(exc)


@st.composite
def samples(draw):
    """A SimSample of any float values (float32 ones within float32's range: beyond it both
    ways raise, tested in test_ros_bridge_node), the cop absent or any 3-vector, joint_states'
    velocity and effort of any length up to 30."""
    from ismpc_sim_bridge.physics import FallStatus, GroundTruth, LolaSensors, SimSample

    def vector(size=3):
        return draw(_array(FLOAT64, size))
    sensors = LolaSensors(
        joint_positions=draw(_array(FLOAT32, 25)), joint_stiffnesses=draw(_array(FLOAT32, 25)),
        joint_velocities=draw(st.lists(FLOAT64, max_size=30).map(np.array)),
        joint_efforts=draw(st.lists(FLOAT64, max_size=30).map(np.array)),
        fsr=draw(_array(FLOAT32, 8)), accelerometer=draw(_array(FLOAT32, 3)),
        gyroscope=draw(_array(FLOAT32, 3)), angle=draw(_array(FLOAT32, 2)),
        imu_orientation=vector(4))
    truth = GroundTruth(
        torso_position=vector(), torso_orientation=vector(4), torso_linear_velocity=vector(),
        torso_angular_velocity=vector(), com_position=vector(), com_velocity=vector(),
        com_acceleration=vector(), cop=draw(st.none() | _array(FLOAT64, 3)),
        left_sole_position=vector(), left_sole_orientation=vector(4),
        right_sole_position=vector(), right_sole_orientation=vector(4),
        left_normal_force=0.0, right_normal_force=0.0, contact_links=())
    return SimSample(draw(st.floats(0.0, 1e6)), sensors, truth, FallStatus())


@SETTINGS
@given(samples(), FRAMES, FRAMES, FRAMES, st.booleans(),
       st.integers(0, 2 ** 31 * 10 ** 9 // 2))
def test_packed_cycle_is_the_serialised_cycle(sample, frame, base, imu, ground_truth, t_ns):
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    encode = bridge.CycleMessages(frame, base, imu, bridge.imu_covariances(0.01, 0.02, 0.03),
                                  msgs.backend(), ground_truth)
    assert _outcome(encode.packed, sample, t_ns) == _outcome(encode.serialized, sample, t_ns)


@SETTINGS
@given(FRAMES, FRAMES, st.integers(-2 ** 31 * 10 ** 9, 2 ** 31 * 10 ** 9 - 1),
       *(_array(FLOAT64, size) for size in (3, 3, 3, 4, 3, 3)))
def test_estimate_cdr_is_the_serialised_estimate(frame, child, t_ns, com_position,
                                                 com_velocity, torso_position,
                                                 torso_orientation, linear, angular):
    from ismpc_core.estimation import EstimatorOutput
    from ismpc_ros.nodes.state_estimator import (
        estimate_cdr,
        odometry_from_estimate,
        transform_from_odometry,
    )
    estimate = EstimatorOutput(0.0, com_position, com_velocity, torso_position,
                               torso_orientation, linear, angular, None, None)

    def serialized():
        odometry = odometry_from_estimate(t_ns, frame, child, estimate)
        return (bytes(msgs.serialize(odometry)),
                bytes(msgs.serialize(transform_from_odometry(odometry))))
    assert _outcome(estimate_cdr, t_ns, frame, child, estimate) == _outcome(serialized)
