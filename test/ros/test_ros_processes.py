"""The suite under real rclpy, each node its own OS process, through its public interface.

Skipped where rclpy or the suite's ROS messages are missing (`pip install -e '.[ros]' &&
ismpc ros-build` makes them; .ci/run does). Every process runs under a ROS domain of its own
with localhost-only discovery, and every wait is bounded: these tests never hang a CI run.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
from ros_processes import Probe, process_env, rclpy_or_skip, wait_for

rclpy = rclpy_or_skip()

pytestmark = [pytest.mark.ros, pytest.mark.slow]

from ismpc_ros.runs.processes import _executable_dir, leftover_processes  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


def _node_command(name: str, *ros_args: str) -> list[str]:
    return [sys.executable, str(_executable_dir() / name), '--ros-args', *ros_args]


def _config(name: str) -> str:
    return str(REPO / 'config' / name)


def _stop(process: subprocess.Popen, sig=signal.SIGINT, timeout: float = 20.0) -> str:
    process.send_signal(sig)
    out, _ = process.communicate(timeout=timeout)
    return out


@pytest.mark.parametrize('node', ['gait_planner', 'state_estimator', 'whole_body',
                                  'lip_plant', 'scenario_player', 'nao_sim_bridge'])
def test_a_bad_parameter_stops_the_node_with_exit_1_and_a_fatal_line(node):
    bad = {'gait_planner': 'state_timeout:=-1.0', 'state_estimator': 'input_timeout:=0.0',
           'whole_body': 'stiffness:=2.0', 'lip_plant': 'mass:=-1.0',
           'scenario_player': f'scenario:={REPO}/config/scenarios/no_such_file.yaml',
           'nao_sim_bridge': 'real_time_factor:=0.0'}[node]
    result = subprocess.run(_node_command(node, '-p', bad), env=process_env(), capture_output=True,
                            text=True, timeout=60)
    output = result.stdout + result.stderr
    assert result.returncode == 1, output
    assert '[FATAL]' in output and 'Traceback' not in output, output


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('node, args', [
    ('gait_planner', ['--params-file', _config('gait_planner.yaml')]),
    ('state_estimator', ['--params-file', _config('state_estimator.yaml')]),
    ('whole_body', ['--params-file', _config('whole_body.yaml')]),
    ('scenario_player', ['-p', f'scenario:={REPO}/config/scenarios/straight.yaml']),
    ('nao_sim_bridge', ['--params-file', _config('nao_sim_bridge.yaml'), '-p',
                        'publish_clock:=true']),
])
def test_sigint_and_sigterm_end_a_node_with_exit_0_no_traceback_and_no_child_left(
        node, args, sig):
    run_id = f'test-{node}-{int(sig)}-{os.getpid()}'
    env = process_env(run_id)
    process = subprocess.Popen(_node_command(node, *args), env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    probe = Probe(env)
    try:
        # up and spinning: its parameter services answer
        assert wait_for(lambda: f'/{node}' in probe.node.get_fully_qualified_node_names(),
                         60.0), 'the node never appeared'
        if node == 'nao_sim_bridge':  # its physics child is up once it publishes
            assert wait_for(lambda: probe.node.count_publishers('/clock') > 0, 30.0)
        out = _stop(process, sig)
    finally:
        probe.close()
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, out
    assert 'Traceback' not in out and 'context is invalid' not in out, out
    assert wait_for(lambda: not leftover_processes(run_id), 10.0), 'a child process was left'


def test_set_parameters_refuses_out_of_range_values_and_read_only_ones():
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, SetParameters
    env = process_env()
    process = subprocess.Popen(_node_command('gait_planner', '--params-file',
                                             _config('gait_planner.yaml')),
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    probe = Probe(env)
    try:
        client = probe.node.create_client(SetParameters, '/gait_planner/set_parameters')

        def set_double(name, value):
            request = SetParameters.Request()
            request.parameters = [Parameter(name=name, value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=value))]
            return probe.call(client, request).results[0]
        assert not set_double('state_timeout', 50.0).successful     # above its 10 s maximum
        assert set_double('state_timeout', 0.1).successful
        assert not set_double('planner.com_height', 0.3).successful  # read-only: shapes the QP
        describe = probe.node.create_client(DescribeParameters,
                                            '/gait_planner/describe_parameters')
        request = DescribeParameters.Request(names=['state_timeout'])
        descriptor = probe.call(describe, request).descriptors[0]
        assert descriptor.floating_point_range[0].to_value == pytest.approx(10.0)
    finally:
        probe.close()
        out = _stop(process)
    assert process.returncode == 0, out


def test_whole_body_lifecycle_transitions():
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    env = process_env()
    process = subprocess.Popen(_node_command('whole_body', '--params-file',
                                             _config('whole_body.yaml'), '-p',
                                             'autostart:=false'),
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    probe = Probe(env)
    try:
        get_state = probe.node.create_client(GetState, '/whole_body/get_state')
        change = probe.node.create_client(ChangeState, '/whole_body/change_state')

        def state():
            return probe.call(get_state, GetState.Request()).current_state.label

        def transition(transition_id):
            request = ChangeState.Request()
            request.transition.id = transition_id
            return probe.call(change, request).success
        assert state() == 'inactive'          # configured at start, not activated
        assert transition(Transition.TRANSITION_ACTIVATE) and state() == 'active'
        assert transition(Transition.TRANSITION_DEACTIVATE) and state() == 'inactive'
        assert transition(Transition.TRANSITION_ACTIVATE) and state() == 'active'
    finally:
        probe.close()
        out = _stop(process)
    assert process.returncode == 0, out
    assert 'Traceback' not in out, out


def _walk(tmp_path: Path, scenario: Path, *extra: str, timeout: float = 240.0):
    command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware', 'rclpy',
               '--scenario', str(scenario), '--out', str(tmp_path / 'run'), '--no-plots',
               *extra]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                          env=process_env(), cwd=REPO)


def _summary(tmp_path: Path) -> dict:
    import json
    return json.loads((tmp_path / 'run' / 'summary.json').read_text())


def _scenario(tmp_path: Path, duration: float, vx: float) -> Path:
    path = tmp_path / 'scenario.yaml'
    path.write_text(f'duration: {duration}\ncommands:\n  - {{t: 0.0, vx: 0.0}}\n'
                    f'  - {{t: 1.0, vx: {vx}}}\n', encoding='utf-8')
    return path


def test_the_lip_loop_walks_a_scenario_under_rclpy(tmp_path):
    result = _walk(tmp_path, REPO / 'config' / 'scenarios' / 'walk_and_stop.yaml',
                   '--plant', 'lip')
    assert result.returncode == 0, result.stdout + result.stderr
    summary = _summary(tmp_path)
    assert not summary['fell'] and summary['duration'] >= 10.0 - 0.05
    assert summary['exit_codes'] and set(summary['exit_codes'].values()) == {0}
    assert summary['leftover_processes'] == 0
    counts = summary['mpc_status_counts']
    assert counts.get('0', 0) > 0.9 * sum(counts.values())      # planned, OK
    assert summary['displacement'] > 0.2                          # walked, then stopped


# the nodes of each node process of the robot's walk, per layout (the recorder keeps no
# per-node accounts)
ROBOT_NODES = {'processes': {name: {name} for name in ('state_estimator', 'gait_planner',
                                                        'whole_body', 'scenario_player',
                                                        'nao_sim_bridge')},
               'composed': {'suite': {'state_estimator', 'gait_planner', 'whole_body',
                                      'scenario_player'},
                            'nao_sim_bridge': {'nao_sim_bridge'}}}


@pytest.mark.parametrize('layout', ['processes', 'composed'])
def test_the_robot_walks_8_seconds_under_rclpy(tmp_path, layout):
    result = _walk(tmp_path, _scenario(tmp_path, 8.0, 0.08), '--layout', layout)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = _summary(tmp_path)
    assert not summary['fell'], summary
    assert summary['displacement'] > 0.2
    assert set(summary['exit_codes'].values()) == {0}, summary['exit_codes']
    assert summary['leftover_processes'] == 0
    topics = summary['topics']
    assert topics['/walk/mpc_status']['count'] > 300 and topics['/joint_states']['count'] > 300
    check_cpu_split(summary, ROBOT_NODES[layout])


def test_a_limp_robot_commanded_from_the_start_stands_up_then_walks_under_rclpy(tmp_path):
    # the real driver's start (limp, LoLA's accelerometer sign) and a teleop that sends
    # 0.08 m/s from the first instant: the planner plans standing (STANDING_UP) until
    # whole_body says the robot stands (walk/ready), then walks
    import numpy as np

    from ismpc_ros.bags import reading
    scenario = tmp_path / 'limp_from_zero.yaml'
    scenario.write_text('duration: 7.0\ncommands:\n  - {t: 0.0, vx: 0.08}\n'
                        'bridge: {startup: limp, accelerometer: lola}\n', encoding='utf-8')
    result = _walk(tmp_path, scenario)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = _summary(tmp_path)
    assert not summary['fell'], summary
    assert set(summary['exit_codes'].values()) == {0}, summary['exit_codes']
    bag = tmp_path / 'run' / 'bag'
    ready = _messages(bag, '/walk/ready')
    # latched: the recorder got whole_body's first false although it may have started later
    assert [m.data for _, m in ready] == [False, True]
    t_ready = ready[1][0]
    assert t_ready >= 2.0  # the ramp from limp (1 s), then the height blend (1 s)
    run = reading.read_run(bag)
    t, status = run.status.t, run.status.values['status'].astype(int)
    before = status[(t < t_ready) & (status != 4)]  # (NO_STATE: no estimate yet)
    assert before.size > 50 and set(before.tolist()) == {6}
    standing = [m for _, m in _messages(bag, '/walk/mpc_status') if m.status == 6]
    assert 'does not stand the robot (walk/ready false' in standing[0].message  # says why
    assert 6 not in status[t > t_ready + 0.1].tolist()
    torso = run.true_yaw.values['position']
    still = torso[run.true_yaw.t <= t_ready, 0]
    assert np.abs(still - still[0]).max() < 0.02  # cmd_vel before readiness: not walked on
    assert torso[-1, 0] - still[-1] > 0.2  # then walked (0.08 m/s, ~4.5 s)


def _messages(bag: Path, topic: str) -> list:
    """(bag time [s], message) of one topic."""
    from rosbags.highlevel import AnyReader

    from ismpc_ros.wire import msgs
    out = []
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, stamp, raw in reader.messages(connections=connections):
            out.append((stamp * 1e-9, reader.deserialize(raw, connection.msgtype)))
    return out


def check_cpu_split(summary: dict, expected: dict) -> None:
    """summary.json's CPU split (docs/outputs.md): every node of every node process charged,
    the nodes' sum within the process's CPU, the idle fractions fractions."""
    duration = summary['duration']
    split = summary['node_cpu_per_sim_second']
    assert set(split) == set(expected)
    for process, nodes in expected.items():
        accounts = split[process]
        on_sim_time = nodes - {'nao_sim_bridge'}  # the bridge is on the wall clock
        assert set(accounts) == nodes | {'other'} | ({'/clock'} if on_sim_time else set())
        assert all(accounts[name] > 0.0 for name in nodes), accounts
        callbacks = sum(v for k, v in accounts.items() if k != 'other')
        assert accounts['other'] >= 0.0, accounts   # callbacks <= the process's window CPU
        # ... and within what the process used in its whole life (wait4) and in the loop
        assert callbacks <= summary['cpu_seconds'][process] / duration
        assert callbacks <= summary['loop_cpu_per_sim_second'][process] * 1.05, (process,
                                                                                  summary)
        assert 0.0 <= summary['executor_idle_fraction'][process] <= 1.0
    assert 0.0 <= summary['idle_fraction'] <= 1.0
    assert 0.0 <= summary['machine_idle_fraction'] <= 1.0
    assert summary['cpu_cores'] == os.cpu_count()
    text = (REPO / 'docs' / 'outputs.md').read_text(encoding='utf-8')
    undocumented = [key for key in summary if f'`{key}`' not in text]
    assert not undocumented


def test_sigint_to_the_ros_walk_keeps_the_bag_and_leaves_no_process(tmp_path):
    from ismpc_ros.bags import reading
    command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware', 'rclpy',
               '--plant', 'lip', '--scenario', str(_scenario(tmp_path, 60.0, 0.05)),
               '--out', str(tmp_path / 'run'), '--no-plots']
    process = subprocess.Popen(command, env=process_env(), cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        for line in process.stdout:   # bounded: the scenario lasts 60 s
            lines.append(line)
            if 't =   4.' in line or 't =   6.' in line:
                break
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    output = ''.join(lines) + out
    assert process.returncode == 130, output
    assert 'Traceback' not in output, output
    summary = _summary(tmp_path)
    assert summary['interrupted'] and summary['leftover_processes'] == 0
    assert set(summary['exit_codes'].values()) <= {0}, summary['exit_codes']
    run = reading.read_run(tmp_path / 'run' / 'bag')
    assert run.status is not None and len(run.status.t) > 100


def test_no_process_outlives_an_rclpy_walk_killed_with_sigkill(tmp_path):
    """A walk killed with SIGKILL cannot stop its processes: each has a parent-death signal
    (SIGTERM), so the nodes end and the recorder closes the bag."""
    from signal_phases import CASE_ENV, _alive
    marker = f'{CASE_ENV}=sigkill-{os.getpid()}'
    command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware', 'rclpy',
               '--plant', 'lip', '--scenario', str(_scenario(tmp_path, 60.0, 0.05)),
               '--out', str(tmp_path / 'run'), '--no-plots']
    env = {**process_env(), CASE_ENV: marker.split('=', 1)[1]}
    process = subprocess.Popen(command, env=env, cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    try:
        for line in process.stdout:   # bounded: the scenario lasts 60 s
            if 't = ' in line:  # the loop runs (the first line, before a loaded LIP can fall)
                break
        assert len(_alive(marker)) > 2, 'the walk did not start its processes'
        process.kill()
        process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert wait_for(lambda: not _alive(marker), 60.0), _alive(marker)
    assert (tmp_path / 'run' / 'bag' / 'metadata.yaml').is_file()  # the recorder closed it


def test_a_node_process_that_dies_is_a_failure_of_the_walk_exit_3(tmp_path):
    """A node process that dies by itself mid-walk is no bad input (it answered 2): exit 3,
    the process and its log named, the bag closed and summary.json kept."""
    from signal_phases import CASE_ENV, _alive
    marker = f'{CASE_ENV}=dies-{os.getpid()}'
    command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware', 'rclpy',
               '--plant', 'lip', '--scenario', str(_scenario(tmp_path, 60.0, 0.05)),
               '--out', str(tmp_path / 'run'), '--no-plots']
    env = {**process_env(), CASE_ENV: marker.split('=', 1)[1]}
    process = subprocess.Popen(command, env=env, cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        for line in process.stdout:   # bounded: the scenario lasts 60 s
            if 't = ' in line:  # the loop runs (the first line, before a loaded LIP can fall)
                break
        planner = [pid for pid in _alive(marker)
                   if b'gait_planner' in Path(f'/proc/{pid}/cmdline').read_bytes()]
        assert len(planner) == 1, planner
        os.kill(planner[0], signal.SIGKILL)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 3, err
    assert 'gait_planner exited with code -9' in err and 'gait_planner.log' in err, err
    assert 'summary.json were kept' in err and 'Traceback' not in err, err
    assert (tmp_path / 'run' / 'bag' / 'metadata.yaml').is_file()
    assert _summary(tmp_path)['failure'].startswith('gait_planner exited')


def test_the_walk_takes_a_domain_no_one_else_is_on(monkeypatch):
    """The domain a walk took from its pid held another engineer's `ros2 launch` of the suite:
    its /clock (165 s) ended the walk at once. A picked domain must be empty; a given one may
    hold watchers, not a clock nor the suite's nodes."""
    from rosgraph_msgs.msg import Clock

    from ismpc_ros.runs import processes
    env = process_env()
    taken = int(env['ROS_DOMAIN_ID']) % 100 + 1  # (the walk picks in 1..100)
    env['ROS_DOMAIN_ID'] = str(taken)
    probe = Probe(env)  # a node of someone else's on the domain
    # discovery on a loaded machine can take more than the walk's 1 s (the start-up then
    # sees a foreign /clock before the plant starts, and refuses): here it must not decide
    monkeypatch.setattr(processes, '_PROBE_SECONDS', 5.0)
    try:
        monkeypatch.setattr(processes, '_domain_id', lambda: taken)
        domain, context, monitor = processes._open_domain(rclpy, None, 'lip')
        monitor.close()
        rclpy.try_shutdown(context=context)
        assert domain != taken
        domain, context, monitor = processes._open_domain(rclpy, taken, 'lip')  # a watcher
        monitor.close()
        rclpy.try_shutdown(context=context)
        assert domain == taken
        probe.node.create_publisher(Clock, '/clock', 10)
        with pytest.raises(processes.RosWalkError, match='a /clock publisher'):
            processes._open_domain(rclpy, taken, 'lip')
    finally:
        probe.close()


