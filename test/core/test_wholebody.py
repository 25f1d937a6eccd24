"""Whole-body kinematic controller: swing trajectory, task hierarchy, IK, limits, bad inputs."""

import dataclasses
import math

import numpy as np
import pytest

pin = pytest.importorskip('pinocchio')

from ismpc_core.types import Phase, PlannedFootstep, Side  # noqa: E402
from ismpc_core.wholebody import (  # noqa: E402
    LOLA_JOINT_NAMES,
    RobotModel,
    StepBounds,
    StiffnessRamp,
    SwingTrajectory,
    WholeBodyConfig,
    WholeBodyController,
    WholeBodyReference,
    WholeBodyStatus,
)
from ismpc_core.wholebody.hierarchy import _svd, solve_priorities  # noqa: E402
from ismpc_core.wholebody.scripted import ScriptedGait  # noqa: E402
from ismpc_core.wholebody.swing import bell, quintic_blend  # noqa: E402
from ismpc_sim_bridge import model as nao  # noqa: E402
from ismpc_sim_bridge.model.posture import standing_posture  # noqa: E402

DT = 0.012  # [s] LoLA cycle


@pytest.fixture(scope='module')
def robot():
    return RobotModel.from_urdf(nao.urdf_path())


@pytest.fixture(scope='module')
def stand():
    return standing_posture(0.26)


# the standing posture's sole centres: ankles under the hips (100 mm), each sole centre 5.62 mm
# outward of its ankle
STANCE = 0.11124  # [m]


def _double_support(width=STANCE, x=0.0):
    return (PlannedFootstep(Side.LEFT, np.array([x, width / 2]), 0.0, -math.inf, math.inf),
            PlannedFootstep(Side.RIGHT, np.array([x, -width / 2]), 0.0, -math.inf, math.inf))


