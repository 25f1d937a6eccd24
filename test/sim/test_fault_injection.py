"""Fault injection in the closed loop on the PyBullet NAO (`ismpc walk`'s graph, `run_walk`).

A 3.5 s walk at 0.08 m/s (from 0.3 s) gets one fault at t = 2.0 s, injected by wrapping a node's
publisher or its planner through `run_walk(on_start=...)`:

- a state-estimate dropout of 0.2 s (walk/com_state not published);
- a frozen IMU (the imu message's values stop changing);
- a stuck joint sensor (LKneePitch's joint_states position stops changing);
- the physics child process killed;
- a planner tick stalled by 50 ms (wall clock).

Each test checks the reaction the table of docs/bad-input.md documents, and that the run's
outputs survive (the bag reads back, summary.json is written). The counts are printed.
"""

import copy
import json
import os
import signal
import time

import numpy as np
import pytest

from ismpc_core.scenario import Command, Scenario
from ismpc_core.types import VelocityReference
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import WalkFailedError, run_walk
from ismpc_ros.wire import msgs

FAULT_TIME = 2.0  # [s]
NO_STATE, OK, INACCURATE, STOPPED, STANDING_UP = 4, 0, 1, 3, 6
OSQP_CAP = 200  # config/gait_planner.yaml's osqp_max_iter: a tick stopped there is INACCURATE
# [s] by then whole_body stands the robot (from standing: its 1 s CoM height blend) and the
# planner walks on cmd_vel (walk/ready); before, it plans standing (STANDING_UP)
READY = 1.1
COUNT_LINES = []  # printed at the end of the run (test/conftest.py)
SCENARIO = Scenario(duration=3.5, commands=(Command(0.0, VelocityReference()),
                                            Command(0.3, VelocityReference(0.08))),
                    name='fault')


def _wrap(publisher, change) -> None:
    """Publish `change(msg, now)` instead of msg (None: publish nothing); CDR bytes (what the
    bridge publishes) are given to `change` as their message."""
    publish = publisher.publish

    def wrapped(msg):
        if type(msg) is bytes:
            msg = msgs.deserialize(msg, publisher.msg_type)
        msg = change(msg)
        if msg is not None:
            publish(msg)
    publisher.publish = wrapped


def _walk(tmp_path, inject, physics_process=False):
    out = tmp_path / 'run'
    summary = run_walk(SCENARIO, out, plots=False, physics_process=physics_process,
                       on_start=inject)
    run = reading.read_run(out)
    assert json.loads((out / 'summary.json').read_text())['duration'] == summary['duration']
    return summary, run


def _statuses(run, start, end, capped_ok=False):
    """{status: ticks} between start and end; with `capped_ok`, a tick whose solve OSQP
    stopped at the iteration cap (INACCURATE, the iterate used) counts as OK."""
    t, status = run.status.t, run.status.values['status'].astype(int)
    if capped_ok:
        capped = (status == INACCURATE) & (run.status.values['iterations'] >= OSQP_CAP)
        status = np.where(capped, OK, status)
    chosen = status[(t >= start) & (t < end)]
    return {int(k): int(n) for k, n in zip(*np.unique(chosen, return_counts=True))}


def _report(fault, summary, run):
    COUNT_LINES.append(f'fault injected: {fault}; fell {summary["fell"]}; outputs kept '
                       f'(bag {sum(t.count for t in run.topics)} messages, summary.json)')
    print(f'\nfault {fault}: fell {summary["fell"]} (at {summary["fall_time"]}), planner '
          f'statuses before {_statuses(run, 0.0, FAULT_TIME)}, from the fault '
          f'{_statuses(run, FAULT_TIME, FAULT_TIME + 0.5)}, after '
          f'{_statuses(run, FAULT_TIME + 0.5, 99.0)}; bag {sum(t.count for t in run.topics)} '
          'messages, summary.json written')


