"""The launch files under the real launch: what `ros2 launch ismpc <file>` does.

`launch`, `launch_ros` and `ros2launch` are on no registry: these tests run where they import
(a sourced Jazzy, or their jazzy sources on PYTHONPATH, /work/shared/ROS_PIP.md) and the suite
is built (`ismpc ros-build`, or colcon + source); they are skipped elsewhere, where
test_ros_launch_structure.py checks the same files with stand-ins. Each launch runs through
`ros2launch.api.launch_a_launch_file` (the code path of `ros2 launch`) in a session of its own,
on a ROS domain of its own with localhost-only discovery; every wait is bounded (never a
timing assertion).
"""

import os
from pathlib import Path
import signal
import stat
import subprocess
import sys

import pytest

pytest.importorskip('launch.actions')  # not the repository's launch/ folder
pytest.importorskip('launch_ros')
pytest.importorskip('ros2launch')
from ros_processes import process_env, rclpy_or_skip, wait_for

rclpy = rclpy_or_skip()

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from ismpc_ros.runs.processes import leftover_processes  # noqa: E402

REPO = Path(__file__).resolve().parents[2]

# `ros2 launch ismpc FILE ARGS...`, as ros2launch runs it (a terminal's Ctrl-C reaches it)
_DRIVER = """
import os, signal, sys
from ament_index_python.packages import get_package_share_directory
from ros2launch.api import launch_a_launch_file
signal.signal(signal.SIGINT, signal.default_int_handler)
path = os.path.join(get_package_share_directory('ismpc'), 'launch', sys.argv[1])
sys.exit(launch_a_launch_file(launch_file_path=path, launch_file_arguments=sys.argv[2:]))
"""
STRAIGHT = str(REPO / 'config' / 'scenarios' / 'straight.yaml')


def _share_launch_dir() -> Path:
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('ismpc')) / 'launch'


@pytest.fixture(autouse=True)
def _installed():
    try:
        launch_dir = _share_launch_dir()
    except Exception:  # noqa: BLE001 (PackageNotFoundError and the like)
        pytest.skip('the ismpc package is not installed on AMENT_PREFIX_PATH')
    if not (launch_dir / 'sim.launch.py').is_file():
        pytest.skip(f'no sim.launch.py in {launch_dir}')


def _launch(file_name: str, *arguments: str, env: dict, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', _DRIVER, file_name, *arguments], env=env,
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)


def _no_ros2_path(tmp_path: Path) -> str:
    empty = tmp_path / 'bin_without_ros2'
    empty.mkdir()
    return str(empty)


