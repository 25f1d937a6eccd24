"""After a fall, and back, on the PyBullet NAO without a restart (the standalone runtime, the
graph of `ismpc walk`, recorded; seed 0).

The robot walks at 0.08 m/s and a 60 N push for 0.1 s at 2 s throws it over (the simulator says
so at 2.16 s). `ismpc walk` ends a walk at a fall; here the graph runs on, as a launch does:

- the fall is detected by the nodes themselves (the IMU's tilt beyond fall_tilt) at once: the
  planner's status is FALLEN from then on and it publishes no reference, the whole-body node
  commands fall_stiffness (0);
- each cause is logged at most once a second (before: whole_body warned about two causes in
  turn every cycle, 88 lines a second here, and the planner's reference diverged);
- nothing non-finite is on any recorded topic (walk/mpc_status's cost and stability residual
  are NaN by definition on ticks that computed none, ismpc/MpcStatus);
- then sim/reset puts the robot back on its feet with the state_estimator, whole_body and
  gait_planner `~/reset` services called at the same time: whole_body ramps its stiffness
  from the one reported (the bridge's reset restores it: no ramp) and blends the CoM height
  over 1 s, the planner plans standing meanwhile (STANDING_UP: walk/ready is false from the
  fall until whole_body stands the robot again), then the robot walks on at 0.08 m/s, no new
  fall, every tick OK (without the estimator's reset its estimate stayed 9 cm and 5 cm off
  and the plan drifted sideways from the robot, 40-70 mm: walk/mpc_status INACCURATE).
"""

import dataclasses
import logging
import math
import re

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from ismpc_core.scenario import parse_scenario
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import build_suite
from ismpc_ros.runtime import Runtime
from ismpc_ros.wire import msgs

FALLEN = 5
INACCURATE = 1
OSQP_CAP = 200  # config/gait_planner.yaml's osqp_max_iter: a tick stopped there is INACCURATE
RESET_AT = 4.0  # [s]
END = 9.0  # [s] (standing up again takes 1 s after the reset)
NOT_COMPUTED = {('ismpc/msg/MpcStatus', 'cost'), ('ismpc/msg/MpcStatus', 'stability_residual'),
                ('ismpc/msg/MpcStatus', 'com_divergence'),
                ('ismpc/msg/MpcStatus', 'support_divergence')}


def _non_finite(obj, path=()):
    """The field paths of `obj` (a message) that hold a NaN or an infinity."""
    if isinstance(obj, float):
        return [path] if not math.isfinite(obj) else []
    if isinstance(obj, np.ndarray):
        return [path] if obj.dtype.kind == 'f' and not np.isfinite(obj).all() else []
    if isinstance(obj, (list, tuple)):
        return [p for i, item in enumerate(obj) for p in _non_finite(item, path + (i,))]
    if dataclasses.is_dataclass(obj):
        return [p for f in dataclasses.fields(obj) if not f.name.startswith('__')
                for p in _non_finite(getattr(obj, f.name), path + (f.name,))]
    return []


def test_the_finiteness_check_finds_what_it_looks_for():
    from ismpc_ros.wire import conversions
    msgs.prefer_backend('rosbags')
    status = conversions.hold_status_msg(1.0, 'odom', 'x')
    assert sorted(_non_finite(status)) == [('com_divergence',), ('cost',), ('stability_residual',),
                                           ('support_divergence',)]
    path = conversions.path_msg(0.0, 'odom', [0.0, 0.01], [[0.0, 0.0], [math.inf, 0.0]])
    assert _non_finite(path) == [('poses', 1, 'pose', 'position', 'x')]


@pytest.fixture(scope='module')
def fall_and_back(tmp_path_factory):
    """The run: (bridge fall time, log records [(t, node, level, message)], bag dir, run)."""
    out = tmp_path_factory.mktemp('fall') / 'bag'
    scenario = parse_scenario({
        'duration': END, 'commands': [{'t': 0.0}, {'t': 0.5, 'vx': 0.08}],
        'pushes': [{'t': 2.0, 'force': [0.0, 60.0, 0.0], 'duration': 0.1}]}, 'fall')
    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            parts = re.match(r'\[(\w+)\] \[([\d.]+)\] \[(\w+)\]: (.*)', record.getMessage(),
                             flags=re.S)
            if parts:
                records.append((float(parts[2]), parts[3], parts[1], parts[4]))
    handler = Keep(level=logging.INFO)
    logger = logging.getLogger('ismpc')
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    runtime = Runtime(seed=0, record=out)
    bridge = build_suite(runtime, 'pybullet', scenario, physics_process=False)['nao_sim_bridge']
    try:
        operator = runtime.create_node('operator')
        sim_reset = operator.create_publisher(msgs.get('std_msgs/msg/Empty'), 'sim/reset', 1)
        trigger = msgs.service('std_srvs/srv/Trigger')
        clients = [operator.create_client(trigger, f'/{name}/reset')
                   for name in ('state_estimator', 'whole_body', 'gait_planner')]
        runtime.run(until=RESET_AT)
        fall_time = bridge.fall_time
        sim_reset.publish(msgs.get('std_msgs/msg/Empty')())  # at the next cycle
        responses = [client.call(trigger.Request()) for client in clients]
        runtime.run(until=END)
        fell_again = bridge.fall_time
    finally:
        runtime.close()
        bridge.close()
        logger.removeHandler(handler)
        logger.setLevel(level)
    assert all(r.success for r in responses)
    return fall_time, fell_again, records, out, reading.read_run(out)


