"""The rclpy adapter's own logic, against a stand-in for the few rclpy calls it makes.

The stand-in follows rclpy's documented behaviour (Jazzy's rclpy/lifecycle/node.py): a
transition callback's return value is the transition's result, and an exception in it becomes
ERROR. It checks our decisions (exit codes, autostart, close) here, without ROS; the real rclpy
is exercised by test_ros_rclpy.py on a Jazzy machine.
"""

import enum
import sys
import types

import pytest

from ismpc_core.errors import IsmpcError
from ismpc_ros import ros_adapter


class _Return(enum.Enum):
    SUCCESS = 'success'
    FAILURE = 'failure'
    ERROR = 'error'


class _Logger:
    def __init__(self, log):
        self._log = log

    def fatal(self, text):
        self._log.append(('fatal', text))


class _Node:
    def __init__(self, name, log):
        self.name, self.log = name, log

    def get_logger(self):
        return _Logger(self.log)

    def destroy_node(self):
        self.log.append(('destroy_node',))


def _fake_rclpy(log: list):
    """rclpy, rclpy.executors and rclpy.lifecycle modules with what the adapter uses."""
    rclpy = types.ModuleType('rclpy')
    rclpy.init = lambda args=None: log.append(('init',))
    rclpy.create_node = lambda name: _Node(name, log)
    rclpy.spin = lambda node: log.append(('spin',))
    rclpy.try_shutdown = lambda: log.append(('try_shutdown',))
    executors = types.ModuleType('rclpy.executors')
    executors.ExternalShutdownException = type('ExternalShutdownException', (Exception,), {})
    lifecycle = types.ModuleType('rclpy.lifecycle')

    class LifecycleNode(_Node):
        def __init__(self, name):
            super().__init__(name, log)

        def _transition(self, callback, name):
            log.append((name,))
            try:
                return callback(None)
            except Exception:  # noqa: BLE001 - as rclpy's __execute_callback does
                return _Return.ERROR

        def trigger_configure(self):
            return self._transition(self.on_configure, 'configure')

        def trigger_activate(self):
            return self._transition(self.on_activate, 'activate')

        def on_activate(self, state):
            return _Return.SUCCESS

        def on_deactivate(self, state):
            return _Return.SUCCESS

    lifecycle.LifecycleNode = LifecycleNode
    lifecycle.TransitionCallbackReturn = _Return
    rclpy.executors, rclpy.lifecycle = executors, lifecycle
    return {'rclpy': rclpy, 'rclpy.executors': executors, 'rclpy.lifecycle': lifecycle}


@pytest.fixture
def log(monkeypatch):
    entries = []
    for name, module in _fake_rclpy(entries).items():
        monkeypatch.setitem(sys.modules, name, module)
    return entries


class _Shell:
    """A node's logic as the whole-body node offers it to the lifecycle wrapper."""

    def __init__(self, node, *, autostart=True, fail=None):
        if fail is not None:
            raise fail
        self.node = node
        self.params = types.SimpleNamespace(autostart=autostart)
        node.log.append(('built',))

    def manual_activation(self):
        self.node.log.append(('manual_activation',))

    def activate(self):
        self.node.log.append(('shell.activate',))

    def deactivate(self):
        self.node.log.append(('shell.deactivate',))

    def close(self):
        self.node.log.append(('close',))


def _names(log):
    return [entry[0] for entry in log]


def test_lifecycle_autostart_configures_activates_then_spins(log):
    assert ros_adapter.run_lifecycle_node(_Shell, 'whole_body', []) == 0
    assert _names(log) == ['init', 'configure', 'built', 'manual_activation', 'activate',
                           'shell.activate', 'spin', 'destroy_node', 'try_shutdown']


def test_lifecycle_without_autostart_waits_for_the_transitions(log):
    assert ros_adapter.run_lifecycle_node(
        lambda node: _Shell(node, autostart=False), 'whole_body', []) == 0
    assert 'activate' not in _names(log) and 'spin' in _names(log)


@pytest.mark.parametrize('error, logged', [(IsmpcError('bad parameter'), True),
                                           (RuntimeError('bug'), False)])
def test_a_failed_configure_exits_1_and_never_activates(log, error, logged):
    code = ros_adapter.run_lifecycle_node(lambda node: _Shell(node, fail=error), 'wb', [])
    assert code == 1
    names = _names(log)
    assert 'activate' not in names and 'spin' not in names
    assert names[-2:] == ['destroy_node', 'try_shutdown']
    assert (('fatal', 'bad parameter') in log) is logged


def test_run_node_closes_the_logic_and_reports_a_refusal(log):
    assert ros_adapter.run_node(_Shell, 'nao_sim_bridge', []) == 0
    assert _names(log) == ['init', 'built', 'spin', 'close', 'destroy_node', 'try_shutdown']
    log.clear()
    code = ros_adapter.run_node(lambda node: _Shell(node, fail=IsmpcError('out of range')),
                                'gait_planner', [])
    assert code == 1
    assert ('fatal', 'out of range') in log and 'close' not in _names(log)
