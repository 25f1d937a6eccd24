"""walk_visualizer and robot_state: markers and link transforms, in the runtime."""

import math

import numpy as np
import pytest

from ismpc_core.types import PlannedFootstep, Side
from ismpc_ros.nodes.markers import (
    DELETEALL,
    MarkerStyle,
    WalkView,
    is_finite_marker,
    walk_markers,
    walk_markers_cdr,
)
from ismpc_ros.nodes.robot_state import RobotStateNode, transforms_cdr, transforms_msg
from ismpc_ros.nodes.urdf_tree import (
    PoseSolver,
    UrdfError,
    UrdfTree,
    matrix_to_quaternion,
    rpy_matrix,
)
from ismpc_ros.nodes.walk_visualizer import WalkVisualizerNode
from ismpc_ros.params.declaration import ParameterError
from ismpc_ros.wire import conversions, msgs
from ismpc_sim_bridge.model import LOLA_JOINT_NAMES, urdf_path


def _urdf_text() -> str:
    with open(urdf_path(), encoding='utf-8') as f:
        return f.read()


def _chain(tree: UrdfTree, positions: dict, frame: str) -> np.ndarray:
    """T_root_frame composed from the tree's joint transforms."""
    edges = {child: (parent, t) for parent, child, t in tree.joint_transforms(positions)}
    transform = np.eye(4)
    while frame != tree.root:
        parent, t = edges[frame]
        transform = t @ transform
        frame = parent
    return transform


def test_link_transforms_match_pinocchio_forward_kinematics():
    pinocchio = pytest.importorskip('pinocchio')
    model = pinocchio.buildModelFromUrdf(urdf_path())  # fixed base at the URDF root, torso
    data = model.createData()
    tree = UrdfTree.from_text(_urdf_text())
    rng = np.random.default_rng(3)
    for _ in range(5):
        positions = {name: float(rng.uniform(-0.5, 0.5)) for name in LOLA_JOINT_NAMES}
        q = np.zeros(model.nq)
        for name, value in positions.items():
            q[model.joints[model.getJointId(name)].idx_q] = value
        # pinocchio ignores <mimic>: the tree makes RHipYawPitch follow LHipYawPitch
        q[model.joints[model.getJointId('RHipYawPitch')].idx_q] = positions['LHipYawPitch']
        pinocchio.framesForwardKinematics(model, data, q)
        for frame in ('l_sole', 'r_sole', 'Head', 'LForeArm', 'RTibia'):
            if not model.existFrame(frame):
                continue
            expected = data.oMf[model.getFrameId(frame)]
            got = _chain(tree, positions, frame)
            assert np.allclose(got[:3, 3], expected.translation, atol=1e-9), frame
            assert np.allclose(got[:3, :3], expected.rotation, atol=1e-9), frame


def test_rerooting_at_base_link_keeps_every_frame_and_inverts_the_path():
    tree = UrdfTree.from_text(_urdf_text())
    rooted = tree.rooted_at('base_link')
    assert rooted.root == 'base_link'
    assert set(rooted.links) == set(tree.links)
    assert len(set(rooted.links)) == len(rooted.links)   # one parent per frame
    positions = {'LKneePitch': 0.4, 'LHipPitch': -0.3}
    # base_link coincides with torso in this model: the sole is where it was
    assert np.allclose(_chain(rooted, positions, 'l_sole'), _chain(tree, positions, 'l_sole'))
    with pytest.raises(UrdfError, match='nowhere'):
        tree.rooted_at('nowhere')


@pytest.mark.parametrize('text, match', [
    ('not xml', 'not XML'),
    ('<robot><link name="a"/><link name="b"/></robot>', 'one root'),
    ('<robot><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent '
     'link="a"/><child link="b"/><axis xyz="0 0 0"/></joint></robot>', 'zero axis'),
    ('<robot><link name="a"/><link name="b"/><joint name="j" type="fixed"><parent '
     'link="a"/><child link="b"/><origin xyz="0 nan 0"/></joint></robot>', 'finite'),
])
def test_a_malformed_urdf_is_refused_naming_the_problem(text, match):
    with pytest.raises(UrdfError, match=match):
        UrdfTree.from_text(text)


