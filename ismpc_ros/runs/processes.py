"""`ismpc walk --middleware rclpy`: the walk's graph as real ROS 2 processes over Fast DDS.

The same nodes as the standalone walk (`runs.standalone`), each one the node executable that
`ros2 run ismpc <node>` starts (`<prefix>/lib/ismpc/<node>`, built by `ismpc ros-build` or a
colcon workspace), with the shipped parameter files as `--params-file`:

* layout `processes` (default): one OS process per node, as `sim.launch.py` starts them;
* layout `composed`: the plant in its own process, the suite's nodes in one (`ismpc suite`,
  one executor, as a component container holds them).

The clock is the wall clock: the plant (nao_sim_bridge or lip_plant, `use_sim_time` false,
`publish_clock` true) paces itself to real time and publishes `/clock`; every other node runs
on sim time. The bag is recorded by `ismpc_ros.ros.recorder`, a process that subscribes to
every topic but /clock and writes the serialized bytes (rosbag2 is not pip-installable).

Order: the recorder and the suite start first; once the monitor (an rclpy node in this process)
sees every node and their subscriptions in the graph, the plant starts, and with it sim time.
The run ends at the scenario's duration in sim time, when the plant reports a fall (its log
line), when a process dies, or on SIGINT/SIGTERM (the summary then says `interrupted`). Then
the plant, the suite and last the recorder get SIGINT (SIGTERM, then SIGKILL, if one does not
exit in time); a process of the run still alive after that (found by the run's id in its
environment: the bridge's physics child included) is killed and reported.

Isolation: every run gets its own `ROS_DOMAIN_ID` (unless given) and localhost-only
discovery (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`), so parallel runs and tests do not see
each other. Each process's output goes to `DIR/logs/<process>.log`; the parameter files of the
run (the scenario's planner overrides, the LIP plant's model from the planner file) to
`DIR/params/`.
"""

import json
import os
from pathlib import Path
import re
import resource
import signal
import subprocess
import sys
import threading
import time
import uuid

import yaml

from ismpc_core.errors import IsmpcError
from ismpc_ros.bags import reading
from ismpc_ros.ros.adapter import CPU_REPORT_ENV, WINDOW_SIGNALS
from ismpc_ros.ros.recorder import NODE_NAME as RECORDER_NODE
from ismpc_ros.runs.limits import check_memory
from ismpc_ros.runs.standalone import (
    BAG,
    LOGS,
    PARAMS,
    PLOTS,
    SUMMARY,
    WALK_OUTPUTS,
    open_run_dir,
)
from ismpc_ros.suite import description
from ismpc_ros.wire import ros_env

LAYOUTS = ('processes', 'composed')
# the plant's sample topic (its rate per wall second is the plant's real-time rate)
PLANT_OUTPUT = {'pybullet': ('/joint_states', 'sensor_msgs/msg/JointState'),
                'lip': ('/walk/com_state', 'ismpc/msg/CoMState')}
NOMINAL_PLANT_RATE = {'pybullet': 1.0 / 0.012, 'lip': 100.0}  # [Hz] LoLA cycle, LIP period
RUN_ID_ENV = 'ISMPC_RUN_ID'
_STATUS_NAMES = {0: 'OK', 1: 'INACCURATE', 2: 'FALLBACK', 3: 'STOPPED', 4: 'NO_STATE',
                 5: 'FALLEN', 6: 'STANDING_UP'}
_FALL_LINE = re.compile(r'fell at t = ([-+0-9.eE]+) s')
_STOP_TIMEOUT = 10.0  # [s] per process and signal before escalating


class RosWalkError(IsmpcError):
    """The ROS walk cannot start or a process failed (names the process and its log)."""


