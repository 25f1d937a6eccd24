"""Shared fixtures of the ROS-layer tests (all run without ROS unless marked otherwise)."""

import os
from pathlib import Path

# Message builders check every field here as rosidl would under rclpy (ismpc_ros.wire.msgs).
os.environ.setdefault('ISMPC_MSG_CHECKS', 'strict')

from fake_planner import FakeConfig, FakePlanner
import pytest

REPO = Path(__file__).resolve().parents[2]
REQUIRE_ROS_ENV = 'ISMPC_REQUIRE_ROS'  # set (by .ci/run): rclpy and the ROS build must be here


def pytest_sessionstart(session):
    """With $ISMPC_REQUIRE_ROS, stop at once unless rclpy and the suite's messages import:
    the rclpy tests would otherwise skip and a broken ROS set-up would pass unseen."""
    if not os.environ.get(REQUIRE_ROS_ENV):
        return
    try:
        import rclpy  # noqa: F401
    except ImportError as exc:
        pytest.exit(f'{REQUIRE_ROS_ENV} is set but rclpy does not import: {exc}', returncode=3)
    from ismpc_ros.wire import ros_env
    if not ros_env.activate():
        pytest.exit(f"{REQUIRE_ROS_ENV} is set but the suite's ROS messages do not import: "
                    'run `ismpc ros-build`', returncode=3)


@pytest.fixture(autouse=True)
def rosbags_backend():
    """The typestore message classes, as the standalone runtime uses them, in every test
    here, also where rclpy and the suite's ROS messages are installed (test_ros_rclpy.py
    selects rclpy's for its own tests)."""
    from ismpc_ros.wire import msgs
    previous = msgs.select_backend('rosbags')
    yield
    msgs.select_backend(previous)


@pytest.fixture
def rclpy_classes():
    """rosidl's message classes instead, for the tests of rclpy's own classes (after
    `rosbags_backend`); skipped where the suite's messages are not built."""
    from ismpc_ros.wire import msgs
    try:
        previous = msgs.select_backend('rclpy')
    except msgs.MessageTypeError as exc:
        pytest.skip(str(exc))
    yield
    msgs.select_backend(previous)


@pytest.fixture
def nao_cycle_samples() -> list:
    """Three LoLA cycles' samples of a standing NaoSim (seed 4)."""
    from ismpc_sim_bridge.physics import NaoSim
    sim = NaoSim(seed=4)
    try:
        return [sim.step_cycle() for _ in range(3)]
    finally:
        sim.close()


@pytest.fixture
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture
def runtime():
    """A fresh standalone runtime (no recording), closed afterwards."""
    from ismpc_ros.runtime import Runtime
    rt = Runtime()
    yield rt
    rt.close()


@pytest.fixture
def fake_planner_classes():
    """(config class, planner class) standing in for ismpc_core.planner."""
    return FakeConfig, FakePlanner