def test_the_pose_solver_gives_the_matrices_transforms():
    tree = UrdfTree.from_text(_urdf_text()).rooted_at('base_link')
    solver = PoseSolver(tree)
    rng = np.random.default_rng(5)
    for _ in range(5):
        positions = {name: float(rng.uniform(-1.0, 1.0)) for name in LOLA_JOINT_NAMES}
        for (p0, c0, matrix), (p1, c1, t, q) in zip(tree.joint_transforms(positions),
                                                    solver.poses(positions)):
            assert (p0, c0) == (p1, c1)
            assert np.allclose(t, matrix[:3, 3], atol=1e-12)
            expected = np.array(matrix_to_quaternion(matrix[:3, :3]))
            assert min(np.linalg.norm(expected - q), np.linalg.norm(expected + q)) < 1e-12


def test_the_transforms_cdr_is_the_serialised_message():
    solver = PoseSolver(UrdfTree.from_text(_urdf_text()).rooted_at('base_link'))
    rng = np.random.default_rng(4)
    names = list(LOLA_JOINT_NAMES) + ['RHipYawPitch', 'not_a_joint']
    for _ in range(40):
        positions = {name: float(rng.choice([rng.normal(), math.nan, math.inf, 0.0]))
                     for name in names if rng.random() < 0.9}
        stamp = conversions.time_msg_ns(int(rng.integers(0, 2**40)))
        assert transforms_cdr(solver, positions, stamp) == bytes(msgs.serialize(
            transforms_msg(solver, positions, stamp)))
    # another tree, other frame names (non-ASCII too): the same
    text = _urdf_text().replace('"l_sole"', '"l_sole_左"')
    assert '"l_sole_左"' in text
    solver = PoseSolver(UrdfTree.from_text(text).rooted_at('torso'))
    stamp = conversions.time_msg_ns(7)
    assert transforms_cdr(solver, {}, stamp) == bytes(msgs.serialize(
        transforms_msg(solver, {}, stamp)))


def test_quaternion_of_a_rotation_matrix_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(50):
        r = rpy_matrix(*rng.uniform(-math.pi, math.pi, 3))
        x, y, z, w = matrix_to_quaternion(r)
        assert x * x + y * y + z * z + w * w == pytest.approx(1.0)
        back = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(back, r, atol=1e-12)


def _joint_state(t: float, positions):
    msg = msgs.get('sensor_msgs/msg/JointState')()
    msg.header = conversions.header(t, '')
    msg.name = list(LOLA_JOINT_NAMES)
    msg.position = [float(v) for v in positions]
    return msg


def test_robot_state_publishes_the_description_once_and_every_link_frame(runtime):
    probe = runtime.create_node('probe')  # first: the runtime replays no latched message
    tf, description = [], []
    probe.create_subscription(msgs.get('tf2_msgs/msg/TFMessage'), '/tf', tf.append, 100)
    probe.create_subscription(msgs.get('std_msgs/msg/String'), '/robot_description',
                              description.append, 10)
    node = RobotStateNode(runtime.create_node('robot_state'))
    publisher = probe.create_publisher(msgs.get('sensor_msgs/msg/JointState'), 'joint_states',
                                       10)
    bad = np.zeros(len(LOLA_JOINT_NAMES))
    bad[3] = math.nan

    def tick():
        t = runtime.now_ns * 1e-9
        publisher.publish(_joint_state(t, bad if 0.5 < t < 0.6 else np.full(25, 0.1)))
    probe.create_timer(0.012, tick)
    runtime.run(duration=1.0)
    assert node.skipped > 0                     # the NaN joint states were not used
    assert 25 <= len(tf) <= 31                  # 30 Hz, only for new joint states
    children = {t.child_frame_id for t in tf[-1].transforms}
    parents = {t.header.frame_id for t in tf[-1].transforms}
    links = set(UrdfTree.from_text(node.description).links)
    assert children | {'base_link'} == links and parents <= links
    assert 'base_link' not in children          # odom -> base_link is the estimator's
    for message in tf:
        for t in message.transforms:
            r, v = t.transform.rotation, t.transform.translation
            assert all(math.isfinite(x) for x in (r.x, r.y, r.z, r.w, v.x, v.y, v.z))
    assert description and description[0].data == _urdf_text()


