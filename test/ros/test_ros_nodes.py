"""The gait_planner and lip_plant nodes in the runtime (fake planner; the real one in walk)."""

import logging
import math

from fake_planner import FakeConfig, FakePlanner
import numpy as np
import pytest

from ismpc_core.lip import LipModel
from ismpc_ros.nodes.gait_planner import GaitPlannerNode
from ismpc_ros.nodes.lip_plant import LipPlantNode
from ismpc_ros.params.declaration import ParameterError
from ismpc_ros.runtime import Parameter
from ismpc_ros.wire import conversions, msgs

PLANNER_TOPICS = ['/walk/com_ref', '/walk/zmp_ref', '/walk/footsteps', '/walk/com_prediction',
                  '/walk/zmp_prediction', '/walk/mpc_status']


def _planner(runtime, **overrides):
    # no whole_body here: walk on cmd_vel at once unless a test waits for walk/ready
    overrides = {'wait_for_ready': False, **overrides}
    node = runtime.create_node('gait_planner', parameter_overrides=overrides)
    return GaitPlannerNode(node, config_cls=FakeConfig, planner_cls=FakePlanner)


def _collect(runtime, topic, type_name):
    received = []
    node = runtime.create_node('probe_' + topic.strip('/').replace('/', '_'))
    node.create_subscription(msgs.get(type_name), topic, received.append, 100)
    return received


def _state_publisher(runtime, stamp_lag=0.0):
    node = runtime.create_node('estimator')
    publisher = node.create_publisher(msgs.get('ismpc/msg/CoMState'), 'walk/com_state', 10)

    def tick():
        t = max(0.0, runtime.now_ns * 1e-9 - stamp_lag)
        publisher.publish(conversions.com_state_msg(t, 'odom', [0.05, 0.0, 0.26], [0, 0, 0]))

    return node, node.create_timer(0.01, tick)


def test_no_state_means_hold_and_a_warning_per_second(runtime, caplog):
    planner = _planner(runtime)
    status = _collect(runtime, '/walk/mpc_status', 'ismpc/msg/MpcStatus')
    refs = _collect(runtime, '/walk/com_ref', 'ismpc/msg/CoMState')
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=3.0)
    assert len(status) == 300 and all(s.status == s.NO_STATE for s in status)
    assert 'no walk/com_state' in status[0].message
    assert refs == [] and planner.planner.steps == []
    # the first second is the normal wait for the estimator's first message (one INFO line),
    # then one warning per second
    warnings = [r for r in caplog.records if 'holding' in r.getMessage()]
    assert len(warnings) == 2 and all(r.levelno == logging.WARNING for r in warnings)


def test_fresh_state_plans_every_tick_and_resets_once(runtime):
    # The estimator is created first, so at equal times its state arrives before the tick.
    _state_publisher(runtime)
    planner = _planner(runtime)
    counts_before = runtime.topic_message_counts()
    runtime.run(until=1.0)
    counts = runtime.topic_message_counts()
    for topic in PLANNER_TOPICS:
        assert counts[topic] - counts_before.get(topic, 0) == 100, topic
    assert len(planner.planner.resets) == 1
    reset_time, reset_position, _ = planner.planner.resets[0]
    assert reset_time == pytest.approx(0.01)
    np.testing.assert_allclose(reset_position, [0.05, 0.0])
    assert planner.planner.steps[-1][0] == pytest.approx(1.0)


def test_a_late_state_is_planned_through_then_a_stop_in_place(runtime):
    _, timer = _state_publisher(runtime)
    planner = _planner(runtime, state_timeout=0.05, prediction_timeout=0.2)
    status = _collect(runtime, '/walk/mpc_status', 'ismpc/msg/MpcStatus')
    runtime.run(until=0.5)
    timer.cancel()  # the estimator stalls: its last estimate is stamped 0.5 s
    runtime.run(until=1.0)
    timer.reset()
    runtime.run(until=1.5)
    codes = [(round(conversions.time_from_msg(s.header.stamp), 2), s.status) for s in status]
    # older than state_timeout: planned from the own prediction (INACCURATE, never OK);
    # older than prediction_timeout: stopping in place (STOPPED); fresh again: OK
    assert {code for t, code in codes if 0.56 <= t <= 0.7} == {1}
    assert {code for t, code in codes if 0.71 <= t <= 1.0} == {3}
    assert all(code == 0 for t, code in codes if t <= 0.55 or t > 1.0)
    assert any(obs is None for _, obs in planner.planner.steps)
    assert len(planner.planner.resets) == 1  # went on, not restarted


