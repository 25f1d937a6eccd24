"""Helpers of the tests that run the suite as real rclpy processes (test_ros_processes.py,
test_ros_launch.py): their environment and bounded waits."""

import itertools
import os
import time

import pytest

from ismpc_ros.ros_walk import run_environment

_DOMAINS = itertools.count(os.getpid())


def rclpy_or_skip():
    """rclpy, with the suite's built messages found (`ros_env.activate()`); otherwise the
    calling test module is skipped (call it at module level, before importing ROS code)."""
    rclpy = pytest.importorskip('rclpy')
    from ismpc_ros import ros_env
    if not ros_env.activate():
        pytest.skip("the suite's ROS messages are not built (run `ismpc ros-build`)",
                    allow_module_level=True)
    return rclpy


def process_env(run_id: str = '', **extra) -> dict:
    """A run environment on a ROS domain of its own (1..200, a new one per call in this
    pytest process; from the pid, so that parallel pytest processes differ too)."""
    return run_environment(next(_DOMAINS) % 200 + 1, run_id, **extra)


def wait_for(predicate, timeout: float, poll: float = 0.05) -> bool:
    """Poll until predicate() or timeout [s] (an upper bound, never a timing assertion)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll)
    return predicate()