def _fk(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    com = pin.centerOfMass(robot.model, data, q)
    return data, com


def _hip_pair(robot, q):
    left = robot.model.joints[robot.model.getJointId('LHipYawPitch')].idx_q
    right = robot.model.joints[robot.model.getJointId('RHipYawPitch')].idx_q
    return q[left], q[right]


# ------------------------------------------------------------------ swing trajectory
def test_blend_and_bell_boundary_conditions():
    for tau in (0.0, 1.0):
        s, ds = quintic_blend(tau)
        b, db = bell(tau)
        assert s == pytest.approx(tau) and ds == pytest.approx(0.0)
        assert b == pytest.approx(0.0) and db == pytest.approx(0.0)
    assert bell(0.5)[0] == pytest.approx(1.0)
    eps = 1e-6
    for tau in np.linspace(0.05, 0.95, 7):
        assert quintic_blend(tau)[1] == pytest.approx(
            (quintic_blend(tau + eps)[0] - quintic_blend(tau - eps)[0]) / (2 * eps), abs=1e-6)
        assert bell(tau)[1] == pytest.approx((bell(tau + eps)[0] - bell(tau - eps)[0]) / (2 * eps),
                                             abs=1e-6)


def test_swing_trajectory_ends_apex_and_velocity():
    swing = SwingTrajectory(start=np.array([0.0, 0.05, 0.0]), start_yaw=3.0,
                            end=np.array([0.06, 0.07, 0.01]), end_yaw=-3.0, liftoff=1.0,
                            touchdown=1.3, apex_height=0.025)
    start, end = swing.sample(1.0), swing.sample(1.3)
    np.testing.assert_allclose(start.position, [0.0, 0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(end.position, [0.06, 0.07, 0.01], atol=1e-12)
    for state in (start, end, swing.sample(0.5), swing.sample(2.0)):
        np.testing.assert_allclose(state.linear_velocity, 0.0, atol=1e-12)
        assert state.yaw_rate == pytest.approx(0.0, abs=1e-12)
    # yaw goes the short way round (+pi wrap): 3.0 -> -3.0 passes through pi
    assert abs(swing.sample(1.15).yaw) == pytest.approx(math.pi, abs=1e-9)
    assert end.yaw == pytest.approx(-3.0)
    mid = swing.sample(1.15)
    assert mid.position[2] == pytest.approx(0.005 + 0.025)  # line midpoint + apex
    eps = 1e-6
    for t in np.linspace(1.02, 1.28, 6):
        numeric = (swing.sample(t + eps).position - swing.sample(t - eps).position) / (2 * eps)
        np.testing.assert_allclose(swing.sample(t).linear_velocity, numeric, atol=1e-6)
    # zero velocity at the ends also numerically (one-sided differences)
    np.testing.assert_allclose((swing.sample(1.0 + eps).position - start.position) / eps, 0.0,
                               atol=1e-6)
    np.testing.assert_allclose((end.position - swing.sample(1.3 - eps).position) / eps, 0.0,
                               atol=1e-6)


def test_swing_trajectory_rejects_bad_timing():
    with pytest.raises(ValueError, match='touchdown'):
        SwingTrajectory(np.zeros(3), 0.0, np.zeros(3), 0.0, 1.0, 1.0, 0.02)
    with pytest.raises(ValueError, match='apex_height'):
        SwingTrajectory(np.zeros(3), 0.0, np.zeros(3), 0.0, 0.0, 1.0, -0.01)


# ------------------------------------------------------------------ task hierarchy
def test_priorities_keep_higher_levels_exact():
    rng = np.random.default_rng(0)
    high = (rng.standard_normal((3, 6)), rng.standard_normal(3))
    low = (rng.standard_normal((5, 6)), rng.standard_normal(5))
    bound = np.full(6, np.inf)
    solution = solve_priorities([high, low], -bound, bound, damping=1e-9)
    np.testing.assert_allclose(high[0] @ solution.u, high[1], atol=1e-8)
    # the low level is the least-squares solution within the null space of the high one
    null = np.linalg.svd(high[0])[2][3:].T
    u0 = np.linalg.pinv(high[0]) @ high[1]
    best = u0 + null @ np.linalg.lstsq(low[0] @ null, low[1] - low[0] @ u0, rcond=None)[0]
    np.testing.assert_allclose(solution.u, best, atol=1e-7)


def test_priorities_saturate_within_bounds():
    jacobian = np.eye(3)
    solution = solve_priorities([(jacobian, np.array([2.0, -3.0, 0.5]))], -np.ones(3),
                                np.ones(3), damping=1e-9)
    np.testing.assert_allclose(solution.u, [1.0, -1.0, 0.5], atol=1e-12)
    assert list(solution.saturated) == [True, True, False]
    # with redundancy, the free variable takes over what the saturated one cannot do
    solution = solve_priorities([(np.array([[1.0, 1.0]]), np.array([1.5]))],
                                np.array([-0.2, -10.0]), np.array([0.2, 10.0]), damping=1e-9)
    assert solution.u[0] <= 0.2 + 1e-12
    assert solution.u.sum() == pytest.approx(1.5, abs=1e-9)


def test_a_level_left_no_freedom_changes_nothing():
    # the levels above take every direction: the lower one adds nothing (its SVD is skipped,
    # and the result is the one the SVD's all-insignificant directions would give)
    rng = np.random.default_rng(1)
    high = (rng.standard_normal((6, 6)), rng.standard_normal(6))
    low = (rng.standard_normal((4, 6)), rng.standard_normal(4))
    bound = np.full(6, np.inf)
    alone = solve_priorities([high], -bound, bound)
    both = solve_priorities([high, low], -bound, bound)
    assert both.u.tobytes() == alone.u.tobytes()
    # the same lower level with freedom left does move the solution
    partly = solve_priorities([(high[0][:3], high[1][:3]), low], -bound, bound)
    assert np.abs(partly.u - solve_priorities([(high[0][:3], high[1][:3])], -bound,
                                              bound).u).max() > 1e-3


def test_the_level_svd_is_numpys():
    rng = np.random.default_rng(2)
    for shape in ((12, 17), (6, 17), (3, 17), (9, 16), (17, 17)):
        matrix = rng.standard_normal(shape)
        left, singular, right_t = _svd(matrix)
        expected = np.linalg.svd(matrix, full_matrices=False)
        np.testing.assert_allclose(singular, expected[1], rtol=1e-12)
        np.testing.assert_allclose((left * singular) @ right_t, matrix, atol=1e-12)
        assert left.flags.c_contiguous and right_t.flags.c_contiguous  # numpy's order


# ------------------------------------------------------------------ model
def test_model_matches_the_bridge_tables(robot):
    assert LOLA_JOINT_NAMES == nao.LOLA_JOINT_NAMES
    np.testing.assert_allclose(robot.lower, nao.LOLA_LOWER_LIMITS)
    np.testing.assert_allclose(robot.upper, nao.LOLA_UPPER_LIMITS)
    assert robot.total_mass == pytest.approx(nao.TOTAL_MASS)
    q = robot.configuration(np.full(25, 0.1))
    assert _hip_pair(robot, q) == (pytest.approx(0.1), pytest.approx(0.1))


# ------------------------------------------------------------------ IK
def _run(controller, measured, reference_at, t_end, t0=0.0, check=None):
    command = None
    steps = int(round((t_end - t0) / DT))
    for k in range(steps + 1):
        t = t0 + k * DT
        joints = measured if command is None else command.joint_positions
        command = controller.step(joints, reference_at(t), t)
        if check is not None:
            check(t, command)
    return command


def test_ik_reaches_a_reachable_com_target(robot, stand):
    controller = WholeBodyController(robot)
    feet = _double_support()
    target = np.array([0.015, 0.03, 0.245])
    command = _run(controller, stand,
                   lambda t: WholeBodyReference(t, target, np.zeros(3), feet), 1.5)
    assert command.status is WholeBodyStatus.OK
    q = controller.configuration
    data, com = _fk(robot, q)
    np.testing.assert_allclose(com, target, atol=1e-4)
    for frame, y in ((robot.left_sole, STANCE / 2), (robot.right_sole, -STANCE / 2)):
        np.testing.assert_allclose(data.oMf[frame].translation, [0.0, y, 0.0], atol=1e-5)
        np.testing.assert_allclose(data.oMf[frame].rotation, np.eye(3), atol=1e-5)
    # torso upright, yaw = feet yaw
    np.testing.assert_allclose(data.oMf[robot.torso].rotation, np.eye(3), atol=2e-3)
    # the output joints reproduce the internal configuration (coupled hip included)
    assert _hip_pair(robot, q)[0] == pytest.approx(_hip_pair(robot, q)[1], abs=0.0)
    np.testing.assert_allclose(robot.joint_positions(q), command.joint_positions, atol=1e-12)


def test_walk_tracks_com_and_swing_and_keeps_hips_coupled(robot, stand):
    controller = WholeBodyController(robot, WholeBodyConfig(swing_apex_height=0.03))
    gait = ScriptedGait(steps=3, step_length=0.04, shift_duration=0.6, swing_duration=0.4)
    phases, apex = set(), {Side.LEFT: 0.0, Side.RIGHT: 0.0}

    def check(t, command):
        assert not command.status.holding, command.message
        phases.add(command.phase)
        q = controller.configuration
        left, right = _hip_pair(robot, q)
        assert left == right
        assert np.all(command.joint_positions >= robot.lower)
        assert np.all(command.joint_positions <= robot.upper)
        if t > 0.05:
            assert command.com_error < 2e-3
            assert command.sole_error < 2e-3
        data, _ = _fk(robot, q)
        for side, frame in ((Side.LEFT, robot.left_sole), (Side.RIGHT, robot.right_sole)):
            apex[side] = max(apex[side], data.oMf[frame].translation[2])

    _run(controller, stand, gait.reference, gait.end_time + 0.3, check=check)
    assert phases == {Phase.DOUBLE_STANCE, Phase.LEFT_STANCE, Phase.RIGHT_STANCE}
    assert apex[Side.LEFT] == pytest.approx(0.03, abs=2e-3)
    assert apex[Side.RIGHT] == pytest.approx(0.03, abs=2e-3)
    data, com = _fk(robot, controller.configuration)
    final = {s.side: s.position for s in gait.footsteps() if s.liftoff == math.inf}
    np.testing.assert_allclose(data.oMf[robot.left_sole].translation[:2], final[Side.LEFT],
                               atol=1e-4)
    np.testing.assert_allclose(data.oMf[robot.right_sole].translation[:2], final[Side.RIGHT],
                               atol=1e-4)
    np.testing.assert_allclose(com, gait.com(gait.end_time)[0], atol=1e-3)


def test_turning_step_uses_the_coupled_hip(robot, stand):
    controller = WholeBodyController(robot)
    t_lift, t_land = 0.3, 0.7
    plan = (PlannedFootstep(Side.RIGHT, np.array([0.0, -0.05]), 0.0, -math.inf, math.inf),
            PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]), 0.0, -math.inf, t_lift),
            PlannedFootstep(Side.LEFT, np.array([0.01, 0.06]), 0.3, t_land, math.inf))
    com = np.array([0.0, -0.04, 0.26])
    hips = []

    def check(t, command):
        assert not command.status.holding, command.message
        left, right = _hip_pair(robot, controller.configuration)
        assert left == right
        hips.append(left)

    # first shift the CoM over the right foot with both feet down, then step
    _run(controller, stand, lambda t: WholeBodyReference(t, com, np.zeros(3), plan), 1.2,
         check=check)
    data, _ = _fk(robot, controller.configuration)
    rotation = data.oMf[robot.left_sole].rotation
    assert math.atan2(rotation[1, 0], rotation[0, 0]) == pytest.approx(0.3, abs=2e-3)
    assert max(abs(h) for h in hips) > 0.05  # the hip yaw-pitch did the turning