def test_a_clock_that_discovery_showed_late_stops_the_start_up_as_bad_input(tmp_path,
                                                                             monkeypatch):
    """Where discovery is slower than the walk's look at its domain, a foreign /clock seen
    before the plant starts refuses the walk (exit 2, the domain named), never a walk on
    another run's clock."""
    from rosgraph_msgs.msg import Clock

    from ismpc_ros.runs import processes
    env = process_env()
    probe = Probe(env)
    probe.node.create_publisher(Clock, '/clock', 10)
    monkeypatch.setattr(processes._Monitor, 'others', lambda self, *args: '')  # missed it
    try:
        with pytest.raises(processes.RosWalkError, match='a /clock publisher') as raised:
            processes.run_walk_rclpy(_scenario(tmp_path, 5.0, 0.0), tmp_path / 'run',
                                     plant='lip', plots=False,
                                     domain_id=int(env['ROS_DOMAIN_ID']))
    finally:
        probe.close()
    assert not isinstance(raised.value, processes.RosWalkFailedError)  # exit 2, not 3
    assert f"ROS domain {env['ROS_DOMAIN_ID']}" in str(raised.value)
    assert (tmp_path / 'run' / 'logs' / 'lip_plant.log').exists() is False  # never started


SIGNAL_SCENARIO = 'duration: 3.0\ncommands: [{t: 0.0, vx: 0.05}]\n'