def test_robot_state_refuses_an_unreadable_urdf_or_an_unknown_root(runtime, tmp_path):
    with pytest.raises(ParameterError, match='urdf'):
        RobotStateNode(runtime.create_node('a', parameter_overrides={
            'urdf': str(tmp_path / 'missing.urdf')}))
    with pytest.raises(ParameterError, match='nowhere'):
        RobotStateNode(runtime.create_node('b', parameter_overrides={'root_frame': 'nowhere'}))


def _plan(t, steps, phase=0):
    msg = msgs.get('ismpc/msg/FootstepPlan')()
    msg.header = conversions.header(t, 'odom')
    msg.phase = phase
    msg.steps = [conversions.footstep_msg(PlannedFootstep(Side(side), np.array([x, y]), yaw,
                                                          t0, t0 + 0.3))
                 for side, x, y, yaw, t0 in steps]
    return msg


def test_markers_show_the_plan_numbered_with_the_support_highlighted():
    view = WalkView(footsteps=_plan(1.0, [(0, 0.0, 0.05, 0.0, 0.0), (1, 0.05, -0.05, 0.0, 0.3),
                                          (0, 0.1, 0.05, 0.0, 0.6)]), first_step_number=7)
    array, dropped = walk_markers(view, 1.0, 'odom', MarkerStyle())
    assert dropped == 0 and array.markers[0].action == DELETEALL
    boxes = [m for m in array.markers if m.ns == 'footsteps']
    assert [round(b.color.a, 2) for b in boxes] == [0.9, 0.35, 0.35]
    assert boxes[0].color.b > boxes[0].color.r and boxes[1].color.r > boxes[1].color.b
    assert [m.text for m in array.markers if m.ns == 'footstep_numbers'] == ['7', '8', '9']
    polygon = [m for m in array.markers if m.ns == 'support_polygon'][0]
    xs = [p.x for p in polygon.points]
    assert max(xs) == pytest.approx(0.08) and min(xs) == pytest.approx(-0.08)


def _nan_inputs(t: float, rng):
    """Planner-like messages with NaN and inf sprinkled in."""
    bad = [math.nan, math.inf, -math.inf]
    plan = _plan(t, [(0, 0.0, 0.05, 0.0, 0.0), (1, 0.05, -0.05, 0.0, 0.3)])
    plan.steps[int(rng.integers(2))].pose.position.x = bad[int(rng.integers(3))]
    times = np.linspace(t, t + 0.6, 13)
    points = np.column_stack([times * 0.1, np.zeros(13)])
    points[int(rng.integers(13)), int(rng.integers(2))] = bad[int(rng.integers(3))]
    path = conversions.path_msg(t, 'odom', times, points, 0.26)
    com = conversions.com_state_msg(t, 'odom', [0.0, math.nan, 0.26], [0.0, 0.0, 0.0])
    zmp = conversions.point_stamped_msg(t, 'odom', [math.inf, 0.0, 0.0])
    push = conversions.push_msg(t, [math.nan, 10.0, 0.0], 0.1)
    return plan, path, com, zmp, push


