"""The per-node CPU accounts of a node process (`ros_adapter.CpuAccounts`), without rclpy.

Every assertion is on CPU clocks and counts measured around known work, never on elapsed wall
time against a limit.
"""

import gc
import json
import os
import signal
import threading
import time

import pytest

from ismpc_ros.ros.adapter import WINDOW_SIGNALS, CpuAccounts


def burn(seconds: float) -> None:
    """Spend `seconds` of this thread's CPU."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_each_node_is_charged_its_callbacks_cpu_and_the_rest_is_other():
    accounts = CpuAccounts()
    heavy = accounts.wrap('heavy', lambda: burn(0.03))
    light = accounts.wrap('light', lambda x, y=0: x + y)
    assert light(2, y=3) == 5        # the window opens here (no listen): same result
    for _ in range(3):
        heavy()
    burn(0.02)                       # this thread, outside any callback: 'other'
    accounts.close()
    report = accounts.report()
    nodes = report['nodes']
    assert nodes['heavy']['calls'] == 3 and nodes['light']['calls'] == 1
    assert 0.09 <= nodes['heavy']['cpu_seconds'] <= report['process_cpu_seconds']
    assert nodes['light']['cpu_seconds'] < 0.01
    callbacks = nodes['heavy']['cpu_seconds'] + nodes['light']['cpu_seconds']
    assert report['other_cpu_seconds'] == pytest.approx(report['process_cpu_seconds'] -
                                                        callbacks)
    assert report['other_cpu_seconds'] >= 0.02 * 0.9
    # the executor thread ran the callbacks and the rest: its CPU covers them
    assert report['executor_cpu_seconds'] >= callbacks + 0.02 * 0.9
    assert report['foreign_thread_calls'] == 0 and report['calls_outside_window'] == 0


def test_each_callback_of_a_node_has_its_own_account_within_the_node():
    accounts = CpuAccounts()

    def tick():
        burn(0.02)
    fast = accounts.wrap('node', lambda: None, 'sub topic')
    slow = accounts.wrap('node', tick)  # labelled by its name
    for _ in range(4):
        fast()
    slow()
    accounts.close()
    report = accounts.report()
    own = report['callbacks']['node']
    assert set(own) == {'sub topic', 'tick'}
    assert own['sub topic']['calls'] == 4 and own['tick']['calls'] == 1
    assert own['tick']['cpu_seconds'] >= 0.02 * 0.9
    assert sum(v['cpu_seconds'] for v in own.values()) == pytest.approx(
        report['nodes']['node']['cpu_seconds'])
    assert sum(v['calls'] for v in own.values()) == report['nodes']['node']['calls']


def test_a_callback_that_raises_is_still_charged():
    accounts = CpuAccounts()

    def fail():
        burn(0.01)
        raise RuntimeError('boom')
    wrapped = accounts.wrap('node', fail)
    with pytest.raises(RuntimeError, match='boom'):
        wrapped()
    accounts.close()
    node = accounts.report()['nodes']['node']
    assert node['calls'] == 1 and node['cpu_seconds'] >= 0.009


def test_the_signals_open_and_close_the_window(tmp_path):
    accounts = CpuAccounts()
    previous = signal.getsignal(WINDOW_SIGNALS[0])
    accounts.listen()
    try:
        callback = accounts.wrap('node', lambda: burn(0.005))
        callback()                              # before SIGUSR1: only counted
        assert accounts.report()['process_cpu_seconds'] is None
        os.kill(os.getpid(), WINDOW_SIGNALS[0])
        callback()
        callback()
        os.kill(os.getpid(), WINDOW_SIGNALS[1])
        callback()                              # after SIGUSR2: only counted
        accounts.close()                        # already closed: no change
        accounts.write(tmp_path / 'cpu.json')
    finally:
        accounts.restore()
    assert signal.getsignal(WINDOW_SIGNALS[0]) is previous
    report = json.loads((tmp_path / 'cpu.json').read_text())
    assert report['window'] == 'signals'
    assert report['nodes']['node']['calls'] == 2 and report['calls_outside_window'] == 2
    assert 0.009 <= report['nodes']['node']['cpu_seconds'] <= report['process_cpu_seconds']
    # the thread never waited, and all but microseconds of the window were in callbacks (so
    # a preemption by another process, busy inside a callback, cannot make it idle)
    assert report['idle_fraction'] == pytest.approx(0.0, abs=0.05)


def test_callbacks_on_another_thread_are_counted_apart():
    accounts = CpuAccounts()
    callback = accounts.wrap('node', lambda: burn(0.005))
    callback()                                  # this thread opens the window
    thread = threading.Thread(target=callback)
    thread.start()
    thread.join()
    accounts.close()
    report = accounts.report()
    assert report['foreign_thread_calls'] == 1 and report['nodes']['node']['calls'] == 2
    # the other thread's CPU is in the process's, not in this (the executor's) thread's
    assert report['process_cpu_seconds'] >= report['nodes']['node']['cpu_seconds'] >= 0.009


def test_no_window_no_figures():
    accounts = CpuAccounts()
    accounts.wrap('node', lambda: None)
    accounts.close()                            # never opened
    report = accounts.report()
    assert report['nodes']['node']['calls'] == 0
    assert report['idle_fraction'] is None and report['process_cpu_seconds'] is None


def test_the_collections_in_the_window_are_counted_with_their_cpu():
    accounts = CpuAccounts()
    gc.collect()                     # before the window: not counted
    tick = accounts.wrap('node', gc.collect)
    tick()                           # opens the window, then collects once
    tick()
    accounts.close()
    gc.collect()                     # after it: not counted
    report = accounts.report()
    accounts.restore()
    assert report['gc_collections'] == 2
    assert 0.0 < report['gc_cpu_seconds'] <= report['nodes']['node']['cpu_seconds']
    assert accounts._on_gc not in gc.callbacks   # restore() took the callback out