def test_stale_state_holds_then_resumes(runtime):
    _, timer = _state_publisher(runtime)
    planner = _planner(runtime, state_timeout=0.05, prediction_timeout=0.0)
    status = _collect(runtime, '/walk/mpc_status', 'ismpc/msg/MpcStatus')
    runtime.run(until=0.5)
    timer.cancel()
    runtime.run(until=1.0)
    timer.reset()
    runtime.run(until=1.5)
    codes = [(round(conversions.time_from_msg(s.header.stamp), 2), s.status) for s in status]
    holding = [t for t, code in codes if code == 4]
    assert holding and min(holding) == pytest.approx(0.56) and max(holding) == 1.0
    assert all(code == 0 for t, code in codes if t <= 0.55 or t > 1.0)
    assert len(planner.planner.resets) == 1  # resumed, not restarted


def test_cmd_vel_reaches_the_planner_and_non_finite_is_ignored(runtime):
    _state_publisher(runtime)
    node = runtime.create_node('teleop')
    publisher = node.create_publisher(msgs.get('geometry_msgs/msg/Twist'), 'cmd_vel', 10)
    # no rate limit (0): the command as it comes, from the first tick (test_ros_command has
    # the rate limit)
    planner = _planner(runtime, max_linear_acceleration=0.0)
    good = msgs.get('geometry_msgs/msg/Twist')()
    good.linear.x = 0.1
    publisher.publish(good)
    runtime.run(until=0.1)
    bad = msgs.get('geometry_msgs/msg/Twist')()
    bad.linear.x = math.nan
    publisher.publish(bad)
    runtime.run(until=0.2)
    assert all(ref.vx == 0.1 for ref in planner.planner.references)


def test_planner_parameters_reject_out_of_range_at_startup_and_live(runtime):
    with pytest.raises(ParameterError, match='state_timeout.*out of range'):
        _planner(runtime, state_timeout=-1.0)
    other = runtime.__class__()  # a fresh graph: the failed node keeps its name
    planner = _planner(other)
    result = planner.node.set_parameters([Parameter('state_timeout', value=20.0)])[0]
    assert not result.successful and 'out of range' in result.reason
    assert planner.params.state_timeout == 0.05
    assert planner.node.set_parameters([Parameter('state_timeout', value=0.2)])[0].successful
    assert planner.params.state_timeout == 0.2
    assert not planner.node.set_parameters(
        [Parameter('planner.sampling_period', value=0.02)])[0].successful  # read-only
    other.close()


def _plant(runtime, **overrides):
    return LipPlantNode(runtime.create_node('lip_plant', parameter_overrides=overrides))


def test_lip_plant_follows_zmp_references_with_the_lip_model(runtime):
    plant = _plant(runtime, initial_x=0.01)
    node = runtime.create_node('planner_stub')
    publisher = node.create_publisher(msgs.get('geometry_msgs/msg/PointStamped'), 'walk/zmp_ref',
                                      10)
    targets = iter(np.linspace(0.0, 0.02, 50))

    def tick():
        publisher.publish(conversions.point_stamped_msg(runtime.now_ns * 1e-9, 'odom',
                                                        [next(targets, 0.02), 0.0]))

    node.create_timer(0.01, tick)
    states = _collect(runtime, '/walk/com_state', 'ismpc/msg/CoMState')
    runtime.run(until=0.5)
    # Replay: the plant steps first at each instant, then the stub's reference arrives.
    model = LipModel(0.26)
    state = np.array([[0.01, 0.0], [0.0, 0.0], [0.01, 0.0]])
    expected = []
    zmp_targets = list(np.linspace(0.0, 0.02, 50))
    velocity = np.zeros(2)
    for k in range(50):
        state = model.integrate(state, velocity, 0.01)
        expected.append(state[0, 0])
        velocity = (np.array([zmp_targets[k], 0.0]) - state[2]) / 0.01
    assert [s.position.x for s in states] == pytest.approx(expected, abs=1e-12)
    assert states[0].position.z == pytest.approx(0.26)
    assert not plant.fallen


def test_lip_plant_push_changes_velocity_by_the_impulse(runtime):
    plant = _plant(runtime, mass=5.0)
    node = runtime.create_node('pusher')
    publisher = node.create_publisher(msgs.get('ismpc/msg/Push'), 'sim/push', 10)
    publisher.publish(conversions.push_msg(0.0, [0.0, 10.0, 0.0], 0.1))
    runtime.run(until=0.1)
    # 10 N on 5 kg for 0.1 s: 0.2 m/s, plus what the (slightly) displaced LIP adds.
    assert plant.state[1, 1] == pytest.approx(0.2, rel=0.05)


