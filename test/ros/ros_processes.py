"""Helpers of the tests that run the suite as real rclpy processes (test_ros_processes.py,
test_ros_viewer_processes.py, test_ros_launch.py): their environment, bounded waits and the
test's own probe node."""

import itertools
import os
import time

import pytest

from ismpc_ros.runs.processes import run_environment

_DOMAINS = itertools.count(os.getpid())


def rclpy_or_skip():
    """rclpy, with the suite's built messages found (`ros_env.activate()`); otherwise the
    calling test module is skipped (call it at module level, before importing ROS code)."""
    rclpy = pytest.importorskip('rclpy')
    from ismpc_ros.wire import ros_env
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


class Probe:
    """An rclpy node of the test, on the process's domain (`env['ROS_DOMAIN_ID']`), spun by an
    executor of its own; call `close()` at the end. Needs rclpy (see rclpy_or_skip)."""

    def __init__(self, env: dict):
        import rclpy
        from rclpy.qos import DurabilityPolicy, QoSProfile
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('probe', context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def spin_until(self, predicate, timeout: float) -> bool:
        """Spin until predicate() or timeout [s] (a bound, never a timing assertion)."""
        return wait_for(lambda: self.executor.spin_once(timeout_sec=0.02) or predicate(),
                        timeout, poll=0.0)

    def call(self, client, request, timeout: float = 20.0):
        """The service's response to request (asserted to come within timeout [s])."""
        assert client.wait_for_service(timeout_sec=timeout), f'no {client.srv_name} service'
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f'{client.srv_name} did not answer'
        return future.result()

    def close(self):
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