def _signal_cases(tmp_path: Path, cases: list) -> list[dict]:
    """test/ros/signal_phases.py's results of `ismpc walk --middleware rclpy --plant lip`
    signalled in the given phases, run in a session of its own (a signal to the group there
    reaches the walk and its processes, and nothing of this test)."""
    import json
    scenario = tmp_path / 'walk.yaml'
    scenario.write_text(SIGNAL_SCENARIO)
    done = subprocess.run([sys.executable, str(Path(__file__).parent / 'signal_phases.py'),
                           str(tmp_path), str(scenario), json.dumps(cases), 'rclpy'],
                          capture_output=True, text=True, env=process_env(), cwd=tmp_path,
                          timeout=120 * len(cases), start_new_session=True)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def _check_interrupted(result: dict) -> dict:
    """What every signalled walk leaves: the exit code of its first signal, the bag closed
    with its metadata, summary.json saying interrupted, one line naming the bag, no lock and
    no process of the walk left; its summary."""
    (phase, name, count, *group), number = result['case'], int(getattr(signal,
                                                                      result['case'][1]))
    case = f'{name} x{count}{" to the group" if group else ""} in {phase}: {result}'
    assert result['code'] == 128 + number, case
    assert result['bag'] == ['bag.mcap', 'metadata.yaml'], case
    summary = result['summary']
    assert summary is not None and summary['interrupted'] and summary['signal'] == number, case
    err = result['stderr'].strip()
    assert len(err.splitlines()) == 1 and f'interrupted by {name}' in err, case
    assert '/bag is closed' in err and 'Traceback' not in err, case
    assert not result['lock'], case
    assert result['alive'] == [] and summary['leftover_processes'] == 0, case
    if not group and not (phase == 'startup' and count > 1):  # (a second signal: no wait)
        # every process was stopped by the walk, once it could take the signal
        assert set(summary['exit_codes'].values()) <= {0}, case
    return summary