def test_the_marker_node_never_publishes_a_non_finite_pose(runtime):
    node = WalkVisualizerNode(runtime.create_node('walk_visualizer'))
    probe = runtime.create_node('probe')
    arrays = []
    probe.create_subscription(msgs.get('visualization_msgs/msg/MarkerArray'), 'walk/markers',
                              arrays.append, 100)
    publishers = {topic: probe.create_publisher(msgs.get(type_name), topic, 10)
                  for topic, type_name in (
                      ('walk/footsteps', 'ismpc/msg/FootstepPlan'),
                      ('walk/com_prediction', 'nav_msgs/msg/Path'),
                      ('walk/zmp_prediction', 'nav_msgs/msg/Path'),
                      ('walk/com_ref', 'ismpc/msg/CoMState'),
                      ('walk/com_state', 'ismpc/msg/CoMState'),
                      ('walk/zmp_ref', 'geometry_msgs/msg/PointStamped'),
                      ('sim/push', 'ismpc/msg/Push'))}
    rng = np.random.default_rng(1)

    def tick():
        t = runtime.now_ns * 1e-9
        plan, path, com, zmp, push = _nan_inputs(t, rng)
        good = rng.random() < 0.5  # half the ticks are clean, so markers do get drawn
        publishers['walk/footsteps'].publish(_plan(t, [(0, 0.0, 0.05, 0.0, 0.0)]) if good
                                             else plan)
        publishers['walk/com_prediction'].publish(path)
        publishers['walk/zmp_prediction'].publish(path)
        publishers['walk/com_ref'].publish(com)
        publishers['walk/com_state'].publish(
            conversions.com_state_msg(t, 'odom', [0.0, 0.0, 0.26], [0, 0, 0]) if good else com)
        publishers['walk/zmp_ref'].publish(zmp)
        publishers['sim/push'].publish(
            conversions.push_msg(t, [0.0, 10.0, 0.0], 0.1) if good else push)
    probe.create_timer(0.01, tick)
    runtime.run(duration=2.0)
    assert len(arrays) == pytest.approx(30, abs=1)       # 15 Hz
    assert node.dropped > 0
    drawn = {m.ns for a in arrays for m in a.markers}
    assert {'footsteps', 'footstep_numbers', 'support_polygon', 'push'} <= drawn
    for array in arrays:
        assert all(is_finite_marker(m) for m in array.markers)


def test_the_markers_cdr_is_the_serialised_marker_array():
    """walk_markers_cdr gives the bytes of walk_markers' array and drops the same markers,
    for views with NaN and inf anywhere, any phase, pushes acting or not, missing messages,
    and frames of several lengths."""
    rng = np.random.default_rng(8)
    style = MarkerStyle(push_scale=0.02)
    seen = set()
    for index in range(120):
        t = float(rng.uniform(0.0, 5.0))
        plan, path, com, zmp, push = _nan_inputs(t, rng)
        clean = rng.random() < 0.5
        steps = [(int(rng.integers(2)), float(rng.normal()), float(rng.normal()),
                  float(rng.uniform(-3, 3)), t + 0.3 * j) for j in range(int(rng.integers(0, 6)))]
        view = WalkView(
            footsteps=_plan(t, steps, phase=int(rng.integers(3))) if clean else plan,
            com_prediction=None if rng.random() < 0.2 else conversions.path_msg(
                t, 'odom', [t, t + 0.1], [[0.0, 0.1], [0.2, 0.3]], 0.26) if clean else path,
            zmp_prediction=conversions.path_msg(t, 'odom', [], np.zeros((0, 2))) if clean
            else path,
            com_ref=(conversions.com_state_msg(t, 'odom', [0.0, 0.1, 0.26], [0, 0, 0]) if clean
                     else com) if rng.random() < 0.8 else None,
            zmp_ref=(None if rng.random() < 0.5 else conversions.point_stamped_msg(
                t, 'odom', [0.1, 0.0, 0.0])) if clean else zmp,
            com_state=conversions.com_state_msg(t, 'odom', [0.1, 0.0, 0.26], [0, 0, 0]) if clean
            else com,
            pushes=(push, conversions.push_msg(t - 1.0, [5.0, 0.0, 0.0], 0.5),
                    conversions.push_msg(t, [0.0, -8.0, 1.0], 0.2)),
            first_step_number=int(rng.integers(0, 100)))
        frame = ['odom', 'map', '', 'world_左'][index % 4]
        array, dropped = walk_markers(view, t, frame, style, 0.05)
        data, cdr_dropped = walk_markers_cdr(view, t, frame, style, 0.05)
        assert data == bytes(msgs.serialize(array)) and cdr_dropped == dropped
        seen |= {m.ns for m in array.markers} | ({'dropped'} if dropped else set())
    assert {'footsteps', 'footstep_numbers', 'support_polygon', 'push', 'com_prediction',
            'zmp_prediction', 'com_ref', 'zmp_ref', 'dropped'} <= seen
    assert walk_markers_cdr(WalkView(), 1.0, 'odom')[0] == bytes(msgs.serialize(
        walk_markers(WalkView(), 1.0, 'odom')[0]))  # only the DELETEALL marker