def test_limits_saturate_without_violation(robot, stand):
    controller = WholeBodyController(robot)
    feet = _double_support()
    low = np.array([0.0, 0.0, 0.12])  # far below what the knees allow
    statuses = set()

    def check(t, command):
        statuses.add(command.status)
        assert np.all(command.joint_positions >= robot.lower - 1e-12)
        assert np.all(command.joint_positions <= robot.upper + 1e-12)
        q = controller.configuration
        joints = robot.joint_positions(q)
        assert np.all(joints >= robot.lower - 1e-12) and np.all(joints <= robot.upper + 1e-12)
        assert _hip_pair(robot, q)[0] == _hip_pair(robot, q)[1]

    command = _run(controller, stand,
                   lambda t: WholeBodyReference(t, low, np.zeros(3), feet), 2.0, check=check)
    assert WholeBodyStatus.SATURATED in statuses or WholeBodyStatus.TRACKING_ERROR in statuses
    assert command.status is WholeBodyStatus.TRACKING_ERROR
    assert command.com_error > 0.05
    # the ankles (first to saturate when crouching with flat feet) sit at their limit margin
    margin = controller.config.joint_limit_margin
    for name in ('LAnklePitch', 'RAnklePitch'):
        index = robot.index(name)
        assert command.joint_positions[index] == pytest.approx(robot.lower[index] + margin,
                                                               abs=1e-6)
    # the feet stayed put although the CoM task is infeasible (it has lower priority)
    data, _ = _fk(robot, controller.configuration)
    for frame, y in ((robot.left_sole, STANCE / 2), (robot.right_sole, -STANCE / 2)):
        np.testing.assert_allclose(data.oMf[frame].translation, [0.0, y, 0.0], atol=1e-6)
        np.testing.assert_allclose(data.oMf[frame].rotation, np.eye(3), atol=1e-6)