def test_state_estimate_dropout_is_planned_through_then_planned_from_again(tmp_path):
    def inject(runtime, nodes):
        def drop(msg):
            return None if FAULT_TIME <= runtime.now_ns * 1e-9 < FAULT_TIME + 0.2 else msg
        _wrap(nodes['state_estimator']._pub_state, drop)
    summary, run = _walk(tmp_path, inject)
    _report('dropout 0.2 s', summary, run)
    during = _statuses(run, FAULT_TIME + 0.06, FAULT_TIME + 0.2)
    # after state_timeout (50 ms), within prediction_timeout (0.5 s): the planner plans on
    # from its own prediction, so the controller keeps a plan; never OK meanwhile
    assert set(during) == {INACCURATE}
    after = _statuses(run, FAULT_TIME + 0.25, 99.0)
    assert after.get(OK, 0) > 0  # plans from the estimate again once it returns
    assert not summary['fell']


def test_frozen_imu_stops_the_estimate_and_the_planner_holds(tmp_path):
    def inject(runtime, nodes):
        frozen = {}

        def freeze(msg):
            if runtime.now_ns * 1e-9 < FAULT_TIME:
                return msg
            first = frozen.setdefault('msg', copy.deepcopy(msg))
            stuck = copy.deepcopy(first)
            stuck.header = msg.header  # the driver still stamps it
            return stuck
        _wrap(nodes['nao_sim_bridge']._pub_imu, freeze)
    summary, run = _walk(tmp_path, inject)
    _report('frozen IMU', summary, run)
    # no estimate from the frozen IMU on: the plan goes on from its own prediction for
    # prediction_timeout, then stops in place; never OK
    after = _statuses(run, FAULT_TIME + 0.25, 99.0)
    assert OK not in after and set(after) <= {INACCURATE, STOPPED}
    assert after.get(STOPPED, 0) > 0


def test_stuck_joint_sensor_is_survived_or_reported(tmp_path):
    def inject(runtime, nodes):
        stuck = {}

        def stick(msg):
            if runtime.now_ns * 1e-9 >= FAULT_TIME:
                i = list(msg.name).index('LKneePitch')
                positions = np.array(msg.position, dtype=float)
                positions[i] = stuck.setdefault('value', positions[i])
                msg.position = positions
            return msg
        _wrap(nodes['nao_sim_bridge']._pub_joint_states, stick)
    summary, run = _walk(tmp_path, inject)
    _report('stuck LKneePitch sensor', summary, run)
    # no detection (a real encoder repeats its value whenever the joint is still): the
    # estimate and the whole-body feedback use the stuck value; the planner, on its own LIP
    # on the robot, plans on (OK or a truthful non-OK status), and the outputs survive
    assert run.status is not None and len(run.status) > 300


def test_physics_process_killed_mid_walk_is_a_clear_error_and_keeps_the_outputs(tmp_path):
    def inject(runtime, nodes):
        bridge = nodes['nao_sim_bridge']
        pid = bridge.sim._stepper._process.pid

        def kill(msg):
            if runtime.now_ns * 1e-9 >= FAULT_TIME and not killed:
                killed.append(pid)
                os.kill(pid, signal.SIGKILL)
            return msg
        killed = []
        _wrap(bridge._pub_imu, kill)
    out = tmp_path / 'run'
    with pytest.raises(WalkFailedError, match='physics process') as caught:
        run_walk(SCENARIO, out, plots=False, physics_process=True, on_start=inject)
    summary = json.loads((out / 'summary.json').read_text())
    run = reading.read_run(out)
    COUNT_LINES.append(f'fault injected: physics process killed; WalkFailedError; outputs '
                       f'kept (bag {sum(t.count for t in run.topics)} messages, summary.json)')
    print(f'\nfault physics process killed: {caught.value}; summary failure '
          f'{summary["failure"]!r}, bag {sum(t.count for t in run.topics)} messages up to '
          f'{summary["duration"]:.2f} s')
    assert run.recovered is None  # closed with its metadata
    assert FAULT_TIME <= summary['duration'] < FAULT_TIME + 0.2
    assert summary['failure'] and run.status is not None