def test_a_signal_in_every_phase_of_the_rclpy_walk_keeps_the_bag_and_the_summary(tmp_path):
    """Issue 27, finding 2 on the rclpy route: a signal after the loop (while the bag was
    read, the plots drawn) raised through the summary, one before the run directory or while
    the nodes started left no bag; a node stopped in its start-up died with a traceback."""
    phases = [('checks', 'SIGHUP'), ('startup', 'SIGTERM'), ('loop', 'SIGHUP'),
              ('close', 'SIGTERM'), ('summary', 'SIGHUP'), ('plots', 'SIGTERM'),
              ('write', 'SIGINT')]
    for result in _signal_cases(tmp_path, [[phase, name, 1] for phase, name in phases]):
        summary = _check_interrupted(result)
        phase, case = result['case'][0], str(result)
        assert 'metrics' not in summary, case  # one signal: the metrics were computed
        if phase in ('checks', 'startup'):  # no process ran the loop
            assert summary['duration'] == 0.0 and summary['loop_seconds'] == 0.0, case
        elif phase == 'loop':
            assert 0.0 < summary['duration'] < 3.0, case
        else:  # the loop ran to its end (on a loaded machine the LIP can fall first)
            assert summary['duration'] >= 3.0 - 0.05 or summary['fell'], case
        # the plots are drawn when the signal came as they started, skipped when before (a
        # LIP that fell at once on a loaded machine may leave too little to plot)
        drawn = result['plots'] == ['time_series.png', 'top_view.png']
        if phase == 'plots':
            assert drawn or 'nothing to plot' in summary['plot_error'], case
        else:
            assert not result['plots'], case