def test_joint_velocity_limit_bounds_each_cycle(robot, stand):
    config = WholeBodyConfig(convergence_gain=1.0)
    controller = WholeBodyController(robot, config)
    feet = _double_support()
    jump = np.array([0.0, 0.04, 0.24])  # a jump in the reference
    previous = stand.copy()

    def check(t, command):
        nonlocal previous
        step = np.abs(command.joint_positions - previous)
        limit = config.joint_velocity_scale * robot.velocity_limit * DT
        assert np.all(step <= limit + 1e-9)
        previous = command.joint_positions.copy()

    _run(controller, stand, lambda t: WholeBodyReference(t, jump, np.zeros(3), feet), 0.3,
         check=check)


# ------------------------------------------------------------------ bad inputs
@pytest.fixture
def running(robot, stand):
    controller = WholeBodyController(robot)
    feet = _double_support()
    target = np.array([0.0, 0.01, 0.26])
    command = _run(controller, stand, lambda t: WholeBodyReference(t, target, np.zeros(3), feet),
                   0.24)
    return controller, command, feet, target


def test_nan_joint_state_holds_the_last_command(running):
    controller, last, feet, target = running
    bad = last.joint_positions.copy()
    bad[3] = np.nan
    command = controller.step(bad, WholeBodyReference(0.252, target, np.zeros(3), feet), 0.252)
    assert command.status is WholeBodyStatus.HOLD_INVALID_JOINT_STATE
    assert command.status.holding
    np.testing.assert_array_equal(command.joint_positions, last.joint_positions)
    for wrong in (np.zeros(24), None, 'joints'):
        command = controller.step(wrong, WholeBodyReference(0.252, target, np.zeros(3), feet),
                                  0.252)
        assert command.status is WholeBodyStatus.HOLD_INVALID_JOINT_STATE
    # and it recovers
    command = controller.step(last.joint_positions,
                              WholeBodyReference(0.264, target, np.zeros(3), feet), 0.264)
    assert command.status is WholeBodyStatus.OK


def test_stale_reference_holds(running):
    controller, last, feet, target = running
    reference = WholeBodyReference(0.24, target + 0.01, np.zeros(3), feet)
    command = controller.step(last.joint_positions, reference, 0.24 + 0.051)
    assert command.status is WholeBodyStatus.HOLD_STALE_REFERENCE
    assert 'ms old' in command.message
    np.testing.assert_array_equal(command.joint_positions, last.joint_positions)
    command = controller.step(last.joint_positions, reference, 0.24 + 0.049)
    assert not command.status.holding


