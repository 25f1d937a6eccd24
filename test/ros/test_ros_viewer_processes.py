"""walk_visualizer and robot_state as rclpy processes of their own, over DDS.

Skipped where rclpy or the suite's ROS messages are missing. The node executables are taken
from the installed `lib/ismpc` when it has them, else from this checkout's `scripts/`.
"""

import contextlib
import math
from pathlib import Path
import signal
import subprocess
import sys

import pytest
from ros_processes import Probe, process_env, rclpy_or_skip, wait_for

rclpy = rclpy_or_skip()

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]


def _command(name: str, *ros_args: str) -> list[str]:
    from ismpc_ros.runs.processes import RosWalkError, _executable_dir
    try:
        executable = _executable_dir() / name
    except RosWalkError:
        executable = None
    if executable is None or not executable.is_file():
        executable = REPO / 'scripts' / name
    return [sys.executable, str(executable), '--ros-args', *ros_args]


@contextlib.contextmanager
def _running(name: str):
    """(process, probe) of the node `name` with its config file, up; stopped with SIGINT
    at the end, which must exit 0 without a traceback."""
    env = process_env()
    process = subprocess.Popen(_command(name, '--params-file', str(REPO / 'config' /
                                                                  f'{name}.yaml')),
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    probe = Probe(env)
    try:
        assert wait_for(lambda: f'/{name}' in probe.node.get_fully_qualified_node_names(),
                        60.0), 'the node never appeared'
        yield process, probe
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=20)
    finally:
        probe.close()
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0 and 'Traceback' not in out, out


def test_robot_state_latches_the_description_and_publishes_every_link():
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage

    from ismpc_ros.nodes.urdf_tree import UrdfTree
    from ismpc_sim_bridge.model import LOLA_JOINT_NAMES, urdf_path
    with _running('robot_state') as (_, probe):
        # subscribed after the node published it: transient local brings it anyway
        descriptions, transforms = [], []
        probe.node.create_subscription(String, '/robot_description', descriptions.append,
                                       probe.latched)
        probe.node.create_subscription(TFMessage, '/tf', transforms.append, 10)
        publisher = probe.node.create_publisher(JointState, 'joint_states', 10)

        def publish():
            msg = JointState()
            msg.header.stamp = probe.node.get_clock().now().to_msg()
            msg.name = list(LOLA_JOINT_NAMES)
            msg.position = [0.1] * len(LOLA_JOINT_NAMES)
            publisher.publish(msg)
        probe.node.create_timer(0.012, publish)
        assert probe.spin_until(lambda: descriptions and len(transforms) >= 5, 30.0)
    assert descriptions[0].data == Path(urdf_path()).read_text(encoding='utf-8')
    children = {t.child_frame_id for t in transforms[-1].transforms}
    assert children | {'base_link'} == set(UrdfTree.from_text(descriptions[0].data).links)


def test_walk_visualizer_publishes_finite_markers_of_a_plan():
    from geometry_msgs.msg import Pose
    from ismpc.msg import Footstep, FootstepPlan
    from visualization_msgs.msg import MarkerArray
    with _running('walk_visualizer') as (_, probe):
        arrays = []
        probe.node.create_subscription(MarkerArray, 'walk/markers', arrays.append, 10)
        publisher = probe.node.create_publisher(FootstepPlan, 'walk/footsteps', 10)

        def publish():
            plan = FootstepPlan()
            plan.header.frame_id = 'odom'
            plan.phase = FootstepPlan.LEFT_STANCE
            for side, y, x in ((Footstep.LEFT, 0.05, 0.0), (Footstep.RIGHT, -0.05, math.nan)):
                step = Footstep(side=side, pose=Pose())
                step.pose.position.x, step.pose.position.y = x, y
                step.pose.orientation.w = 1.0
                plan.steps.append(step)
            publisher.publish(plan)
        probe.node.create_timer(0.01, publish)
        assert probe.spin_until(lambda: any(len(a.markers) > 1 for a in arrays), 30.0)
    drawn = [m for a in arrays for m in a.markers]
    assert {m.ns for m in drawn} >= {'footsteps', 'footstep_numbers', 'support_polygon'}
    for m in drawn:  # the NaN step is dropped, never published
        p = m.pose.position
        assert all(math.isfinite(v) for v in (p.x, p.y, p.z)), m