def test_lip_plant_detects_a_fall(runtime):
    plant = _plant(runtime, fall_distance=0.1)
    node = runtime.create_node('pusher')
    publisher = node.create_publisher(msgs.get('ismpc/msg/Push'), 'sim/push', 10)
    publisher.publish(conversions.push_msg(0.0, [10.0, 0.0, 0.0], 0.1))
    runtime.run(until=3.0)
    assert plant.fallen and 0.1 < plant.fall_time < 1.0


def test_lip_plant_noise_is_seeded():
    from ismpc_ros.runtime import Runtime

    def measure(seed):
        rt = Runtime()
        _plant(rt, position_noise=0.01, seed=seed)
        states = _collect(rt, '/walk/com_state', 'ismpc/msg/CoMState')
        rt.run(until=0.1)
        rt.close()
        return [s.position.x for s in states]

    assert measure(1) == measure(1) != measure(2)


def test_future_stamp_holds_with_a_truthful_message(runtime):
    # a state stamped 20 ms after the node's clock (a /clock not yet received, another
    # clock) is not a measurement of this tick: NO_STATE, never planned from
    _state_publisher(runtime, stamp_lag=-0.02)
    planner = _planner(runtime)
    status = _collect(runtime, '/walk/mpc_status', 'ismpc/msg/MpcStatus')
    runtime.run(until=0.5)
    assert status and all(s.status == s.NO_STATE for s in status)
    assert 'stamped 0.020 s in the future' in status[-1].message
    assert 'future_stamp_tolerance' in status[-1].message
    assert planner.planner.steps == []


def test_a_state_that_arrives_before_its_clock_waits_and_the_previous_one_is_planned(
        runtime):
    # Under ROS walk/com_state of t + 10 ms may be taken before /clock reaches it: the tick
    # at t plans from the state of t (kept), the early one is used at the next tick.
    node = runtime.create_node('estimator')
    publisher = node.create_publisher(msgs.get('ismpc/msg/CoMState'), 'walk/com_state', 10)

    def tick():
        now = runtime.now_ns * 1e-9
        for t in (now, now + 0.01):   # this instant's state, then the next one's, early
            publisher.publish(conversions.com_state_msg(t, 'odom', [0.05, 0.0, 0.26],
                                                        [0, 0, 0]))
    node.create_timer(0.01, tick)
    planner = _planner(runtime)
    status = _collect(runtime, '/walk/mpc_status', 'ismpc/msg/MpcStatus')
    runtime.run(until=0.3)
    assert status and all(s.status != s.NO_STATE for s in status[1:])
    stamps = [observation.stamp for _, observation in planner.planner.steps]
    ticks = [t for t, _ in planner.planner.steps]
    assert max(abs(s - t) for s, t in zip(stamps, ticks)) < 1e-9   # never the early one


def test_stamp_within_the_tolerance_and_late_stamps_are_planned_with_their_stamp(runtime):
    _state_publisher(runtime, stamp_lag=0.02)
    planner = _planner(runtime)
    runtime.run(until=0.3)
    t, observation = planner.planner.steps[-1]
    assert observation.stamp == pytest.approx(t - 0.02, abs=1e-9)  # the core predicts it
    other = runtime.__class__()
    _state_publisher(other, stamp_lag=-0.0005)
    planner = _planner(other, future_stamp_tolerance=0.001)
    other.run(until=0.3)
    assert len(planner.planner.steps) == 30
    other.close()


def test_lip_plant_measurement_delay_publishes_the_earlier_state_stamped_then(runtime):
    def run(delay):
        rt = runtime.__class__()
        plant = _plant(rt, initial_x=0.01, measurement_delay=delay)
        node = rt.create_node('pusher')
        push = node.create_publisher(msgs.get('ismpc/msg/Push'), 'sim/push', 10)
        push.publish(conversions.push_msg(0.0, [0.0, 2.0, 0.0], 0.05))
        states = _collect(rt, '/walk/com_state', 'ismpc/msg/CoMState')
        truth = _collect(rt, '/sim/ground_truth/com', 'ismpc/msg/CoMState')
        rt.run(until=0.3)
        rt.close()
        assert not plant.fallen
        return ([(s.header.stamp.sec, s.header.stamp.nanosec, s.position.x, s.position.y,
                  s.velocity.y) for s in states],
                [(s.header.stamp.sec, s.header.stamp.nanosec, s.position.x, s.position.y,
                  s.velocity.y) for s in truth])

    undelayed, truth = run(0.0)
    assert undelayed == truth
    delayed, truth_delayed = run(0.02)
    assert truth_delayed == truth  # the plant itself is unchanged
    # at 0.01 and 0.02 s: the state at 0.0 (the start) is due at 0.02 only; then every
    # step publishes the state of two steps before, stamped with its own time
    assert delayed[0] == (0, 0, 0.01, 0.0, 0.0)
    assert delayed[1:] == truth[:-2] and len(delayed) == 29
    odd, _ = run(0.015)  # not a multiple of the step: the newest state at least 15 ms old
    assert odd == delayed