def test_unreachable_footstep_holds_before_liftoff(running):
    controller, last, _, target = running
    plan = (PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]), 0.0, -math.inf, 0.4),
            PlannedFootstep(Side.RIGHT, np.array([0.0, -0.05]), 0.0, -math.inf, math.inf),
            PlannedFootstep(Side.LEFT, np.array([0.45, 0.05]), 0.0, 0.7, math.inf))
    command = controller.step(last.joint_positions,
                              WholeBodyReference(0.252, target, np.zeros(3), plan), 0.252)
    assert command.status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP
    assert 'reachable' in command.message
    np.testing.assert_array_equal(command.joint_positions, last.joint_positions)
    crossing = plan[:2] + (PlannedFootstep(Side.LEFT, np.array([0.0, -0.1]), 0.0, 0.7,
                                           math.inf),)
    command = controller.step(last.joint_positions,
                              WholeBodyReference(0.264, target, np.zeros(3), crossing), 0.264)
    assert command.status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP


def test_malformed_references_hold(running):
    controller, last, feet, target = running
    t = 0.252
    bad_refs = [
        WholeBodyReference(t, np.array([np.nan, 0.0, 0.26]), np.zeros(3), feet),
        WholeBodyReference(t, target, np.zeros(2), feet),
        WholeBodyReference(t, target, np.zeros(3), ()),
        WholeBodyReference(t, target, np.zeros(3), (PlannedFootstep(
            Side.LEFT, np.array([np.nan, 0.0]), 0.0, 0.0, 1.0),)),
        WholeBodyReference(math.nan, target, np.zeros(3), feet),
        'not a reference',
    ]
    for reference in bad_refs:
        command = controller.step(last.joint_positions, reference, t)
        assert command.status is WholeBodyStatus.HOLD_INVALID_REFERENCE, reference
        np.testing.assert_array_equal(command.joint_positions, last.joint_positions)
    # both feet in the air
    airborne = (PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]), 0.0, 1.0, math.inf),
                PlannedFootstep(Side.RIGHT, np.array([0.0, -0.05]), 0.0, 1.0, math.inf))
    fresh = WholeBodyController(controller.model)
    command = fresh.step(last.joint_positions,
                         WholeBodyReference(t, target, np.zeros(3), airborne), t)
    assert command.status.holding


def test_no_reference_and_internal_errors_never_raise(robot, stand, monkeypatch):
    controller = WholeBodyController(robot)
    command = controller.step(stand, None, 0.0)
    assert command.status is WholeBodyStatus.HOLD_NO_REFERENCE
    np.testing.assert_allclose(command.joint_positions, robot.clamp(stand))
    command = controller.step(np.full(25, np.nan), None, 0.0)
    np.testing.assert_allclose(command.joint_positions, controller.posture)

    def broken(*args, **kwargs):
        raise RuntimeError('boom')

    monkeypatch.setattr(controller, '_solve', broken)
    reference = WholeBodyReference(0.0, np.array([0.0, 0.0, 0.26]), np.zeros(3),
                                   _double_support())
    command = controller.step(stand, reference, 0.0)
    assert command.status is WholeBodyStatus.HOLD_INTERNAL_ERROR
    assert 'boom' in command.message


# ------------------------------------------------------------------ measured re-anchoring
def test_reanchor_to_measured_follows_the_joints(robot, stand):
    controller = WholeBodyController(robot, WholeBodyConfig(reanchor_to_measured=True))
    feet = _double_support()
    target = np.array([0.0, 0.02, 0.255])
    command = _run(controller, stand,
                   lambda t: WholeBodyReference(t, target, np.zeros(3), feet), 1.0)
    assert command.status is WholeBodyStatus.OK
    _, com = _fk(robot, controller.configuration)
    np.testing.assert_allclose(com, target, atol=2e-3)


# ------------------------------------------------------------------ config and ramp
@pytest.mark.parametrize('field, value', [
    ('control_period', 0.0), ('max_reference_age', -1.0), ('convergence_gain', 1.5),
    ('joint_velocity_scale', 0.0), ('swing_apex_height', -0.01), ('ik_joints', ('Nope',)),
    ('posture', (('HeadYaw', math.nan),)), ('torso_pitch', 1.0), ('damping', math.inf),
    ('ankle_roll_damping', -0.01), ('ankle_roll_damping', 0.5),
    ('ankle_roll_damping', math.nan),
])
def test_config_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(WholeBodyConfig(), **{field: value})


def test_step_bounds_validation():
    with pytest.raises(ValueError, match='min_width'):
        StepBounds(min_width=0.3, max_width=0.2)