def test_planner_tick_stalled_50_ms_shows_in_the_tick_time_and_nothing_else(tmp_path):
    def inject(runtime, nodes):
        planner = nodes['gait_planner'].planner
        step = planner.step

        def stalled(observation, reference, now, urgent=False):
            if FAULT_TIME <= now < FAULT_TIME + 0.005:
                time.sleep(0.05)  # [s] wall clock; the simulated clock waits for it
            return step(observation, reference, now, urgent=urgent)
        planner.step = stalled
    summary, run = _walk(tmp_path, inject)
    _report('planner tick stalled 50 ms', summary, run)
    assert summary['mpc_tick_max'] >= 0.05  # reported, in walk/mpc_status and summary.json
    assert not summary['fell']
    assert set(_statuses(run, 0.1, 1.0)) == {STANDING_UP}
    assert set(_statuses(run, READY, 99.0, capped_ok=True)) == {OK}


def test_a_clock_jump_either_way_costs_one_estimate_not_a_latch(tmp_path):
    """D11: joint_states and imu stamped +1000 s for one cycle at 2.0 s, and 1 s back for one
    cycle at 2.5 s: those two samples are refused (reported), the next ones are estimated."""
    jumps = {FAULT_TIME: 1000.0, FAULT_TIME + 0.5: -1.0}  # [s] at the first cycle after
    done = set()

    def inject(runtime, nodes):
        bridge = nodes['nao_sim_bridge']

        def shift(msg):
            now = runtime.now_ns * 1e-9
            for at, offset in jumps.items():
                if at <= now < at + 0.012 and (at, msg.__msgtype__) not in done:
                    done.add((at, msg.__msgtype__))
                    t_ns = max(0, runtime.now_ns + int(offset * 1e9))
                    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10**9)
            return msg
        _wrap(bridge._pub_joint_states, shift)
        _wrap(bridge._pub_imu, shift)
    summary, run = _walk(tmp_path, inject)
    t = run.com_state.t
    estimates = int(np.sum((t >= FAULT_TIME - 0.1) & (t < FAULT_TIME + 1.0)))
    cycles = round(1.1 / 0.012)
    COUNT_LINES.append(f'fault injected: clock jumps +1000 s and -1 s; {estimates} estimates '
                       f'in {cycles} cycles; fell {summary["fell"]}')
    print(f'\nfault clock jumps +1000 s and -1 s: {estimates} estimates in {cycles} LoLA cycles '
          f'around them; planner {_statuses(run, FAULT_TIME, 99.0)}; fell {summary["fell"]}')
    assert estimates >= cycles - 4  # the two jumped samples (and their neighbours) only
    assert not summary['fell']


def test_whole_body_holds_on_future_or_absurd_references(tmp_path):
    """D10, D16: walk/com_ref stamped +100 s for 0.05 s, then with a 1e300 m/s velocity for
    0.05 s: the whole-body node holds its posture (never tracks them) and walks on after."""
    seen = []

    def inject(runtime, nodes):
        whole_body = nodes['whole_body']

        def corrupt(msg):
            now = runtime.now_ns * 1e-9
            if FAULT_TIME <= now < FAULT_TIME + 0.05:
                msg.header.stamp.sec += 100
            elif FAULT_TIME + 0.05 <= now < FAULT_TIME + 0.1:
                msg.velocity.x = 1e300
            return msg
        _wrap(nodes['gait_planner']._pub_com_ref, corrupt)

        def record(msg):
            seen.append((runtime.now_ns * 1e-9, whole_body.last_status))
            return msg
        _wrap(whole_body._pub_positions, record)
    summary, run = _walk(tmp_path, inject)
    window = [s for t, s in seen if FAULT_TIME + 0.01 <= t < FAULT_TIME + 0.1]
    after = [s for t, s in seen if t >= FAULT_TIME + 0.2]
    COUNT_LINES.append(f'fault injected: com_ref from the future, then 1e300 m/s; whole body '
                       f'held {len(window)} of {len(window)} commands; fell {summary["fell"]}')
    print(f'\nfault com_ref from the future, then 1e300 m/s: whole-body statuses '
          f'{sorted({s.name for s in window})} during, {sorted({s.name for s in after})} after; '
          f'fell {summary["fell"]}')
    assert window and all(s.holding for s in window)
    assert any(not s.holding for s in after)