class _Process:
    """A child process of the run, its log file and its resource usage once reaped."""

    def __init__(self, name: str, command: list[str], env: dict, log_dir: Path):
        self.name = name
        self.command = command
        self.log_path = log_dir / f'{name}.log'
        # a node process (`ros_adapter.run_nodes`, all but the recorder) leaves its CPU
        # accounts there, over the window that `WINDOW_SIGNALS` open and close
        self.accounts = name != 'recorder'
        self.cpu_report_path = log_dir / f'{name}.cpu.json'
        self._log = open(self.log_path, 'w', encoding='utf-8')  # noqa: SIM115 (closed in reap)
        if self.accounts:
            env = {**env, CPU_REPORT_ENV: str(self.cpu_report_path)}
        self.popen = subprocess.Popen(command, env=env, stdout=self._log,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.returncode = None
        self.cpu_seconds = None

    def poll(self) -> int | None:
        """The exit code once the process has exited (reaped with its resource usage)."""
        if self.returncode is None:
            pid, status, usage = os.wait4(self.popen.pid, os.WNOHANG)
            if pid:
                self._reaped(status, usage)
        return self.returncode

    def _reaped(self, status, usage) -> None:
        self.returncode = os.waitstatus_to_exitcode(status)
        self.popen.returncode = self.returncode
        self.cpu_seconds = usage.ru_utime + usage.ru_stime
        self._log.close()

    def signal_accounts(self, number: int) -> None:
        """Send a node process one of `WINDOW_SIGNALS`: only once its report file exists
        (`run_nodes` writes it when it listens for them: to a process that does not, such as an
        older install's, SIGUSR1 would be fatal), not to the recorder nor after it exited."""
        if self.accounts and self.cpu_report_path.is_file() and self.poll() is None:
            try:
                self.popen.send_signal(number)
            except ProcessLookupError:
                pass

    def stop(self) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, each after `_STOP_TIMEOUT`; returns the code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.poll() is not None:
                break
            try:
                self.popen.send_signal(sig)
            except ProcessLookupError:
                pass
            deadline = time.monotonic() + _STOP_TIMEOUT
            while self.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
        if self.returncode is None:
            _, status, usage = os.wait4(self.popen.pid, 0)
            self._reaped(status, usage)
        return self.returncode

    def log_tail(self, lines: int = 12) -> str:
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])


def _executable_dir() -> Path:
    """`<prefix>/lib/ismpc`, where `ros2 run ismpc` finds the node executables."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        directory = Path(get_package_prefix('ismpc')) / 'lib' / 'ismpc'
    except PackageNotFoundError as exc:
        raise RosWalkError('the ismpc package is not installed for ROS: run `ismpc ros-build` '
                           '(or source a workspace where it is built)') from exc
    if not (directory / 'gait_planner').is_file():
        raise RosWalkError(f'{directory} has no node executables: run `ismpc ros-build` again')
    return directory


def _write_params(path: Path, node: str, values: dict) -> Path:
    """A ros__parameters file for one node (dotted names nested, as rcl reads them)."""
    nested: dict = {}
    for name, value in values.items():
        parts = name.split('.')
        level = nested
        for part in parts[:-1]:
            level = level.setdefault(part, {})
        level[parts[-1]] = list(value) if isinstance(value, tuple) else value
    path.write_text(yaml.safe_dump({f'/**/{node}': {'ros__parameters': nested}},
                                   sort_keys=False), encoding='utf-8')
    return path


def run_environment(domain_id: int, run_id: str = '', **extra) -> dict:
    """The environment of a run's processes: the ROS build (`ros_env.child_environment`), a
    domain of their own with localhost-only discovery, unbuffered uncoloured logs, and the
    run's id (`leftover_processes` finds them by it)."""
    env = ros_env.child_environment()
    env.update({'ROS_DOMAIN_ID': str(int(domain_id)),
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'PYTHONUNBUFFERED': '1',
                'RCUTILS_COLORIZED_OUTPUT': '0', **extra})
    if run_id:
        env[RUN_ID_ENV] = run_id
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy in favour of the range
    return env


def _domain_id() -> int:
    """A domain of its own for this run: 1..100 from the process id (0 is the default's)."""
    return 1 + os.getpid() % 100


def _open_run_dir(out_dir: Path, overwrite: bool):
    """The locked run directory with its logs/ and params/ (`runs.directory`)."""
    run_dir = open_run_dir(out_dir, overwrite, (*WALK_OUTPUTS, LOGS, PARAMS))
    try:
        for output in (LOGS, PARAMS):
            run_dir.will_write(output).mkdir()
    except OSError as exc:
        run_dir.discard()
        raise RosWalkError(f'{out_dir}: cannot create its logs/ and params/: '
                           f'{exc.strerror}') from exc
    return run_dir