def test_stiffness_ramp():
    ramp = StiffnessRamp(duration=2.0)
    assert ramp.value(5.0) == 0.0 and not ramp.done(5.0)
    ramp.start(10.0)
    values = [ramp.value(10.0 + 0.1 * k) for k in range(21)]
    assert values[0] == 0.0 and values[-1] == 1.0 and values[10] == pytest.approx(0.5)
    assert all(b >= a for a, b in zip(values, values[1:]))
    assert not ramp.done(11.99) and ramp.done(12.0)
    ramp.start(0.0, initial=0.4)   # 0.6 of a full ramp: 1.2 s, the same rate of change
    assert ramp.value(0.0) == pytest.approx(0.4) and ramp.value(0.6) == pytest.approx(0.7)
    assert not ramp.done(1.19) and ramp.done(1.2) and ramp.value(1.2) == 1.0
    ramp.start(5.0, initial=1.0)   # already stiff: nothing to ramp
    assert ramp.done(5.0) and ramp.value(5.0) == 1.0
    with pytest.raises(ValueError, match='duration'):
        StiffnessRamp(duration=0.0)
    with pytest.raises(ValueError, match='target'):
        StiffnessRamp(target=1.5)


def test_scripted_gait_is_consistent():
    gait = ScriptedGait(steps=2, step_length=0.03)
    for t in np.linspace(0.0, gait.end_time + 0.5, 60):
        plan = gait.plan(t)
        contacts = {s.side for s in plan if s.touchdown <= t < s.liftoff}
        assert contacts, t  # never both feet in the air
    position, velocity = gait.com(gait.end_time + 1.0)
    np.testing.assert_allclose(velocity, 0.0)
    assert position[2] == gait.com_height


def test_a_step_never_taken_keeps_holding(running):
    controller, last, _, target = running
    # the left step is refused before lift-off; once its touch-down passes, the plan has the
    # left foot standing 0.45 m ahead: still refused, the foot is where it was
    plan = (PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]), 0.0, -math.inf, 0.3),
            PlannedFootstep(Side.RIGHT, np.array([0.0, -0.05]), 0.0, -math.inf, math.inf),
            PlannedFootstep(Side.LEFT, np.array([0.45, 0.05]), 0.0, 0.5, math.inf))
    for t in (0.252, 0.4, 0.6, 1.0):
        command = controller.step(last.joint_positions,
                                  WholeBodyReference(t, target, np.zeros(3), plan), t)
        assert command.status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP, t
        np.testing.assert_array_equal(command.joint_positions, last.joint_positions)
    assert 'not taken' in command.message
    # a plan that agrees with the feet again is tracked
    feet = _double_support()
    command = controller.step(last.joint_positions,
                              WholeBodyReference(1.012, target, np.zeros(3), feet), 1.012)
    assert not command.status.holding


def test_hold_posture_is_the_safe_posture_before_the_first_command(robot, stand):
    controller = WholeBodyController(robot)
    held = stand.copy()
    held[robot.index('HeadYaw')] = 0.3
    controller.hold_posture(held)
    sagged = stand.copy()
    sagged[robot.index('LKneePitch')] += 0.1
    command = controller.step(sagged, None, 0.0)
    assert command.status is WholeBodyStatus.HOLD_NO_REFERENCE
    np.testing.assert_array_equal(command.joint_positions, robot.clamp(held))
    with pytest.raises(ValueError, match='finite'):
        controller.hold_posture(np.full(25, np.nan))


def test_swing_sole_reaches_its_target_by_forward_kinematics(robot, stand):
    controller = WholeBodyController(robot, WholeBodyConfig(swing_apex_height=0.015))
    landing = np.array([0.04, 0.06])
    plan = (PlannedFootstep(Side.RIGHT, np.array([0.0, -0.05]), 0.0, -math.inf, math.inf),
            PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]), 0.0, -math.inf, 0.8),
            PlannedFootstep(Side.LEFT, landing, 0.0, 1.2, math.inf))
    com = np.array([0.0, -0.04, 0.25])
    mid_swing = {}

    def check(t, command):
        assert not command.status.holding, command.message
        if abs(t - 1.0) < DT / 2:
            data, _ = _fk(robot, controller.configuration)
            mid_swing['z'] = data.oMf[robot.left_sole].translation[2]

    _run(controller, stand, lambda t: WholeBodyReference(t, com, np.zeros(3), plan), 1.5,
         check=check)
    data, com_now = _fk(robot, controller.configuration)
    np.testing.assert_allclose(data.oMf[robot.left_sole].translation, [*landing, 0.0],
                               atol=1e-4)
    np.testing.assert_allclose(data.oMf[robot.left_sole].rotation, np.eye(3), atol=1e-4)
    np.testing.assert_allclose(data.oMf[robot.right_sole].translation, [0.0, -0.05, 0.0],
                               atol=1e-5)
    np.testing.assert_allclose(com_now, com, atol=1e-3)
    assert mid_swing['z'] == pytest.approx(0.015, abs=1e-3)