def _script(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


class _ComProbe:
    """Follows walk/com_state on the launch's domain."""

    def __init__(self, env: dict, namespace: str):
        from ismpc.msg import CoMState
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('launch_probe', context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.x = []
        topic = f'/{namespace}/walk/com_state' if namespace else '/walk/com_state'
        self.node.create_subscription(CoMState, topic,
                                      lambda m: self.x.append(m.position.x), 10)

    def spin(self):
        self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.mark.parametrize('file_name, arguments, message', [
    ('sim.launch.py', ['plant:=gazebo'], "Valid options are: ['pybullet', 'lip']"),
    ('sim.launch.py', ['scenario:=no_such_scenario.yaml'], 'cannot read scenario file'),
    ('sim.launch.py', ['plant:=lip', 'record:=true'], 'no `ros2` on PATH'),
    ('suite.launch.py', ['use_sim_time:=maybe'], 'use_sim_time:=maybe is not a boolean'),
    ('robot.launch.py', [], 'nao_lola_client package'),
])
def test_nonsense_stops_the_launch_before_any_node(tmp_path, file_name, arguments, message):
    if file_name == 'robot.launch.py':
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
        try:
            get_package_prefix('nao_lola_client')
            pytest.skip('nao_lola_client is installed here')
        except PackageNotFoundError:
            pass
    env = process_env(f'launch-refusal-{os.getpid()}', PATH=_no_ros2_path(tmp_path))
    process = _launch(file_name, *arguments, env=env, cwd=tmp_path)
    out, _ = process.communicate(timeout=120)
    assert process.returncode == 1, out
    assert message in out, out
    assert 'process started' not in out, out


def test_lip_walks_and_every_node_exits_0_on_ctrl_c(tmp_path):
    run_id = f'launch-lip-{os.getpid()}'
    env = process_env(run_id)
    process = _launch('sim.launch.py', 'plant:=lip', 'namespace:=launch_test',
                      f'scenario:={STRAIGHT}', env=env, cwd=tmp_path)
    probe = _ComProbe(env, 'launch_test')
    try:
        # straight.yaml: 0.08 m/s from t = 1 s; 5 cm forward means the loop walks
        def walked():
            probe.spin()
            return bool(probe.x) and probe.x[-1] > 0.05 or process.poll() is not None
        assert wait_for(walked, timeout=180.0, poll=0.0)
        assert process.poll() is None, process.communicate(timeout=10)[0]
    finally:
        probe.close()
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGINT)  # Ctrl-C: the terminal signals the group
        out, _ = process.communicate(timeout=60)
    assert process.returncode == 0, out
    for node in ('lip_plant', 'gait_planner', 'walk_visualizer', 'scenario_player'):
        assert f'[{node}-' in out and 'process has died' not in out, out
    assert out.count('process has finished cleanly') == 4, out
    assert 'Traceback' not in out, out
    assert wait_for(lambda: not leftover_processes(run_id), timeout=10.0)


def test_sigint_to_the_launch_alone_ends_the_robot_sim_with_exit_0_and_no_child(tmp_path):
    # launch forwards nothing on a SIGINT of its own (a terminal signals the whole group);
    # it escalates to SIGTERM after 5 s: every node and the bridge's physics child must end
    run_id = f'launch-pybullet-{os.getpid()}'
    env = process_env(run_id)
    process = _launch('sim.launch.py', env=env, cwd=tmp_path)
    probe = _ComProbe(env, '')
    try:
        def estimating():
            probe.spin()
            return len(probe.x) > 50 or process.poll() is not None
        assert wait_for(estimating, timeout=180.0, poll=0.0)
        assert process.poll() is None, process.communicate(timeout=10)[0]
    finally:
        probe.close()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=60)
    assert process.returncode == 0, out
    # nao_sim_bridge, state_estimator, gait_planner, whole_body, walk_visualizer, robot_state
    assert out.count('process has finished cleanly') == 6, out
    assert 'process has died' not in out and 'Traceback' not in out, out
    assert wait_for(lambda: not leftover_processes(run_id), timeout=10.0), \
        leftover_processes(run_id)


def test_a_recorder_that_dies_stops_the_launch_with_exit_1(tmp_path):
    # a rosbag2 that passes the launch's check (its `bag record --help` offers mcap), then dies
    _script(tmp_path / 'bin' / 'ros2', '#!/bin/sh\n[ "$3" = "--help" ] && '
            'echo "--storage {mcap,sqlite3}" && exit 0\n'
            'echo "recorder: cannot open storage" >&2\nsleep 2\nexit 3\n')
    env = process_env(f'launch-recorder-{os.getpid()}',
               PATH=f'{tmp_path / "bin"}{os.pathsep}{os.environ.get("PATH", "")}')
    process = _launch('sim.launch.py', 'plant:=lip', 'record:=true', 'bag:=bag', env=env,
                      cwd=tmp_path)
    out, _ = process.communicate(timeout=120)
    assert process.returncode == 1, out
    assert 'the recorder (`ros2 bag record`) exited with code 3: bag bag' in out, out
    # lip_plant, gait_planner, walk_visualizer
    assert out.count('process has finished cleanly') == 3, out
    assert 'Traceback' not in out, out
