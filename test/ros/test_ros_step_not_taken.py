"""A step not taken: whole_body refuses a plan with a grounded foot elsewhere and publishes
walk/contacts (the soles it stands on); the gait planner re-plans standing on them (standalone
runtime, the real planner)."""

import numpy as np
from test_ros_whole_body_node import _node, _start

from ismpc_core.types import PlannedFootstep, PlannerStatus, Side
from ismpc_core.wholebody import RobotModel, WholeBodyStatus
from ismpc_ros.nodes.gait_planner import GaitPlannerNode
from ismpc_ros.wire import conversions, msgs
from ismpc_sim_bridge import model as nao
from ismpc_sim_bridge.model.posture import standing_posture


def _contacts(runtime):
    received = []
    runtime.create_node('contacts_probe').create_subscription(
        msgs.get('ismpc/msg/FootstepPlan'), 'walk/contacts', received.append, 10)
    return received


def test_whole_body_refusing_a_step_not_taken_publishes_where_it_stands(runtime):
    robot = RobotModel.from_urdf(nao.urdf_path())
    stand = standing_posture(0.26)
    node = _node(runtime, robot)
    _, _, _, planner = _start(runtime, robot, stand)
    received = _contacts(runtime)
    coms = []
    runtime.create_node('com_probe').create_subscription(
        msgs.get('ismpc/msg/CoMState'), 'walk/contacts_com', coms.append, 10)
    runtime.run(until=1.0)
    assert node.last_status is not WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP and not received
    right = planner.right.copy()
    planner.right = right + np.array([0.05, 0.0])  # the plan has it 5 cm ahead, grounded
    runtime.run(until=1.2)
    assert node.last_status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP
    assert node.controller.step_not_taken and received
    feet = conversions.measured_feet_from_msg(received[-1])
    assert feet.left_contact and feet.right_contact
    # where the soles stand, not where the plan has them
    np.testing.assert_allclose(feet.right[:2], right, atol=0.005)
    np.testing.assert_allclose(feet.left[:2], planner.left, atol=0.005)
    # with the CoM of the posture it holds, in the same frame, at rest: between the soles
    com = coms[-1]
    assert min(planner.left[1], right[1]) < com.position.y < max(planner.left[1], right[1])
    assert abs(com.position.x - planner.com[0]) < 0.02 and com.velocity.x == 0.0
    # a plan that fits the feet again is tracked, and nothing more is published
    planner.right = right
    count = len(received)
    runtime.run(until=1.4)
    assert node.last_status is not WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP
    assert len(received) == count


def test_an_unreachable_step_is_held_then_once_due_re_planned_as_not_taken(runtime):
    # a bad plan (a step out of reach) is held without telling the planner; once the step's
    # touchdown has passed the plan has the foot grounded where it never went: a step not
    # taken, and the soles go out
    robot = RobotModel.from_urdf(nao.urdf_path())
    node = _node(runtime, robot)
    _, _, _, planner = _start(runtime, robot, standing_posture(0.26), step_at=0.8)
    right = planner.right.copy()
    planner.step_to = right + np.array([0.5, 0.0])
    received = _contacts(runtime)
    runtime.run(until=1.05)  # touchdown at 1.1 s
    assert node.last_status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP
    assert not node.controller.step_not_taken and not received
    runtime.run(until=1.2)
    assert node.controller.step_not_taken and received
    feet = conversions.measured_feet_from_msg(received[-1])
    np.testing.assert_allclose(feet.right[:2], right, atol=0.005)


def test_the_planner_re_plans_standing_on_the_contacts(runtime):
    estimator = runtime.create_node('estimator')
    state = estimator.create_publisher(msgs.get('ismpc/msg/CoMState'), 'walk/com_state', 10)
    estimator.create_timer(0.01, lambda: state.publish(conversions.com_state_msg(
        runtime.now_ns * 1e-9, 'odom', [0.02, 0.0, 0.26], [0.0, 0.0, 0.0])))
    # the robot's feedback mode (config/gait_planner.yaml): the plan's own state, fed back
    # against the estimate, whose slow offset is the frame offset
    planner = GaitPlannerNode(runtime.create_node('gait_planner', parameter_overrides={
        'planner.feedback_mode': 'disturbance', 'planner.feedback_bias_time_constant': 1.0}))
    statuses = []
    runtime.create_node('status_probe').create_subscription(
        msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status', statuses.append, 10)
    stand_in = runtime.create_node('whole_body_stand_in')
    contacts = stand_in.create_publisher(msgs.get('ismpc/msg/FootstepPlan'), 'walk/contacts', 10)
    held = stand_in.create_publisher(msgs.get('ismpc/msg/CoMState'), 'walk/contacts_com', 10)
    runtime.run(until=1.0)
    assert planner.last_output is not None
    t = runtime.now_ns * 1e-9
    soles = {Side.LEFT: (0.06, 0.05, 0.0), Side.RIGHT: (0.0, -0.05, 0.0)}
    # whole_body has the CoM 10 mm ahead of the estimate (the estimate's frame is off)
    held.publish(conversions.com_state_msg(t, 'odom', [0.03, 0.0, 0.26], [0.0, 0.0, 0.0]))
    contacts.publish(conversions.feet_msg(t, 'odom', 2, soles,
                                          {side: (t, float('inf')) for side in soles}))
    runtime.run(until=t + 0.015)
    # planned from whole_body's CoM, in the plan's frame, not from the estimate (0.02)
    assert abs(planner.last_output.com_position[0] - 0.03) < 0.003
    np.testing.assert_allclose(planner.planner.feedback.frame_offset()[0], [-0.01, 0.0],
                               atol=1e-9)
    steps = {s.side: s for s in planner.last_output.footsteps
             if s.touchdown <= planner.last_output.time < s.liftoff}
    for side, (x, y, _) in soles.items():
        assert isinstance(steps[side], PlannedFootstep)
        np.testing.assert_allclose(np.asarray(steps[side].position)[:2], (x, y), atol=1e-9)
    assert 're-planned standing from walk/contacts' in statuses[-1].message
    assert statuses[-1].status == int(PlannerStatus.INACCURATE)
    # whole_body goes on publishing the same feet until the new plan reaches it: re-planned
    # once, not at every message (each would restart the gait)
    count = sum('walk/contacts' in m.message for m in statuses)
    for dt in (0.02, 0.04):
        held.publish(conversions.com_state_msg(t + dt, 'odom', [0.03, 0.0, 0.26], [0.0] * 3))
        contacts.publish(conversions.feet_msg(t + dt, 'odom', 2, soles,
                                              {side: (t + dt, float('inf')) for side in soles}))
        runtime.run(until=t + dt + 0.015)
    runtime.run(until=t + 0.1)
    assert sum('walk/contacts' in m.message for m in statuses) == count
    assert 'walk/contacts' not in statuses[-1].message