def test_next_step_is_checked_against_where_the_swing_foot_lands(robot, stand):
    # right swings 0 -> 0.1 m while the left is planned to 0.2 m: 0.2 m from the right foot's
    # lift-off pose (beyond max_forward 0.15) but 0.1 m from where it lands: reachable
    controller = WholeBodyController(robot, WholeBodyConfig(swing_apex_height=0.01))
    plan = (PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]), 0.0, -math.inf, 1.1),
            PlannedFootstep(Side.RIGHT, np.array([0.0, -0.05]), 0.0, -math.inf, 0.6),
            PlannedFootstep(Side.RIGHT, np.array([0.1, -0.05]), 0.0, 1.0, math.inf),
            PlannedFootstep(Side.LEFT, np.array([0.2, 0.05]), 0.0, 1.5, math.inf))
    com = np.array([0.0, 0.04, 0.25])

    def check(t, command):
        assert not command.status.holding, (t, command.message)

    _run(controller, stand, lambda t: WholeBodyReference(t, com, np.zeros(3), plan), 0.9,
         check=check)


def test_tilt_compensation_leans_the_model_torso_feet_flat(robot, stand):
    config = WholeBodyConfig(tilt_compensation_gain=0.5, max_tilt_compensation=0.2)
    controller = WholeBodyController(robot, config)
    feet = _double_support()
    com = np.array([0.0, 0.0, 0.25])
    command = None
    for k in range(120):
        t = k * DT
        joints = stand if command is None else command.joint_positions
        command = controller.step(joints, WholeBodyReference(t, com, np.zeros(3), feet), t,
                                  torso_tilt=(0.06, -0.04))
        assert not command.status.holding, command.message
    data, com_now = _fk(robot, controller.configuration)
    rotation = data.oMf[robot.torso].rotation
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    pitch = math.asin(-rotation[2, 0])
    assert roll == pytest.approx(0.03, abs=2e-3) and pitch == pytest.approx(-0.02, abs=2e-3)
    for frame in (robot.left_sole, robot.right_sole):
        np.testing.assert_allclose(data.oMf[frame].rotation, np.eye(3), atol=1e-5)
    np.testing.assert_allclose(com_now, com, atol=1e-3)
    # without a tilt (None or NaN) the torso goes back upright
    for k in range(120, 240):
        t = k * DT
        command = controller.step(command.joint_positions,
                                  WholeBodyReference(t, com, np.zeros(3), feet), t,
                                  torso_tilt=None if k < 180 else (math.nan, 0.0))
    data, _ = _fk(robot, controller.configuration)
    np.testing.assert_allclose(data.oMf[robot.torso].rotation, np.eye(3), atol=2e-3)


def test_ankle_roll_damper_adds_the_roll_rate_on_the_feet_in_contact(robot, stand):
    gain = 0.05
    damped = WholeBodyController(robot, WholeBodyConfig(ankle_roll_damping=gain))
    plain = WholeBodyController(robot)
    gait = ScriptedGait(steps=2, step_length=0.03, shift_duration=0.5, swing_duration=0.3)
    ankle = {Side.LEFT: LOLA_JOINT_NAMES.index('LAnkleRoll'),
             Side.RIGHT: LOLA_JOINT_NAMES.index('RAnkleRoll')}
    in_contact = {Phase.DOUBLE_STANCE: (Side.LEFT, Side.RIGHT),
                  Phase.LEFT_STANCE: (Side.LEFT,), Phase.RIGHT_STANCE: (Side.RIGHT,)}
    phases = set()
    for k in range(int(gait.end_time / DT)):
        t = k * DT
        rate = 0.8 * math.sin(7.0 * t)
        # a NaN gyro (or none) means no damping, never a held posture
        gyro = (math.nan, 0.0, 0.0) if 40 <= k < 45 else (rate, 0.3, -0.2)
        a = damped.step(stand, gait.reference(t), t, torso_rate=gyro)
        b = plain.step(stand, gait.reference(t), t)
        assert not a.status.holding and a.phase is b.phase, a.message
        phases.add(a.phase)
        expected = b.joint_positions.copy()
        if not 40 <= k < 45:
            for side in in_contact[a.phase]:
                expected[ankle[side]] += gain * rate
        np.testing.assert_allclose(a.joint_positions, robot.clamp(expected), atol=1e-12)
        # the damper is on the command only: the internal configuration is the IK's
        np.testing.assert_array_equal(damped.configuration, plain.configuration)
    assert phases == {Phase.DOUBLE_STANCE, Phase.LEFT_STANCE, Phase.RIGHT_STANCE}
    # an absurd rate (finite: a float32 maximum) leaves the ankles inside the IK's limits, and
    # the damper works again with the next sane rate
    margin = damped.config.joint_limit_margin
    for k, rate in enumerate((3.4e38, -3.4e38, 0.5)):
        t = gait.end_time + k * DT
        a = damped.step(stand, gait.reference(t), t, torso_rate=(rate, 0.0, 0.0))
        b = plain.step(stand, gait.reference(t), t)
        for side in in_contact[a.phase]:
            assert robot.lower[ankle[side]] + margin - 1e-12 <= a.joint_positions[ankle[side]] \
                <= robot.upper[ankle[side]] - margin + 1e-12
        if rate == 0.5:
            for side in in_contact[a.phase]:
                assert a.joint_positions[ankle[side]] == pytest.approx(
                    b.joint_positions[ankle[side]] + gain * 0.5, abs=1e-12)