def test_a_second_signal_to_the_rclpy_walk_finishes_the_close_then_exits(tmp_path):
    """Issue 27, finding 10: after a second signal, no summary and no line saying where the
    bag is. The close is finished (every process stopped, the bag closed), the metrics are
    skipped; in the start-up the processes are stopped without waiting for them to be ready."""
    cases = [['startup', 'SIGHUP', 2], ['loop', 'SIGTERM', 2], ['close', 'SIGINT', 2],
             ['summary', 'SIGHUP', 2]]
    for result in _signal_cases(tmp_path, cases):
        summary = _check_interrupted(result)
        assert summary['metrics'].startswith('skipped after a second signal'), result
        assert 'a second signal' in result['stderr'], result


def test_a_signal_to_the_rclpy_walks_process_group_reaches_every_process(tmp_path):
    """A terminal's ^C or hang-up reaches the walk and every node process at once: the nodes
    stopping by themselves are no failure of the walk; the recorder killed in its start-up
    leaves no bag, so the walk writes an empty one."""
    cases = [['startup', 'SIGHUP', 1, 'group'], ['loop', 'SIGINT', 1, 'group']]
    for result in _signal_cases(tmp_path, cases):
        summary = _check_interrupted(result)
        assert summary['failure'] is None, result


def test_scenario_player_on_the_wall_clock_counts_from_its_start(tmp_path):
    # use_sim_time false: scenario times count from the player's start, not from the epoch
    # (where every command but the last would be long past)
    from geometry_msgs.msg import Twist
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text('duration: 60.0\ncommands:\n  - {t: 0.0, vx: 0.0}\n'
                        '  - {t: 3.0, vx: 0.05}\n  - {t: 50.0, vx: 0.0}\n', encoding='utf-8')
    env = process_env()
    process = subprocess.Popen(_node_command('scenario_player', '-p', f'scenario:={scenario}',
                                             '-p', 'use_sim_time:=false'),
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    probe = Probe(env)
    seen = []
    try:
        probe.node.create_subscription(Twist, '/cmd_vel', lambda m: seen.append(m.linear.x),
                                       10)
        deadline = time.monotonic() + 30.0   # an upper bound: stop once 0.05 came after 0
        while time.monotonic() < deadline and not (0.05 in seen and 0.0 in seen):
            probe.executor.spin_once(timeout_sec=0.05)
    finally:
        probe.close()
        out = _stop(process)
    assert 0.0 in seen and 0.05 in seen, seen
    assert seen.index(0.0) < seen.index(0.05)                # in the scenario's order
    assert process.returncode == 0, out


EXECUTABLES = ['gait_planner', 'lip_plant', 'nao_sim_bridge', 'robot_state', 'scenario_player',
               'state_estimator', 'walk_visualizer', 'whole_body']


@pytest.mark.parametrize('node', EXECUTABLES)
def test_every_node_executable_says_what_it_is_with_help_and_does_not_start(node):
    result = subprocess.run([sys.executable, str(_executable_dir() / node), '--help'],
                            env=process_env(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    assert out.startswith(f'usage: ros2 run ismpc {node} [--ros-args')
    assert f'`{node}` node' in out and 'Its own parameters:' in out
    assert '(default ' in out  # its parameters with their defaults
    assert '[INFO]' not in out + result.stderr  # nothing started
    if node == 'whole_body':
        assert 'a lifecycle node' in out


def _output_is_clean(out: str) -> None:
    for bad in ('Traceback', 'KeyboardInterrupt', 'terminate called', 'context is invalid'):
        assert bad not in out, out


def test_a_second_sigint_during_the_shutdown_is_ignored():
    # a terminal's Ctrl-C reaches every process of `ros2 launch`'s group, and launch passes
    # one on too: two SIGINTs in a row (the second used to raise KeyboardInterrupt in rclpy's
    # C++ teardown: "terminate called ... pybind11::error_already_set", exit -6)
    run_id = f'test-double-sigint-{os.getpid()}'
    env = process_env(run_id)
    process = subprocess.Popen(_node_command('gait_planner', '--params-file',
                                             _config('gait_planner.yaml')),
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    probe = Probe(env)
    try:
        assert wait_for(lambda: '/gait_planner' in probe.node.get_fully_qualified_node_names(),
                        60.0), 'the node never appeared'
        for _ in range(3):
            process.send_signal(signal.SIGINT)
            time.sleep(0.02)
        out, _ = process.communicate(timeout=20.0)
    finally:
        probe.close()
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, out
    _output_is_clean(out)


@pytest.mark.parametrize('delay', [0.3, 1.5])
def test_a_sigint_while_the_node_starts_ends_it_with_exit_0(delay):
    # during the imports (pinocchio, PyBullet: seconds) or while the nodes are made
    process = subprocess.Popen(_node_command('state_estimator', '--params-file',
                                             _config('state_estimator.yaml')),
                               env=process_env(), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=30.0)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, out
    _output_is_clean(out)