def leftover_processes(run_id: str) -> list[int]:
    """Pids of live processes whose environment carries this run's id."""
    marker = f'{RUN_ID_ENV}={run_id}'.encode()
    found = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / 'environ').read_bytes()
            state = (entry / 'stat').read_text().rsplit(')', 1)[1].split()[0]
        except OSError:
            continue
        if marker in environ.split(b'\0') and state != 'Z':
            found.append(int(entry.name))
    return found


def _clock_ticks(stat: str) -> int:
    """utime + stime + cutime + cstime of a /proc/<pid>/stat line, in clock ticks (a process's
    own CPU and that of its children it has reaped, as wait4 reports it)."""
    fields = stat.rsplit(')', 1)[1].split()
    return sum(int(fields[i]) for i in (11, 12, 13, 14))


def _machine_ticks() -> tuple[int, int]:
    """(idle, total) clock ticks of all cores since boot (/proc/stat; iowait counts as idle)."""
    with open('/proc/stat', encoding='ascii') as stat:
        values = [int(v) for v in stat.readline().split()[1:9]]  # user .. steal
    return values[3] + values[4], sum(values)


class _CpuSample:
    """The CPU so far of each process of the run, by the child of the walk it belongs to (a
    descendant, such as the bridge's physics process, counts for its ancestor), of the walk's
    own process, and of the whole machine, at one instant."""

    def __init__(self, run_id: str, children: list[_Process], sim_time: float):
        self.sim_time = sim_time  # [s]
        self.wall = time.perf_counter()
        self.machine = _machine_ticks()
        self.own = _own_cpu()
        names = {c.popen.pid: c.name for c in children if c.returncode is None}
        parent, ticks = {}, {}
        for pid in leftover_processes(run_id):
            try:
                stat = Path(f'/proc/{pid}/stat').read_text()
            except OSError:
                continue
            parent[pid] = int(stat.rsplit(')', 1)[1].split()[1])
            ticks[pid] = _clock_ticks(stat)
        self.by_child = dict.fromkeys(names.values(), 0.0)  # in the run's order
        scale = 1.0 / os.sysconf('SC_CLK_TCK')
        for pid, count in ticks.items():
            ancestor = pid
            while ancestor not in names and ancestor in parent:
                ancestor = parent[ancestor]
            name = names.get(ancestor)
            if name is not None:
                self.by_child[name] += count * scale


def loop_cpu(start: _CpuSample, end: _CpuSample, cores: int) -> dict:
    """The CPU of the run's processes between two samples, and how much of the machine was free.

    `cpu_seconds`: per child of the walk (and `walk`, this process), CPU seconds between the
    samples; `sim_seconds`: the simulated time between them.

    `idle_fraction` = 1 - (the run's CPU, the walk's own included) / (cores x wall): the
    share of the machine that the run left free; `machine_idle_fraction` is /proc/stat's idle
    share of all cores over the same wall time, other users' processes included.
    """
    wall = end.wall - start.wall
    by_child = {name: cpu - start.by_child.get(name, 0.0) for name, cpu in end.by_child.items()}
    by_child['walk'] = end.own - start.own
    idle = (end.machine[0] - start.machine[0], end.machine[1] - start.machine[1])
    return {'wall_seconds': wall, 'sim_seconds': end.sim_time - start.sim_time,
            'cpu_seconds': by_child,
            'idle_fraction': (1.0 - sum(by_child.values()) / (cores * wall)
                              if wall > 0 else None),
            'machine_idle_fraction': idle[0] / idle[1] if idle[1] > 0 else None}


def node_cpu(children: list[_Process]) -> tuple[dict, dict]:
    """The node processes' CPU reports (`ros_adapter.CpuAccounts`, DIR/logs/<process>.cpu.json)
    as {process: {node: CPU s, ..., 'other': CPU s}} and {process: executor idle fraction}."""
    split, idle = {}, {}
    for child in children:
        try:
            report = json.loads(child.cpu_report_path.read_text(encoding='utf-8'))
        except (OSError, ValueError):
            continue
        if report.get('process_cpu_seconds') is None:
            continue
        split[child.name] = {**{name: node['cpu_seconds']
                                for name, node in report['nodes'].items()},
                             'other': report['other_cpu_seconds']}
        idle[child.name] = report['idle_fraction']
    return split, idle