def test_the_push_throws_the_robot_over(fall_and_back):
    fall_time, _, _, _, _ = fall_and_back
    assert fall_time is not None and 2.0 < fall_time < 2.5


def test_each_cause_is_logged_at_most_once_a_second_after_the_fall(fall_and_back):
    fall_time, _, records, _, _ = fall_and_back
    after = [r for r in records if fall_time < r[0] < RESET_AT]
    last = {}
    for t, node, level, message in after:
        cause = (node, level, re.sub(r'-?\d+(\.\d+)?', '#', message))  # numbers vary
        assert cause not in last or t - last[cause] >= 1.0 - 1e-9, (cause, t)
        last[cause] = t
    # and few in all (88 lines a second before)
    assert len(after) <= 2 * (RESET_AT - fall_time) * 3
    print(f'\n{len(after)} log lines from the fall at {fall_time:.2f} s to {RESET_AT} s')


def test_the_fall_is_reported_and_the_stiffness_lowered(fall_and_back):
    fall_time, _, records, bag, run = fall_and_back
    said = [(t, node) for t, node, level, m in records if level == 'ERROR' and 'has fallen' in m]
    assert [node for _, node in said] == ['whole_body', 'gait_planner']  # once each
    assert all(abs(t - fall_time) <= 0.05 for t, _ in said)
    t, status = run.status.t, run.status.values['status'].astype(int)
    window = (t > fall_time + 0.05) & (t < RESET_AT)
    assert window.sum() > 150 and np.all(status[window] == FALLEN)
    # no reference built on the fallen robot
    refs = run.com_ref.t
    assert not np.any((refs > fall_time + 0.05) & (refs < RESET_AT))
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == '/effectors/joint_stiffnesses']
        stiffness = [(ts * 1e-9, float(np.max(reader.deserialize(raw, c.msgtype).stiffnesses)))
                     for c, ts, raw in reader.messages(connections=connections)]
    after = [s for ts, s in stiffness if fall_time + 0.05 < ts < RESET_AT]
    assert len(after) > 100 and max(after) == 0.0  # fall_stiffness (the default, 0)


def test_nothing_non_finite_on_any_recorded_topic(fall_and_back):
    _, _, _, bag, _ = fall_and_back
    bad, counted = {}, 0
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        for connection, _, raw in reader.messages():
            counted += 1
            message = reader.deserialize(raw, connection.msgtype)
            for path in _non_finite(message):
                if (connection.msgtype, path[0]) in NOT_COMPUTED:
                    continue
                bad.setdefault(connection.topic, path)
    assert counted > 10000 and not bad, bad  # (every message of the 8 s)


def test_after_sim_reset_and_the_resets_the_robot_stands_up_and_walks_on(fall_and_back):
    fall_time, fell_again, records, bag, run = fall_and_back
    assert fell_again is None  # (the bridge's fall time is cleared by its reset)
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == '/walk/ready']
        ready = [(ts * 1e-9, reader.deserialize(raw, c.msgtype).data)
                 for c, ts, raw in reader.messages(connections=connections)]
    # standing at the start, not after the fall, standing again after the reset
    assert [r for _, r in ready] == [False, True, False, True]
    assert abs(ready[2][0] - fall_time) <= 0.05
    t_ready = ready[3][0]
    # the CoM height blend (1 s) from the first joint state after the reset (the stiffness
    # the bridge reports after its reset is the full one: no ramp); 5.016 s measured
    assert RESET_AT + 1.0 <= t_ready <= RESET_AT + 1.2
    t, status = run.status.t, run.status.values['status'].astype(int)
    capped = (status == INACCURATE) & (run.status.values['iterations'] >= OSQP_CAP)
    assert set(status[(t > RESET_AT + 0.5) & (t < t_ready)].tolist()) == {6}  # STANDING_UP
    assert np.all(status[(t > t_ready + 0.05) & ~capped] == 0)  # walking, OK (or at the cap)
    xy, tt = run.true_yaw.values['position'][:, :2], run.true_yaw.t
    still = xy[(tt > RESET_AT + 0.5) & (tt <= t_ready)]
    assert float(np.hypot(*(still[-1] - still[0]))) < 0.02  # not walked while standing up
    start, end = np.searchsorted(tt, t_ready + 1.0), len(tt) - 1
    walked = xy[end] - xy[start]
    assert 0.2 <= float(np.hypot(*walked)) <= 0.4  # 0.08 m/s for 3 s
    planned = [r for r in records if r[1] == 'gait_planner' and 'planning anew' in r[3]]
    assert len(planned) == 1 and RESET_AT < planned[0][0] < RESET_AT + 0.5