def test_lip_plant_logs_a_planner_with_another_com_height(runtime, caplog):
    _plant(runtime)  # com_height 0.26
    node = runtime.create_node('planner_stub')
    publisher = node.create_publisher(msgs.get('ismpc/msg/CoMState'), 'walk/com_ref', 10)
    height = [0.2605]

    def tick():
        publisher.publish(conversions.com_state_msg(runtime.now_ns * 1e-9, 'odom',
                                                    [0.0, 0.0, height[0]], [0, 0, 0]))

    node.create_timer(0.01, tick)
    with caplog.at_level(logging.ERROR, logger='ismpc'):
        runtime.run(until=1.0)  # within 1 mm: quiet
        assert not [r for r in caplog.records if 'com_height' in r.getMessage()]
        height[0] = 0.25
        runtime.run(until=12.0)
    errors = [r for r in caplog.records if 'com_height' in r.getMessage()]
    assert len(errors) == 2 and all(r.levelno == logging.ERROR for r in errors)  # every 10 s
    assert 'z = 0.25 m' in errors[0].getMessage()
    assert 'com_height = 0.26 m' in errors[0].getMessage()


class _Publisher:
    def __init__(self, count):
        self.count = count

    def get_subscription_count(self):
        return self.count


class _Logger:
    def __init__(self):
        self.lines = []

    def info(self, text, **kwargs):
        self.lines.append(('info', text))

    def warning(self, text, **kwargs):
        self.lines.append(('warning', text))


def test_wall_clock_pacer_waits_for_subscribers_catches_up_and_gives_up_beyond_the_lag():
    from ismpc_ros.nodes import WallClockPacer
    wall = [100.0]
    publisher, log = _Publisher(1), _Logger()
    pacer = WallClockPacer(publisher, 3, log, step=0.002, real_time_factor=1.0,
                           wall=lambda: wall[0], max_burst=12, max_lag=0.1)
    assert pacer.steps() == 0 and not pacer.started        # 1 of 3 subscribers
    publisher.count = 3
    assert pacer.steps() == 1                               # the first step at the start
    wall[0] += 0.002
    assert pacer.steps() == 1                               # on time: one per 2 ms
    wall[0] += 0.0101
    assert pacer.steps() == 5                               # a late tick is made up
    wall[0] += 0.05
    assert pacer.steps() == 12                              # at most max_burst at once
    wall[0] += 0.002
    assert pacer.steps() == 12 and pacer.steps() == 2       # then the rest
    wall[0] += 0.5                                          # far behind: given up
    assert pacer.steps() == 1 and log.lines[-1][0] == 'warning'
    wall[0] += 0.002
    assert pacer.steps() == 1
    wall[0] -= 10.0                                         # the wall clock jumped back
    assert pacer.steps() == 1
    wall[0] += 0.002
    assert pacer.steps() == 1


@pytest.mark.parametrize('packs', [True, False])
def test_the_planner_publishes_packed_bytes_or_messages_with_the_same_content(
        runtime, monkeypatch, packs):
    """On the runtime's messages the planner publishes the CDR bytes it packs; where it cannot
    pack them (`msgs.packs_cdr` false: rclpy's classes, a big-endian host) message objects.
    Subscribers get the same messages either way."""
    monkeypatch.setattr(msgs, 'packs_cdr', lambda: packs)
    _state_publisher(runtime)
    planner = _planner(runtime)
    published = []
    for attribute in ('_pub_com_ref', '_pub_footsteps', '_pub_com_prediction', '_pub_status'):
        publisher = getattr(planner, attribute)
        original = publisher.publish
        monkeypatch.setattr(publisher, 'publish',
                            lambda msg, _original=original: (published.append(type(msg)),
                                                             _original(msg))[1])
    refs = _collect(runtime, '/walk/com_ref', 'ismpc/msg/CoMState')
    paths = _collect(runtime, '/walk/com_prediction', 'nav_msgs/msg/Path')
    runtime.run(until=0.3)
    assert published and all((kind is bytes) == packs for kind in published)
    output = planner.last_output
    assert refs[-1].position.x == output.com_position[0]
    assert bytes(msgs.serialize(paths[-1])) == bytes(msgs.serialize(
        conversions.prediction_msgs(output, 'odom', planner.params.prediction_stride)[0]))