class _Arrivals:
    """Count of a topic's messages and the wall times of the first and last one."""

    def __init__(self):
        self.count = 0
        self.first = None  # [s] time.monotonic()
        self.last = None

    def tick(self) -> None:
        now = time.monotonic()
        if self.first is None:
            self.first = now
        self.last = now
        self.count += 1

    def rate(self) -> float | None:
        """[Hz] messages per wall second between the first and the last arrival."""
        if self.count < 2 or not self.last > self.first:
            return None
        return (self.count - 1) / (self.last - self.first)


class _Monitor:
    """This process's rclpy node: the graph at start-up, /clock during the run."""

    def __init__(self, context, plant_topic: str, plant_type: str):
        import rclpy
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock

        from ismpc_ros.ros.adapter import make_executor
        from ismpc_ros.wire import msgs
        self.node = rclpy.create_node('ismpc_walk_monitor', context=context)
        self.executor = make_executor(context)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=100)
        # the plant's samples (LoLA cycles, LIP periods), counted as bytes
        self.plant = _Arrivals()
        self.node.create_subscription(msgs.rclpy_class(plant_type), plant_topic,
                                      lambda data: self.plant.tick(), qos, raw=True)
        self.clock = _Arrivals()
        self.sim_time = 0.0
        self.first_clock_sim = None
        self.node.create_subscription(Clock, '/clock', self._on_clock, qos)
        self.status = _Arrivals()
        self.last_status = None
        self.node.create_subscription(msgs.rclpy_class('ismpc/msg/MpcStatus'),
                                      '/walk/mpc_status', self._on_status, qos)

    def _on_status(self, msg) -> None:
        self.status.tick()
        self.last_status = int(msg.status)

    def _on_clock(self, msg) -> None:
        self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9
        if self.first_clock_sim is None:
            self.first_clock_sim = self.sim_time
        self.clock.tick()

    def rates(self) -> dict:
        """Messages per wall second of /clock, the plant's samples and walk/mpc_status."""
        return {'clock_rate': self.clock.rate(), 'plant_rate': self.plant.rate(),
                'mpc_status_rate': self.status.rate()}

    def spin(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def graph_ready(self, names: list[str], subscribed: dict[str, int]) -> str:
        """'' when every node is in the graph and each topic has its subscribers, else what
        is missing."""
        present = {name for name, _ in self.node.get_node_names_and_namespaces()}
        missing = [n for n in names if n not in present]
        if missing:
            return f'nodes not up yet: {missing}'
        for topic, count in subscribed.items():
            have = self.node.count_subscribers(topic)
            if have < count:
                return f'{topic}: {have} of {count} subscribers'
        return ''

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def _plan(scenario, scenario_path: Path, plant: str, layout: str, seed: int, params_dir: Path,
          executables: Path, real_time_factor: float):
    """The processes of a run: [(name, command)], the plant's last; and what to wait for.

    The nodes are the suite's (`ismpc_ros.suite.description.suite`, without the viewers), each
    started as `ros2 run` would with its parameter files; what a node gets beyond its files
    (the planner's scenario overrides, the LIP plant's pendulum) is written to params/ and
    passed as a further file, so the run directory says what every node was given.
    """
    python = sys.executable
    overrides = description.planner_overrides(
        dict(scenario.planner), where=getattr(scenario, 'name', '') or str(scenario_path))
    nodes = description.suite(plant, planner=overrides, scenario=True, viewers=False,
                              bridge=getattr(scenario, 'bridge', None))
    plant_node, = (n for n in nodes if n.role == description.PLANT)
    suite = [n for n in nodes if n.role == description.SUITE]
    player, = (n for n in nodes if n.role == description.PLAYER)

    def given(n) -> list[Path]:
        """The node's overrides as a file of params/ (the planner's always: it is the run's)."""
        if n.parameters or n.executable == 'gait_planner':
            return [_write_params(params_dir / f'{n.name}.yaml', n.name, n.parameters)]
        return []

    def command(n, extra):
        args = [item for f in (*n.files, *given(n)) for item in ('--params-file', str(f))]
        return [python, str(executables / n.executable), '--ros-args', *args, *extra]
    sim = ['-p', 'use_sim_time:=true']
    processes = [('recorder', [python, '-m', 'ismpc_ros.ros.recorder', '--output', 'BAG',
                               '--ros-args', *sim])]
    if layout == 'composed':
        planner, = (n for n in suite if n.executable == 'gait_planner')
        processes.append(('suite', [python, '-m', 'ismpc_ros.cli', 'suite', '--plant', plant,
                                    '--scenario', str(scenario_path.resolve()),
                                    '--use-sim-time', '--ros-args', '--params-file',
                                    str(given(planner)[0])]))
    else:
        processes += [(n.name, command(n, sim)) for n in suite]
        processes.append((player.name, command(
            player, [*sim, '-p', f'scenario:={scenario_path.resolve()}'])))
    names = [RECORDER_NODE, *(n.name for n in suite), player.name]
    # every node on sim time subscribes /clock, and so does the monitor
    clock = ['-p', 'use_sim_time:=false', '-p', 'publish_clock:=true', '-p', f'seed:={seed}',
             '-p', f'wait_for_clock_subscribers:={len(names) + 1}']
    if plant == 'pybullet':
        clock += ['-p', f'real_time_factor:={float(real_time_factor)}']
    processes.append((plant_node.name, command(plant_node, clock)))
    subscribed = {'/walk/com_state': 1, '/cmd_vel': 1}
    if plant == 'pybullet':
        subscribed.update({'/joint_states': 2, '/walk/com_ref': 1})
    else:
        subscribed['/walk/zmp_ref'] = 0
    return processes, names, subscribed


def run_walk_rclpy(scenario_path, out_dir, *, plant: str = 'pybullet',
                   layout: str = 'processes', seed: int = 0, plots: bool = True,
                   overwrite: bool = False, domain_id: int | None = None, progress=None,
                   progress_period: float = 2.0, real_time_factor: float = 1.0,
                   startup_timeout: float = 90.0) -> dict:
    """Walk a scenario with every node a real rclpy process; leave the run directory.

    Args:
        scenario_path: the scenario file (`scenario_player` reads it; it is validated here
            first).
        out_dir: the run directory (bag/, summary.json, plots, logs/, params/).
        plant: 'pybullet' or 'lip'.
        layout: 'processes' (a process per node) or 'composed' (`ismpc suite`).
        seed: the plant's noise seed.
        plots: write the PNG plots.
        overwrite: replace a previous run's bag, logs and parameters.
        domain_id: ROS_DOMAIN_ID of the run (default: one of its own, see `_domain_id`).
        progress: optional callable given a progress line every `progress_period` sim s.
        progress_period: [s] sim time.
        real_time_factor: the bridge's pacing (sim seconds per wall second).
        startup_timeout: [s] wall time for the graph to come up before the plant starts.

    Returns:
        The summary (also written to DIR/summary.json).

    Raises:
        RosWalkError: rclpy or the ROS build is missing, a process failed to start or died.
        OutputDirError: DIR holds a previous run and overwrite is false, or other files.
        ScenarioError: a malformed scenario.
    """
    from ismpc_core.scenario import load_scenario
    if plant not in description.PLANTS:
        raise RosWalkError(f'unknown plant {plant!r}; available: {list(description.PLANTS)}')
    if layout not in LAYOUTS:
        raise RosWalkError(f'unknown layout {layout!r}; available: {list(LAYOUTS)}')
    scenario_path = Path(scenario_path)
    scenario = load_scenario(scenario_path)
    try:
        import rclpy
    except ImportError as exc:
        raise RosWalkError("rclpy is not installed: pip install -e '.[ros]' && ismpc ros-build"
                           ) from exc
    from ismpc_ros.wire import msgs
    msgs.select_backend('rclpy')  # raises, with the advice, without the suite's messages
    executables = _executable_dir()
    check_memory(plant)  # the node processes inherit the limits
    run_dir = _open_run_dir(Path(out_dir), overwrite)
    try:
        return _walk_rclpy(run_dir, rclpy, scenario, scenario_path, executables, plant=plant,
                           layout=layout, seed=seed, plots=plots, domain_id=domain_id,
                           progress=progress, progress_period=progress_period,
                           real_time_factor=real_time_factor, startup_timeout=startup_timeout)
    finally:
        run_dir.close()


def _walk_rclpy(run_dir, rclpy, scenario, scenario_path: Path, executables: Path, *, plant,
                layout, seed, plots, domain_id, progress, progress_period, real_time_factor,
                startup_timeout) -> dict:
    """`run_walk_rclpy` in a locked run directory."""
    out_dir = run_dir.path
    bag = run_dir.will_write(BAG)
    run_id = uuid.uuid4().hex
    domain = _domain_id() if domain_id is None else int(domain_id)
    env = run_environment(domain, run_id)
    processes, names, subscribed = _plan(scenario, scenario_path, plant, layout, seed,
                                         out_dir / 'params', executables, real_time_factor)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})

    stop = threading.Event()
    received = {}

    def on_signal(number, frame):
        received.setdefault('signal', number)
        stop.set()
    previous = {s: signal.signal(s, on_signal)
                for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    monitor = _Monitor(context, *PLANT_OUTPUT[plant])
    children: list[_Process] = []
    fall_time, failure, sim_duration, loop_sim, startup = None, None, 0.0, 0.0, 0.0
    wall_start = time.perf_counter()
    loop_seconds = 0.0
    cpu_start = cpu_end = None
    try:
        for name, command in processes[:-1]:
            command = [str(bag) if part == 'BAG' else part for part in command]
            children.append(_Process(name, command, env, out_dir / 'logs'))
        deadline = time.monotonic() + startup_timeout
        waiting = monitor.graph_ready(names, subscribed)
        while waiting and not stop.is_set():
            dead = [c for c in children if c.poll() is not None]
            if dead:
                failure = _died(dead[0])
                break
            if time.monotonic() > deadline:
                failure = f'the graph did not come up in {startup_timeout:.0f} s ({waiting})'
                break
            monitor.spin(0.1)
            waiting = monitor.graph_ready(names, subscribed)
        startup = time.perf_counter() - wall_start
        if failure is None and not stop.is_set():
            plant_name, command = processes[-1]
            plant_process = _Process(plant_name, command, env, out_dir / 'logs')
            children.append(plant_process)
            plant_log = _FallWatch(plant_process.log_path)
            next_report = 0.0
            while not stop.is_set():
                monitor.spin(0.05)
                if cpu_start is None and monitor.clock.first is not None:  # the loop began
                    for child in children:
                        child.signal_accounts(WINDOW_SIGNALS[0])
                    cpu_start = _CpuSample(run_id, children, monitor.sim_time)
                sim_duration = monitor.sim_time
                if sim_duration >= scenario.duration - 1e-9:
                    break
                fall_time = plant_log.fall_time()
                if fall_time is not None:
                    break
                dead = [c for c in children if c.poll() is not None]
                if dead:
                    failure = _died(dead[0])
                    break
                if progress is not None and sim_duration >= next_report:
                    status = _STATUS_NAMES.get(monitor.last_status, 'NO_STATE')
                    progress(f'  t = {sim_duration:5.1f} s   planner {status}')
                    next_report += progress_period
            if cpu_start is not None:
                for child in children:
                    child.signal_accounts(WINDOW_SIGNALS[1])
                cpu_end = _CpuSample(run_id, children, monitor.sim_time)
            if monitor.clock.first is not None:
                loop_seconds = monitor.clock.last - monitor.clock.first
                loop_sim = monitor.sim_time - monitor.first_clock_sim
    finally:
        exit_codes = {}
        # the plant first (sim time stops), the recorder last (it keeps what the others sent)
        order = sorted(children, key=lambda c: (c.name == 'recorder', c is not children[-1]))
        for child in order:
            exit_codes[child.name] = child.stop()
        leftovers = leftover_processes(run_id)
        for pid in leftovers:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        monitor.close()
        rclpy.try_shutdown(context=context)
    try:  # a signal while the bag is read and the summary written only sets the flag
        return _summarize_rclpy(run_dir, bag, scenario, scenario_path, processes, children,
                                monitor, received, exit_codes, leftovers, fall_time, failure,
                                plots=plots, layout=layout, plant=plant, seed=seed,
                                domain=domain, startup=startup, loop_seconds=loop_seconds,
                                loop_sim=loop_sim, sim_duration=sim_duration,
                                cpu_start=cpu_start, cpu_end=cpu_end)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _summarize_rclpy(run_dir, bag, scenario, scenario_path, processes, children, monitor,
                     received, exit_codes, leftovers, fall_time, failure, *, plots, layout,
                     plant, seed, domain, startup, loop_seconds, loop_sim, sim_duration,
                     cpu_start, cpu_end) -> dict:
    """summary.json and the plots of an rclpy walk whose processes have all stopped."""
    out_dir = run_dir.path
    if fall_time is None:
        fall_time = _FallWatch(out_dir / 'logs' / f'{processes[-1][0]}.log').fall_time()
    if failure is not None and not (bag / 'metadata.yaml').is_file():
        raise RosWalkError(failure)
    run = reading.read_run(bag)
    summary = reading.summarize(run, duration=sim_duration, fall_time=fall_time,
                                 real_time_factor=(loop_sim / loop_seconds
                                                   if loop_seconds > 0 else None))
    status_topic = next((t for t in run.topics if t.name.endswith('walk/mpc_status')), None)
    summary.update({
        'middleware': 'rclpy', 'layout': layout, 'plant': plant, 'seed': int(seed),
        'scenario': getattr(scenario, 'name', '') or str(scenario_path),
        'startup_seconds': float(startup),
        'loop_seconds': float(loop_seconds),
        **monitor.rates(),
        # in the bag (first to last message): the planner's ticks per simulated second
        'mpc_status_per_sim_second': status_topic.rate if status_topic is not None else None,
        'cpu_seconds': {c.name: c.cpu_seconds for c in children},
        **_cpu_keys(children, cpu_start, cpu_end, summary['duration']),
        'exit_codes': exit_codes,
        'leftover_processes': len(leftovers),
        'interrupted': 'signal' in received,
        'signal': received.get('signal'),
        'failure': failure,
        'ros_domain_id': domain,
        'parent_cpu_seconds': _own_cpu(),
    })
    run_dir.will_write(SUMMARY).write_text(json.dumps(summary, indent=2, allow_nan=False) + '\n',
                                          encoding='utf-8')
    if plots:
        from ismpc_ros.plots.walk import plot_run
        for output in PLOTS:
            run_dir.will_write(output)
        plot_run(run, out_dir, title=f"{summary['scenario']} ({plant} plant, rclpy)")
    if failure is not None:
        raise RosWalkError(f'{failure} (the bag, {bag}, and summary.json were kept)')
    return summary


def _cpu_keys(children, start, end, duration) -> dict:
    """summary.json's CPU split over the closed loop, per simulated second (docs/outputs.md):
    the simulated time between the two samples (the node processes' window: the samples
    and the window's signals are taken together), else the run's duration."""
    loop = None
    if start is not None and end is not None and end.sim_time > start.sim_time:
        loop = loop_cpu(start, end, os.cpu_count() or 1)
        duration = loop['sim_seconds']
    per_sim = 1.0 / duration if duration else None
    split, executor_idle = node_cpu(children)

    def scaled(values: dict) -> dict:
        return {k: (v * per_sim if v is not None and per_sim else None)
                for k, v in values.items()}
    keys = {'node_cpu_per_sim_second': {p: scaled(n) for p, n in split.items()},
            'executor_idle_fraction': executor_idle, 'cpu_cores': os.cpu_count(),
            'loop_cpu_per_sim_second': None, 'idle_fraction': None,
            'machine_idle_fraction': None}
    if loop is not None:
        keys.update(loop_cpu_per_sim_second=scaled(loop['cpu_seconds']),
                    idle_fraction=loop['idle_fraction'],
                    machine_idle_fraction=loop['machine_idle_fraction'])
    return keys


def _own_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _died(child: _Process) -> str:
    return (f'{child.name} exited with code {child.returncode} (log {child.log_path}):\n'
            f'{child.log_tail()}')


class _FallWatch:
    """The plant's "fell at t = ..." log line, read incrementally (the run polls it at 20 Hz:
    only what the plant wrote since the last call is read)."""

    def __init__(self, log_path: Path):
        self.path = log_path
        self._offset = 0
        self._pending = ''  # a line not yet ended

    def fall_time(self) -> float | None:
        """[s] the fall time the plant logged, None (so far) without one."""
        try:
            with open(self.path, encoding='utf-8', errors='replace') as log:
                log.seek(self._offset)
                text = self._pending + log.read()
                self._offset = log.tell()
        except OSError:
            return None
        complete, _, self._pending = text.rpartition('\n')
        match = _FALL_LINE.search(complete)
        return float(match.group(1)) if match else None
