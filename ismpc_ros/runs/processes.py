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
line), when a process dies (exit 3), or on SIGINT/SIGTERM/SIGHUP at any moment (the summary
then says `interrupted`; `run_walk_rclpy` has the phases). Then the plant, the suite and last
the recorder get SIGINT (SIGTERM, then SIGKILL, if one does not exit in time); a process of the
run still alive after that (found by the run's id in its environment: the bridge's physics
child included) is killed and reported. Every process has a parent-death signal
(`runs.children`): a walk killed with SIGKILL leaves none behind.

Priorities: the plant runs at +5 niceness, the recorder and the scenario player at +10, the
control nodes at this process's (`description.NICENESS`): on a machine that is short of CPU
the kernel slows the simulated world rather than the controllers.

Isolation: every run gets a `ROS_DOMAIN_ID` no one else is on (unless one is given;
`_open_domain`) and localhost-only discovery (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`), so
parallel runs and tests do not see each other. Each process's output goes to
`DIR/logs/<process>.log`; the parameter files of the run (the scenario's planner overrides,
the LIP plant's model from the planner file) to `DIR/params/`.
"""

import json
import os
from pathlib import Path
import re
import resource
import signal
import subprocess
import sys
import time
import uuid

import yaml

from ismpc_core.errors import IsmpcError
from ismpc_ros.bags import reading
from ismpc_ros.ros.adapter import CPU_REPORT_ENV, WINDOW_SIGNALS
from ismpc_ros.ros.recorder import NODE_NAME as RECORDER_NODE
from ismpc_ros.runs.children import parent_death_signal
from ismpc_ros.runs.limits import check_memory
from ismpc_ros.runs.standalone import (
    BAG,
    LOGS,
    PARAMS,
    SUMMARY,
    WALK_OUTPUTS,
    json_safe,
    open_run_dir,
    plot_walk,
    short_summary,
)
from ismpc_ros.runtime.interrupt import Aborted, StopRequest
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
_READY_TIMEOUT = 30.0  # [s] for the processes of a run stopped in its start-up to take signals


class RosWalkError(IsmpcError):
    """The ROS walk cannot start (rclpy or the ROS build is missing: exit 2)."""


class RosWalkFailedError(RosWalkError):
    """A process of the walk died, or the graph did not come up (names the process and its
    log; the bag and summary.json are kept when the recorder closed the bag). `exit_code` 3:
    not bad input, as the standalone walk's `WalkFailedError`."""

    exit_code = 3


def _child_setup(parent: int, nice: int):
    """The `preexec_fn` of a child: its parent-death signal, then `nice` added to its
    niceness (description.NICENESS: raising it needs no privilege)."""
    death = parent_death_signal(parent)

    def setup():
        if death is not None:
            death()
        if nice:
            os.nice(nice)
    return setup if death is not None or nice else None


class _Process:
    """A child process of the run, its log file and its resource usage once reaped."""

    def __init__(self, name: str, command: list[str], env: dict, log_dir: Path,
                 nice: int = 0):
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
        # (started from the walk's main thread: the parent-death signal follows the thread)
        self.popen = subprocess.Popen(command, env=env, stdout=self._log,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      preexec_fn=_child_setup(os.getpid(), nice))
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


_PROBE_SECONDS = 1.0  # [s] of DDS discovery to see what is on a domain already (localhost)
_PROBE_DOMAINS = 10  # domains tried, from `_domain_id()` on, before asking for --domain-id


def _open_domain(rclpy, domain_id: int | None, plant: str):
    """The run's ROS domain, its rclpy context and the walk's monitor node on it.

    A domain picked here (`domain_id` None) must be empty: another run or a `ros2 launch` on
    it would mix its /clock and topics into this walk (a launch of the suite on the domain the
    pid gave ended a walk at once: its /clock was 165 s). Up to `_PROBE_DOMAINS` are tried. On
    a given domain, other nodes may watch (RViz, `ros2 topic echo`), but none of the suite's
    names nor a /clock publisher may be there.

    Raises:
        RosWalkError: the given domain holds a suite or a clock, or no domain tried is empty.
    """
    ours = {n.name for n in description.suite(plant, scenario=True, viewers=True)}
    ours.add(RECORDER_NODE)
    candidates = [int(domain_id)] if domain_id is not None else [
        1 + (_domain_id() - 1 + k) % 100 for k in range(_PROBE_DOMAINS)]
    busy = []
    for domain in candidates:
        # this process discovers as its children do (`run_environment`): localhost only
        os.environ.update({'ROS_DOMAIN_ID': str(domain),
                           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        monitor = _Monitor(context, *PLANT_OUTPUT[plant])
        given = domain_id is not None
        found = monitor.others(_PROBE_SECONDS, ours if given else None)
        if not found:
            return domain, context, monitor
        monitor.close()
        rclpy.try_shutdown(context=context)
        if given:
            raise RosWalkError(f'ROS domain {domain} (--domain-id) has {found} already: this '
                               "walk's nodes and /clock would mix with them; choose another "
                               '--domain-id, or leave it out (a free one is picked)')
        busy.append(f'{domain} ({found})')
    raise RosWalkError(f'ROS domains {", ".join(busy)} are in use: pass a free --domain-id')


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

    def others(self, seconds: float, names: set | None = None) -> str:
        """What else is on the domain, looked for during `seconds` of discovery ('' when
        nothing): other nodes (only those of `names`, when given) or a /clock publisher."""
        deadline = time.monotonic() + seconds
        while True:
            present = {name for name, _ in self.node.get_node_names_and_namespaces()}
            present.discard(self.node.get_name())
            if names is not None:
                present &= names
            clocks = self.node.count_publishers('/clock')
            if present or clocks:
                what = sorted(present)[:4]
                return ', '.join([*(f'node {n}' for n in what),
                                  *(['a /clock publisher'] if clocks else [])])
            if time.monotonic() >= deadline:
                return ''
            self.spin(0.05)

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
    roles = description.NICENESS
    nice = {'recorder': description.RECORDER_NICENESS, player.name: roles[description.PLAYER],
            plant_node.name: roles[description.PLANT]}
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
    processes = [(name, cmd, nice.get(name, roles[description.SUITE]))
                 for name, cmd in processes]
    return processes, names, subscribed


def run_walk_rclpy(scenario_path, out_dir, *, plant: str = 'pybullet',
                   layout: str = 'processes', seed: int = 0, plots: bool = True,
                   overwrite: bool = False, domain_id: int | None = None, progress=None,
                   progress_period: float = 2.0, real_time_factor: float = 1.0,
                   startup_timeout: float = 90.0) -> dict:
    """Walk a scenario with every node a real rclpy process; leave the run directory.

    Signals as in `runs.standalone.run_walk`: SIGINT, SIGTERM or SIGHUP at any moment, from
    the checks to the summary, only ask the walk to stop. No process starts after it; those
    started are stopped (the plant first, the recorder last, once it can take the signal), so
    the bag is closed with its metadata (an empty one, written here, when the recorder never
    made it), no process of the run is left, and summary.json says `interrupted` (with the
    first signal). The plots are then skipped. A second signal, while the bag is read for the
    summary, skips the metrics (a short summary); while the processes stop or the summary is
    written it is only counted, so the close finishes first.

    Args:
        scenario_path: the scenario file (`scenario_player` reads it; it is validated here
            first).
        out_dir: the run directory (bag/, summary.json, plots, logs/, params/).
        plant: 'pybullet' or 'lip'.
        layout: 'processes' (a process per node) or 'composed' (`ismpc suite`).
        seed: the plant's noise seed.
        plots: write the PNG plots.
        overwrite: replace a previous run's bag, logs and parameters.
        domain_id: ROS_DOMAIN_ID of the run (default: one no one else is on,
            `_open_domain`).
        progress: optional callable given a progress line every `progress_period` sim s.
        progress_period: [s] sim time.
        real_time_factor: the bridge's pacing (sim seconds per wall second).
        startup_timeout: [s] wall time for the graph to come up before the plant starts.

    Returns:
        The summary (also written to DIR/summary.json).

    Raises:
        RosWalkError: rclpy or the ROS build is missing.
        RosWalkFailedError: a process failed to start or died (exit 3).
        OutputDirError: DIR holds a previous run and overwrite is false, or other files.
        MemoryLimitError: `ulimit -v` or `ulimit -d` leaves the walk too little memory.
        ScenarioError: a malformed scenario.
    """
    stop = StopRequest()
    with stop:  # from here to the end: SIGINT, SIGTERM and SIGHUP only ask the walk to stop
        from ismpc_core.scenario import load_scenario
        if plant not in description.PLANTS:
            raise RosWalkError(f'unknown plant {plant!r}; available: '
                               f'{list(description.PLANTS)}')
        if layout not in LAYOUTS:
            raise RosWalkError(f'unknown layout {layout!r}; available: {list(LAYOUTS)}')
        scenario_path = Path(scenario_path)
        scenario = load_scenario(scenario_path)
        try:
            import rclpy
        except ImportError as exc:
            raise RosWalkError("rclpy is not installed: pip install -e '.[ros]' && ismpc "
                               'ros-build') from exc
        from ismpc_ros.wire import msgs
        msgs.select_backend('rclpy')  # raises, with the advice, without the suite's messages
        executables = _executable_dir()
        check_memory(plant)  # the node processes inherit the limits
        domain, context, monitor = _open_domain(rclpy, domain_id, plant)
        try:
            run_dir = _open_run_dir(Path(out_dir), overwrite)
        except BaseException:
            monitor.close()
            rclpy.try_shutdown(context=context)
            raise
        try:
            return _walk_rclpy(run_dir, stop, rclpy, context, monitor, domain, scenario,
                               scenario_path, executables, plant=plant, layout=layout,
                               seed=seed, plots=plots, progress=progress,
                               progress_period=progress_period,
                               real_time_factor=real_time_factor,
                               startup_timeout=startup_timeout)
        except Exception as exc:
            if not isinstance(exc, IsmpcError):  # a defect of ours: its traceback beside the bag
                exc.ismpc_error_log = run_dir.write_error_log(exc)
            raise
        finally:
            run_dir.close()


def _walk_rclpy(run_dir, stop: StopRequest, rclpy, context, monitor, domain: int, scenario,
                scenario_path: Path, executables: Path, *, plant, layout, seed, plots,
                progress, progress_period, real_time_factor, startup_timeout) -> dict:
    """`run_walk_rclpy` in a locked run directory, on its domain (the monitor's), its
    signals in `stop`; shuts the context down."""
    out_dir = run_dir.path
    try:
        bag = run_dir.will_write(BAG)
        processes, names, subscribed = _plan(scenario, scenario_path, plant, layout, seed,
                                             out_dir / 'params', executables,
                                             real_time_factor)
    except BaseException:
        monitor.close()
        rclpy.try_shutdown(context=context)
        raise
    run_id = uuid.uuid4().hex
    env = run_environment(domain, run_id)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})

    def stopping() -> bool:
        return stop.signal is not None

    def first_dead() -> _Process | None:
        """A child that exited by itself (not one a signal to the whole process group, a
        terminal's ^C, ended together with this process: the handler has run by now)."""
        dead = next((c for c in children if c.poll() is not None), None)
        return None if stopping() else dead

    children: list[_Process] = []
    fall_time, failure, sim_duration, loop_sim, startup = None, None, 0.0, 0.0, 0.0
    failure_cls = RosWalkFailedError  # (a process died: exit 3)
    wall_start = time.perf_counter()
    loop_seconds = 0.0
    cpu_start = cpu_end = None
    try:
        for name, command, nice in processes[:-1]:
            if stopping():
                break
            command = [str(bag) if part == 'BAG' else part for part in command]
            children.append(_Process(name, command, env, out_dir / 'logs', nice))
        deadline = time.monotonic() + startup_timeout
        waiting = monitor.graph_ready(names, subscribed)
        while not stopping():
            dead = first_dead()
            if dead is not None:
                failure = _died(dead)
                break
            if monitor.node.count_publishers('/clock'):  # before our plant: someone else's
                failure = (f'ROS domain {domain}: a /clock publisher of another run or launch '
                           'appeared on it (discovery had not shown it yet): pass a free '
                           '--domain-id')
                failure_cls = RosWalkError  # not a defect: the domain is taken
                break
            if not waiting:
                break
            if time.monotonic() > deadline:
                failure = f'the graph did not come up in {startup_timeout:.0f} s ({waiting})'
                break
            monitor.spin(0.1)
            waiting = monitor.graph_ready(names, subscribed)
        startup = time.perf_counter() - wall_start
        if failure is None and not stopping():
            plant_name, command, nice = processes[-1]
            plant_process = _Process(plant_name, command, env, out_dir / 'logs', nice)
            children.append(plant_process)
            plant_log = _FallWatch(plant_process.log_path)
            next_report = 0.0
            while not stopping():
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
                dead = first_dead()
                if dead is not None:
                    failure = _died(dead)
                    break
                if progress is not None and sim_duration >= next_report:
                    status = _STATUS_NAMES.get(monitor.last_status, 'NO_STATE')
                    progress = _tell(progress, f'  t = {sim_duration:5.1f} s   planner {status}')
                    next_report += progress_period
            if cpu_start is not None:
                for child in children:
                    child.signal_accounts(WINDOW_SIGNALS[1])
                cpu_end = _CpuSample(run_id, children, monitor.sim_time)
            if monitor.clock.first is not None:
                loop_seconds = monitor.clock.last - monitor.clock.first
                loop_sim = monitor.sim_time - monitor.first_clock_sim
                sim_duration = monitor.sim_time
    finally:  # closing the bag (signals only counted: the close is not cut short)
        exit_codes = {}
        # the plant first (sim time stops), the recorder last (it keeps what the others sent)
        order = sorted(children, key=lambda c: (c.name == 'recorder', c is not children[-1]))
        if stopping() or failure is not None:  # (maybe still in their start-up)
            _wait_ready(children, bag, stop)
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
    if stopping() and not bag.exists():  # stopped before the recorder made the bag
        _empty_bag(bag)
    return _summarize_rclpy(run_dir, stop, bag, scenario, scenario_path, processes, children,
                            monitor, exit_codes, leftovers, fall_time, failure, failure_cls,
                            plots=plots,
                            layout=layout, plant=plant, seed=seed, domain=domain,
                            startup=startup, loop_seconds=loop_seconds, loop_sim=loop_sim,
                            sim_duration=sim_duration, cpu_start=cpu_start, cpu_end=cpu_end)


def _tell(progress, line: str):
    """Give a progress line; a closed terminal (SIGHUP) ends the lines, not the walk."""
    try:
        progress(line)
    except OSError:
        return None
    return progress


def _wait_ready(children: list[_Process], bag: Path, stop: StopRequest) -> None:
    """Wait (at most `_READY_TIMEOUT` in all, and no longer once a second signal came) until
    every child still running can take a stop signal: a node process once its CPU report
    exists (`ros.adapter.run_nodes` writes it after its handlers are in place), the recorder
    once the bag exists (made right after its handlers, `ros.recorder.main`). A SIGINT in a
    child's interpreter start-up, before that, would end it with a traceback (and the
    recorder without a bag)."""
    def ready(child: _Process) -> bool:
        if child.poll() is not None:
            return True
        return bag.exists() if child.name == 'recorder' else (
            not child.accounts or child.cpu_report_path.is_file())
    deadline = time.monotonic() + _READY_TIMEOUT
    while not all(ready(c) for c in children) and time.monotonic() < deadline \
            and not stop.again:
        time.sleep(0.02)


def _empty_bag(bag: Path) -> None:
    """A closed bag of no messages (metadata.yaml and an MCAP file), as the recorder leaves
    when it is stopped before the first message."""
    from ismpc_ros.runtime.recorder import BagRecorder
    from ismpc_ros.wire.typestore import build_typestore
    BagRecorder(bag, build_typestore()).close()


def _summarize_rclpy(run_dir, stop: StopRequest, bag, scenario, scenario_path, processes,
                     children, monitor, exit_codes, leftovers, fall_time, failure,
                     failure_cls=RosWalkFailedError, *, plots,
                     layout, plant, seed, domain, startup, loop_seconds, loop_sim,
                     sim_duration, cpu_start, cpu_end) -> dict:
    """summary.json and the plots of an rclpy walk whose processes have all stopped."""
    out_dir = run_dir.path
    if fall_time is None:
        fall_time = _FallWatch(out_dir / 'logs' / f'{processes[-1][0]}.log').fall_time()
    if failure is not None and not (bag / 'metadata.yaml').is_file():
        raise failure_cls(failure)
    rtf = loop_sim / loop_seconds if loop_seconds > 0 else None
    summary = short_summary(sim_duration, fall_time, rtf)  # what a second signal leaves
    status_rate = None
    plot_error = 'skipped: interrupted' if plots else None
    try:
        with stop.abortable():  # a second signal skips the metrics (reading the bag), plots
            run = reading.read_run(bag)
            summary = reading.summarize(run, duration=sim_duration, fall_time=fall_time,
                                        real_time_factor=rtf)
            status = next((t for t in run.topics if t.name.endswith('walk/mpc_status')), None)
            status_rate = status.rate if status is not None else None
            if plots and stop.signal is None:
                plot_error = plot_walk(run, out_dir, run_dir,
                                       f'{_scenario_name(scenario, scenario_path)} '
                                       f'({plant} plant, rclpy)')
            elif not plots:
                plot_error = None
    except Aborted:
        pass
    if stop.signal is not None and plot_error is not None and plot_error.startswith('skipped'):
        plot_error = f'skipped: interrupted by {signal.Signals(stop.signal).name}'
    summary.update({
        'middleware': 'rclpy', 'layout': layout, 'plant': plant, 'seed': int(seed),
        'scenario': _scenario_name(scenario, scenario_path),
        'startup_seconds': float(startup),
        'loop_seconds': float(loop_seconds),
        **monitor.rates(),
        # in the bag (first to last message): the planner's ticks per simulated second
        'mpc_status_per_sim_second': status_rate,
        'cpu_seconds': {c.name: c.cpu_seconds for c in children},
        **_cpu_keys(children, cpu_start, cpu_end, summary['duration']),
        'exit_codes': exit_codes,
        'leftover_processes': len(leftovers),
        'failure': failure,
        'plot_error': plot_error,
        'ros_domain_id': domain,
        'parent_cpu_seconds': _own_cpu(),
    })
    replaced = []
    summary = json_safe(summary, replaced=replaced)
    summary['non_finite'] = replaced  # values that were inf or NaN (null in the file)
    seen = -1
    while seen != stop.signal:  # a signal while it is written: written again, saying so
        seen = stop.signal
        summary['interrupted'] = seen is not None
        summary['signal'] = seen
        run_dir.will_write(SUMMARY).write_text(
            json.dumps(summary, indent=2, allow_nan=False) + '\n', encoding='utf-8')
    if failure is not None:
        raise failure_cls(f'{failure} (the bag, {bag}, and summary.json were kept)')
    return summary


def _scenario_name(scenario, scenario_path) -> str:
    """The scenario as summary.json names it."""
    return getattr(scenario, 'name', '') or str(scenario_path)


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
