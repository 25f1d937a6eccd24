"""Under rclpy: a cmd_vel publisher that goes silent stops the gait planner's command, and the
`~/reset` services of the gait planner (both transports) and of the whole-body lifecycle
process answer. Skipped without rclpy and the suite's messages (ISMPC_REQUIRE_ROS makes the
test suite refuse to skip them). Every wait is an upper bound, never a timing assertion: the
checks are on the node's own clock readings and on the data."""

import math
import subprocess
import sys

import pytest
from ros_processes import Probe, process_env, rclpy_or_skip

rclpy = rclpy_or_skip()

from fake_planner import FakeConfig, FakePlanner  # noqa: E402

from ismpc_ros.nodes.gait_planner import GaitPlannerNode  # noqa: E402
from ismpc_ros.wire import conversions, msgs  # noqa: E402

pytestmark = [pytest.mark.ros]
TIMEOUT = 0.5  # [s] cmd_vel_timeout (the default)


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _planner_and_teleop(context, handle):
    """A gait_planner (fake planner) on an rclpy node behind `handle`, and a node of ours
    that publishes walk/com_state every 10 ms and cmd_vel every 50 ms while `teleop['on']`."""
    from rclpy.parameter import Parameter
    planner_node = rclpy.create_node('gait_planner', context=context, parameter_overrides=[
        Parameter('max_linear_acceleration', value=0.0),  # the command as it comes
        Parameter('wait_for_ready', value=False)])  # (no whole_body here)
    shell = GaitPlannerNode(handle(planner_node), config_cls=FakeConfig,
                            planner_cls=FakePlanner)
    other = rclpy.create_node('teleop', context=context)
    twist_cls = msgs.rclpy_class('geometry_msgs/msg/Twist')
    state_cls = msgs.rclpy_class('ismpc/msg/CoMState')
    cmd = other.create_publisher(twist_cls, 'cmd_vel', 10)
    state = other.create_publisher(state_cls, 'walk/com_state', 10)
    teleop = {'on': True, 'sent': []}

    def publish_state():
        t = other.get_clock().now().nanoseconds * 1e-9
        msg = state_cls()
        msg.header.stamp.sec, msg.header.stamp.nanosec = conversions.time_parts(t)
        msg.header.frame_id = 'odom'
        msg.position.x, msg.position.z = 0.05, 0.26
        state.publish(msg)

    def publish_cmd():
        if teleop['on']:
            twist = twist_cls()
            twist.linear.x = 0.1
            cmd.publish(twist)
            teleop['sent'].append(other.get_clock().now().nanoseconds * 1e-9)
    other.create_timer(0.01, publish_state)
    other.create_timer(0.05, publish_cmd)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(planner_node)
    executor.add_node(other)
    return shell, planner_node, other, teleop, executor


def _spin(executor, until, bound=4000):
    for _ in range(bound):
        executor.spin_once(timeout_sec=0.02)
        if until():
            return True
    return until()


@pytest.mark.parametrize('transport', ['rosidl', 'cdr'])
@pytest.mark.usefixtures('rclpy_classes')
def test_a_cmd_vel_publisher_that_goes_silent_stops_the_command(context, transport):
    from ismpc_ros.ros.adapter import FastTransportNode
    if transport == 'cdr':  # the nodes' default under rclpy: our classes, rclpy carries CDR
        msgs.select_backend('rosbags')
    handle = FastTransportNode if transport == 'cdr' else (lambda node: node)
    shell, planner_node, other, teleop, executor = _planner_and_teleop(context, handle)
    try:
        steps, refs = shell.planner.steps, shell.planner.references
        assert _spin(executor, lambda: sum(r.vx == 0.1 for r in refs) >= 20)
        teleop['on'] = False
        silent_from = len(steps)
        received = shell.shaper._received  # the node clock's reading of the last cmd_vel
        # an upper bound on the wait (the data decide): zero references after the timeout
        assert _spin(executor, lambda: sum(r.vx == 0.0 for r in refs[silent_from:]) >= 20)
        for (t, _), reference in zip(steps[silent_from:], refs[silent_from:]):
            if t > received + TIMEOUT + 1e-6:
                assert reference.vx == 0.0, t - received
            else:
                assert reference.vx == 0.1, t - received  # not before the timeout
        assert received == pytest.approx(teleop['sent'][-1], abs=0.5)  # (the same clock)
        teleop['on'] = True  # back: the command again
        assert _spin(executor, lambda: refs[-1].vx == 0.1)
    finally:
        if transport == 'cdr':
            msgs.select_backend('rclpy')
        planner_node.destroy_node()
        other.destroy_node()


@pytest.mark.parametrize('transport', ['rosidl', 'cdr'])
@pytest.mark.usefixtures('rclpy_classes')
def test_the_gait_planner_reset_service_answers_and_restarts_the_plan(context, transport):
    from ismpc_ros.ros.adapter import FastTransportNode
    if transport == 'cdr':
        msgs.select_backend('rosbags')
    handle = FastTransportNode if transport == 'cdr' else (lambda node: node)
    shell, planner_node, other, _, executor = _planner_and_teleop(context, handle)
    trigger = msgs.rclpy_service_class('std_srvs/srv/Trigger')
    client = other.create_client(trigger, '/gait_planner/reset')
    try:
        assert _spin(executor, lambda: len(shell.planner.resets) == 1 and
                     len(shell.planner.steps) > 10)
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(trigger.Request())
        assert _spin(executor, future.done)
        assert future.result().success and 'restarts standing' in future.result().message
        assert _spin(executor, lambda: len(shell.planner.resets) == 2)
        assert math.isfinite(shell.planner.resets[1][0])
    finally:
        if transport == 'cdr':
            msgs.select_backend('rclpy')
        planner_node.destroy_node()
        other.destroy_node()


@pytest.mark.slow
@pytest.mark.usefixtures('rclpy_classes')
def test_the_whole_body_lifecycle_process_offers_reset():
    from pathlib import Path

    from ismpc_ros.runs.processes import _executable_dir
    repo = Path(__file__).resolve().parents[2]
    env = process_env()
    process = subprocess.Popen(
        [sys.executable, str(_executable_dir() / 'whole_body'), '--ros-args', '--params-file',
         str(repo / 'config' / 'whole_body.yaml'), '-p', 'autostart:=false'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    probe = Probe(env)
    try:
        trigger = msgs.rclpy_service_class('std_srvs/srv/Trigger')
        client = probe.node.create_client(trigger, '/whole_body/reset')
        response = probe.call(client, trigger.Request(), timeout=60.0)
        assert response.success and 'inactive' in response.message  # configured, not active
        services = dict(probe.node.get_service_names_and_types())
        assert services['/whole_body/reset'] == ['std_srvs/srv/Trigger']
    finally:
        probe.close()
        process.send_signal(2)
        out, _ = process.communicate(timeout=20)
    assert process.returncode == 0, out
    assert 'Traceback' not in out, out