def test_ankle_roll_damper_waits_for_the_roll_rate_rms_to_rise(robot, stand):
    # scaled in from 0.45 to 0.65 rad/s of rms over 0.5 s: a slow roll is left alone, a
    # sustained fast one is damped in full
    config = WholeBodyConfig(ankle_roll_damping=0.05, ankle_roll_damping_onset=0.45,
                             ankle_roll_damping_full=0.65, ankle_roll_damping_window=0.5)
    damped, plain = WholeBodyController(robot, config), WholeBodyController(robot)
    feet = _double_support()
    com = np.array([0.0, 0.0, 0.25])
    roll = [LOLA_JOINT_NAMES.index(n) for n in ('LAnkleRoll', 'RAnkleRoll')]
    offsets = []
    for k in range(300):
        t = k * DT
        rate = 0.3 if k < 150 else 1.0  # rms 0.3, then towards 1.0 rad/s
        a = damped.step(stand, WholeBodyReference(t, com, np.zeros(3), feet), t,
                        torso_rate=(rate, 0.0, 0.0))
        b = plain.step(stand, WholeBodyReference(t, com, np.zeros(3), feet), t)
        offsets.append(a.joint_positions[roll] - b.joint_positions[roll])
    offsets = np.array(offsets)
    np.testing.assert_array_equal(offsets[:150], 0.0)
    # the rms: a first-order low-pass of the squared rate, a = dt / (0.5 + dt), from 0
    alpha, mean_square, expected = DT / (0.5 + DT), 0.0, []
    for k in range(300):
        mean_square += alpha * ((0.3 if k < 150 else 1.0) ** 2 - mean_square)
        expected.append(0.05 * min(1.0, max(0.0, (math.sqrt(mean_square) - 0.45) / 0.2)))
    for side in range(2):
        np.testing.assert_allclose(offsets[:, side], expected, atol=1e-9)
    assert 0.0 < offsets[160, 0] < 0.05 and offsets[-1, 0] == pytest.approx(0.05)


def test_height_blend_goes_from_the_measured_to_the_reference_height():
    from ismpc_core.wholebody import HeightBlend
    blend = HeightBlend(duration=1.0)
    position, velocity = np.array([0.1, 0.0, 0.25]), np.array([0.05, 0.0, 0.0])
    unchanged = blend.apply(0.5, position, velocity)  # before start: untouched
    np.testing.assert_array_equal(unchanged[0], position)
    blend.start(2.0, 0.26)
    z0, v0 = blend.apply(2.0, position, velocity)
    assert z0[2] == pytest.approx(0.26) and v0[2] == pytest.approx(0.0)
    np.testing.assert_array_equal(z0[:2], position[:2])
    mid, rate = blend.apply(2.5, position, velocity)
    assert mid[2] == pytest.approx(0.255) and rate[2] == pytest.approx(-0.01 * 1.875)
    end, end_rate = blend.apply(3.0, position, velocity)
    assert end[2] == pytest.approx(0.25) and end_rate[2] == pytest.approx(0.0)
    # numeric derivative agrees with the rate
    h = 1e-6
    numeric = (blend.apply(2.3 + h, position, velocity)[0][2]
               - blend.apply(2.3 - h, position, velocity)[0][2]) / (2 * h)
    assert blend.apply(2.3, position, velocity)[1][2] == pytest.approx(numeric, rel=1e-6)
    with pytest.raises(ValueError, match='duration'):
        HeightBlend(duration=0.0)
