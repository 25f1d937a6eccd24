"""The one place that talks to rclpy: run node classes of ours as a ROS 2 process.

Node classes of `ismpc_ros.nodes` take a node handle (rclpy's `Node` here, the standalone
runtime's `Node` elsewhere) and only use the API both share. Jazzy style: `rclpy.init()`, spin
in a try, `destroy_node()` and `rclpy.try_shutdown()` in finally (Jazzy has no
`with rclpy.init():`).

Shutdown: rclpy's own signal handlers shut the context down at once, while a callback may be
publishing, which then raises ("publisher's context is invalid") and kills the process with a
traceback. Here SIGINT and SIGTERM (what `ros2 launch` sends, in that order) only ask the spin
loop to stop; it returns after the callback in progress (within `_SPIN_PERIOD`), then the
nodes' logic is closed (the bridge's physics process), the nodes destroyed and the context shut
down, and the process exits 0. An error raised by rclpy once the context is no longer valid
(a publish, a take or the wait set racing an external shutdown) ends the loop the same way.
A bad parameter or any `IsmpcError` while building a node is logged as FATAL: exit 1.

From the first instant to the last: a node executable (`scripts/<node>`) calls `run_main`, which
installs those handlers before it imports the node's module (numpy, pinocchio, PyBullet: seconds
in which a Ctrl-C used to print a KeyboardInterrupt traceback and exit -2); a stop requested
meanwhile ends the process with 0 before any node is made. Once a signal has asked for the stop,
later ones are ignored to the end of the process (`ros2 launch` passes on the terminal's SIGINT,
which the terminal has sent the node's process group too, then SIGTERM): the default handler
used to be back by then and raised KeyboardInterrupt inside rclpy's C++ teardown, which aborted
the process ("terminate called after throwing an instance of 'pybind11::error_already_set'",
exit -6). The executor is shut down before the nodes are destroyed.

`--help` (or `-h`) before `--ros-args`: the node's usage, its description (its module's
docstring) and its own parameters with their defaults (`help_text`), exit 0 without starting.

Messages (`$ISMPC_ROS_TRANSPORT`): by default (`cdr`) the nodes keep the message classes
of the standalone runtime (`ismpc_ros.wire.msgs`' rosbags backend) and rclpy carries their CDR
bytes: publishers publish the bytes `ismpc_ros.wire.fast_cdr` writes (rclpy's publish of serialized
data), subscriptions are raw and read them back with its readers (`FastTransportNode`). On the
wire and in a bag this is the same CDR that rosidl's classes give (tested against rclpy's own
serialization), but a publish costs a few microseconds of Python instead of rosidl's per-field
conversion, which made publishing most of a node's CPU time. `rosidl` uses rclpy's generated
classes throughout (the rclpy backend). Either way the suite's messages must be importable, for
the type support: from a sourced workspace or an `ismpc ros-build` prefix
(`ismpc_ros.wire.ros_env.activate`).

CPU accounts (`CpuAccounts`): every timer and subscription callback that a node class creates
through its handle is timed, per node (and per callback within it), with the thread CPU clock
and the wall clock, and so are
rclpy's `/clock` subscriptions (one per node on sim time); the process CPU that no callback
accounts for is the executor's, DDS's threads' and rclpy's other callbacks' (parameter and
lifecycle services).
With `$ISMPC_CPU_REPORT` set to a path, `run_nodes` writes the accounts there as JSON when it
stops, over the window that SIGUSR1 opens and SIGUSR2 closes (`ismpc walk --middleware rclpy`
sends them at the start and the end of its closed loop and collects the reports into
summary.json). The timing costs about 1 us a callback (`benchmarks/ros_transport.py`), so it
is always on.
"""

import gc
import json
import os
import signal
import sys
import threading
import time

from ismpc_core.errors import IsmpcError

_SPIN_PERIOD = 0.05  # [s] the longest a stop request waits for the spin loop
TRANSPORT_ENV = 'ISMPC_ROS_TRANSPORT'  # 'cdr' (default) or 'rosidl', see the module docstring
EXECUTOR_ENV = 'ISMPC_EXECUTOR'  # 'events' (default) or 'single'
CPU_REPORT_ENV = 'ISMPC_CPU_REPORT'  # where run_nodes writes its CPU accounts (JSON), if set
# a niceness increment for the process (launch files: suite.description.NICENESS)
NICENESS_ENV = 'ISMPC_NICENESS'
WINDOW_SIGNALS = (signal.SIGUSR1, signal.SIGUSR2)  # open, close the CpuAccounts window


def make_executor(context):
    """The executor of a node process: `$ISMPC_EXECUTOR`, 'events' by default.

    'events' is rclpy's EventsExecutor (`rclpy.experimental`, in Jazzy's rclpy 7.1): a C++
    event queue. 'single' is rclpy's SingleThreadedExecutor, which rebuilds a wait set of every
    entity in Python on each spin: 183 us of CPU per timer callback here, against 71 us
    (`benchmarks/ros_transport.py`), which on the robot loop's thousands of callbacks a second
    was most of a core (the loop reached 73 % of real time with it, 100 % with events; see
    docs/ros.md). The events executor cannot hand
    a subscription callback the message info (our nodes take none; the recorder copes).
    """
    choice = os.environ.get(EXECUTOR_ENV, 'events')
    if choice == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy older than 7.1's backport: the classic one
            print('[ismpc] rclpy has no EventsExecutor: using the SingleThreadedExecutor',
                  file=sys.stderr)
        else:
            return EventsExecutor(context=context)
    elif choice != 'single':
        raise IsmpcError(f'{EXECUTOR_ENV} must be single or events, got {choice!r}')
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


class _StopRequest:
    """SIGINT/SIGTERM/SIGHUP handlers that ask the spin loop to stop (restored on `restore`)."""

    def __init__(self):
        self.event = threading.Event()
        self.signal = None
        self._previous = {}
        for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            try:
                self._previous[number] = signal.signal(number, self._handle)
            except ValueError:  # not the main thread (tests): no handlers
                pass

    def _handle(self, number, frame):
        self.signal = self.signal or number
        self.event.set()

    def restore(self) -> None:
        """The handlers from before; after a signal asked for the stop, ignore SIGINT and
        SIGTERM instead: the process is ending, and a default handler back now would raise
        KeyboardInterrupt wherever the teardown is (module docstring)."""
        for number, handler in self._previous.items():
            signal.signal(number, signal.SIG_IGN if self.signal is not None else handler)


_EARLY_STOP: _StopRequest | None = None  # installed by run_main before the node's import


def run_main(module: str, argv: list[str] | None = None) -> int:
    """What a node executable runs: the stop handlers first, then `module`'s import and its
    `main()` (module docstring). A stop requested during the import: exit 0 at once."""
    import importlib
    global _EARLY_STOP
    _EARLY_STOP = _StopRequest()
    main = importlib.import_module(module).main
    if _EARLY_STOP.signal is not None:
        _EARLY_STOP.restore()
        return 0
    return main(argv)


def _node_arguments(args) -> list[str]:
    """The command line's arguments before `--ros-args` (without the program)."""
    argv = list(sys.argv if args is None else args)[1:]
    return argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv


def _schemas(node_class) -> list[type]:
    """The parameter schemas (dataclasses of `parameter(...)` fields) of a node's module."""
    import dataclasses

    from ismpc_ros.params.declaration import spec_of
    module = sys.modules.get(node_class.__module__)
    found = []
    for value in vars(module).values() if module is not None else ():
        if isinstance(value, type) and dataclasses.is_dataclass(value) and \
                value.__module__ == module.__name__ and any(
                    spec_of(f).description for f in dataclasses.fields(value)):
            found.append(value)
    return found


def help_text(specs, program: str = '') -> str:
    """The `--help` of a node executable (or of several nodes in one process)."""
    import dataclasses
    import textwrap

    from ismpc_ros.params.declaration import spec_of
    lines = []
    for spec in specs:
        executable = program or spec.node_name
        lines += [f'usage: ros2 run ismpc {executable} [--ros-args [-p NAME:=VALUE]... '
                  '[--params-file FILE] [-r __node:=NAME] [-r __ns:=NS]]', '']
        module = sys.modules.get(spec.node_class.__module__)
        doc = (module.__doc__ or '').strip() if module is not None else ''
        if doc:
            lines += [doc.split('\n\n')[0], '']
        lines.append(f'Node `{spec.node_name}`' + (' (a lifecycle node)' if spec.lifecycle
                                                   else '') + '. Its own parameters:')
        for schema in _schemas(spec.node_class):
            for field in dataclasses.fields(schema):
                described = spec_of(field)
                if not described.description:
                    continue
                default = field.default
                lines.append(f'  {field.name} (default {default!r}'
                             + (', read-only' if described.read_only else '') + ')')
                lines.append(textwrap.fill(described.description, 99, initial_indent=' ' * 6,
                                           subsequent_indent=' ' * 6))
        closing = ('The shipped values are in share/ismpc/config/<node>.yaml; every parameter '
                   "(the core configuration's too, as prefix.field) is in docs/parameters.md, "
                   f'and `ros2 param list /{spec.node_name}` lists them while it runs. The ROS '
                   'package is ismpc; its Python packages are ismpc_ros, ismpc_core and '
                   'ismpc_sim_bridge.')
        lines += ['', textwrap.fill(closing, 99)]
    return '\n'.join(lines) + '\n'



def transport() -> str:
    """'cdr' or 'rosidl': how a node process's messages reach rclpy (module docstring)."""
    choice = os.environ.get(TRANSPORT_ENV, 'cdr')
    if choice not in ('cdr', 'rosidl'):
        raise IsmpcError(f'{TRANSPORT_ENV} must be cdr or rosidl, got {choice!r}')
    return choice


class CpuAccounts:
    """The CPU and wall time of each node's callbacks in a process; the executor's idle share.

    `wrap(node, callback)` returns the callback timed: each call inside the window adds its
    thread CPU time (`time.thread_time_ns`, the CPU of the thread that runs it, whatever other
    threads of the process do meanwhile), its wall time (`time.perf_counter_ns`) and 1 to
    `node`'s account; calls outside it are only counted (`calls_outside_window`).

    The window: `open()` and `close()`, which `listen()` binds to SIGUSR1 and SIGUSR2
    (`WINDOW_SIGNALS`): `ismpc walk --middleware rclpy` sends them to its node processes when
    its closed loop starts (the first `/clock`) and ends, so that every process accounts over
    the loop and not its start-up or shutdown (before the loop the nodes only wait, but a timer
    on sim time fires once when the clock starts at 0 and the scenario player sends a first
    command). Without `listen()` the window opens at the first callback and ends with the spin
    loop (`run_nodes` calls `close()`). Over the window:

    * `run_nodes` also times each node's rclpy time source (`/clock`, `CLOCK_ACCOUNT`);
    * `other` = process CPU - the callbacks' CPU: the executor's dispatch, the DDS threads,
      rclpy's parameter and lifecycle services, and the accounting's own clock reads;
    * the executor thread's busy time = the wall time of its callbacks + its CPU outside them
      (dispatch: `executor_cpu - callback_cpu`), and `idle_fraction = 1 - busy / wall`: the
      share of the window in which the thread waited for work. A callback preempted by another
      process counts as busy (its wall time), so the figure does not flatter a loaded
      machine; a preemption between callbacks (in the executor's dispatch, microseconds a
      callback) would count as idle.

    With the `cdr` transport, the thread CPU of writing the CDR bytes, of rclpy's publish and of
    reading received bytes (all inside the callbacks' CPU), and their counts, are tallied in
    the window too (`transport`; `serialise_cpu_seconds`, `publish_cpu_seconds`,
    `deserialise_cpu_seconds`, `publishes`, `messages_read`), and so are Python's collections
    (`gc_collections`, `gc_cpu_seconds`: those of the thread that collects).

    Callbacks that run on another thread than the executor's (the one that opened the window)
    are counted (`foreign_thread_calls`; 0 with our executors, which run every callback on the
    thread that spins) and left out of the busy time.
    """

    def __init__(self):
        # node -> [cpu_ns, wall_ns, calls, first start, last end (perf_counter_ns)]
        self._nodes: dict[str, list] = {}
        # (node, callback label) -> [cpu_ns, calls]: the same split per callback
        self._callbacks: dict[tuple[str, str], list] = {}
        self._listening = False  # the window is opened and closed by signals
        self._start = None  # (wall_ns, thread_cpu_ns, process_cpu_ns) at open()
        self._end = None    # (wall_ns, thread_cpu_ns or None, process_cpu_ns) at close()
        self._thread = None  # the thread that opened the window: the executor's
        self._foreign = [0, 0, 0]  # cpu_ns, wall_ns, calls of callbacks on other threads
        self._outside = 0  # callbacks run outside the window
        self._previous = {}  # the signal handlers that listen() replaced
        self._gc = [0, 0, None]  # collections, cpu_ns in the window; thread CPU at a start
        # the cdr transport's work in the window (inside the callbacks' CPU): writing the CDR
        # bytes, rclpy's publish, reading received bytes [ns], and their counts
        self.transport = [0, 0, 0, 0, 0]  # write_ns, publish_ns, publishes, read_ns, reads

    def listen(self) -> None:
        """Open the window on SIGUSR1 and close it on SIGUSR2 (call it on the main thread,
        which spins: the handlers run there); `restore()` undoes it."""
        self._listening = True
        for number, action in zip(WINDOW_SIGNALS, (self.open, self.close), strict=True):
            self._previous[number] = signal.signal(number, lambda n, frame, a=action: a())

    def restore(self) -> None:
        """The signal handlers from before `listen()`; the collector without our callback."""
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous.clear()
        if self._on_gc in gc.callbacks:
            gc.callbacks.remove(self._on_gc)

    def open(self) -> None:
        """Open the window (once)."""
        if self._start is None:
            self._thread = threading.get_ident()
            self._start = (time.perf_counter_ns(), time.thread_time_ns(),
                           time.process_time_ns())
            gc.callbacks.append(self._on_gc)

    def counting(self) -> bool:
        """Whether the window is open (the transport counts its work only then)."""
        return self._start is not None and self._end is None

    def _on_gc(self, phase: str, info: dict) -> None:
        """Python's collections in the window and their CPU (of the thread that collects)."""
        if self._end is not None:
            return
        if phase == 'start':
            self._gc[2] = time.thread_time_ns()
        elif self._gc[2] is not None:
            self._gc[0] += 1
            self._gc[1] += time.thread_time_ns() - self._gc[2]
            self._gc[2] = None

    def close(self) -> None:
        """End the window (once; on the executor's thread, for its CPU)."""
        if self._start is not None and self._end is None:
            same = threading.get_ident() == self._thread
            self._end = (time.perf_counter_ns(), time.thread_time_ns() if same else None,
                         time.process_time_ns())

    def wrap(self, node_name: str, callback, label: str | None = None):
        """`callback` timed into `node_name`'s account (same arguments, same result), and
        into its own under `label` (default: the callback's name) within the node's."""
        account = self._nodes.setdefault(node_name, [0, 0, 0, None, None])
        if label is None:
            label = getattr(callback, '__name__', None) or type(callback).__name__
        own = self._callbacks.setdefault((node_name, label), [0, 0])
        thread_ns, wall_ns, ident = time.thread_time_ns, time.perf_counter_ns, threading.get_ident

        def timed(*args, **kwargs):
            if self._start is None and not self._listening:
                self.open()
            if self._start is None or self._end is not None:
                self._outside += 1
                return callback(*args, **kwargs)
            wall, cpu = wall_ns(), thread_ns()
            try:
                return callback(*args, **kwargs)
            finally:
                cpu_used, end = thread_ns() - cpu, wall_ns()
                account[0] += cpu_used
                account[1] += end - wall
                account[2] += 1
                own[0] += cpu_used
                own[1] += 1
                if account[3] is None:
                    account[3] = wall
                account[4] = end
                if ident() != self._thread:
                    self._foreign[0] += cpu_used
                    self._foreign[1] += end - wall
                    self._foreign[2] += 1
        return timed

    def report(self) -> dict:
        """The accounts: seconds per node, `other`, the executor's idle share (None unless the
        window was opened and closed)."""
        origin = self._start[0] if self._start is not None else 0

        def since(ns):  # [s] from the window's opening
            return None if ns is None else (ns - origin) * 1e-9
        nodes = {name: {'cpu_seconds': cpu * 1e-9, 'wall_seconds': wall * 1e-9, 'calls': calls,
                        'first_call': since(first), 'last_return': since(last)}
                 for name, (cpu, wall, calls, first, last) in self._nodes.items()}
        callbacks = {}
        for (node, label), (cpu, calls) in self._callbacks.items():
            if calls:
                callbacks.setdefault(node, {})[label] = {'cpu_seconds': cpu * 1e-9,
                                                         'calls': calls}
        out = {'nodes': nodes, 'callbacks': callbacks,
               'window': 'signals' if self._listening else 'callbacks',
               'process_cpu_seconds': None, 'other_cpu_seconds': None,
               'startup_cpu_seconds': None, 'executor_cpu_seconds': None,
               'wall_seconds': None, 'idle_fraction': None,
               'foreign_thread_calls': self._foreign[2], 'calls_outside_window': self._outside,
               'gc_collections': self._gc[0], 'gc_cpu_seconds': self._gc[1] * 1e-9,
               'serialise_cpu_seconds': self.transport[0] * 1e-9,
               'publish_cpu_seconds': self.transport[1] * 1e-9,
               'publishes': self.transport[2],
               'deserialise_cpu_seconds': self.transport[3] * 1e-9,
               'messages_read': self.transport[4]}
        if self._start is None or self._end is None:
            return out
        start_wall, start_thread, start_process = self._start
        end_wall, end_thread, end_process = self._end
        callback_cpu = sum(a[0] for a in self._nodes.values())
        process = (end_process - start_process) * 1e-9
        wall = (end_wall - start_wall) * 1e-9
        out.update(process_cpu_seconds=process,
                   other_cpu_seconds=process - callback_cpu * 1e-9,
                   startup_cpu_seconds=start_process * 1e-9, wall_seconds=wall)
        if end_thread is not None:
            executor = (end_thread - start_thread) * 1e-9
            own_cpu = (callback_cpu - self._foreign[0]) * 1e-9  # on the executor thread
            own_wall = (sum(a[1] for a in self._nodes.values()) - self._foreign[1]) * 1e-9
            busy = own_wall + (executor - own_cpu)  # not clipped: a value outside [0, 1]
            out['executor_cpu_seconds'] = executor  # would show an accounting error
            if wall > 0:
                out['idle_fraction'] = 1.0 - busy / wall
        return out

    def write(self, path) -> None:
        """The report as JSON (a failure to write is said on stderr, not raised: shutting down)."""
        try:
            with open(path, 'w', encoding='utf-8') as out:
                json.dump(self.report(), out, indent=2)
        except OSError as exc:
            print(f'[ismpc] CPU report {path}: {exc}', file=sys.stderr)


class AccountedNode:
    """A node handle whose timer and subscription callbacks are timed (`CpuAccounts`).

    Everything but `create_timer` and `create_subscription` is the wrapped node's own.
    """

    def __init__(self, node, accounts: CpuAccounts, node_name: str):
        self._node = node
        self._accounts = accounts
        self._name = node_name

    def __getattr__(self, name):
        return getattr(self._node, name)

    def create_timer(self, period, callback, *args, **kwargs):
        label = f"timer {getattr(callback, '__name__', '?')} {period:g} s"
        return self._node.create_timer(
            period, self._accounts.wrap(self._name, callback, label), *args, **kwargs)

    def create_subscription(self, msg_type, topic, callback, qos, **kwargs):
        return self._node.create_subscription(
            msg_type, topic, self._accounts.wrap(self._name, callback, f'sub {topic}'), qos,
            **kwargs)


class _RawPublisher:
    """An rclpy publisher of a rosidl type that is given our messages and sends their CDR.

    With `accounts`, the thread CPU of writing the bytes and of rclpy's publish go into its
    transport tallies while its window is open (`CpuAccounts.transport`).
    """

    def __init__(self, publisher, write, accounts: CpuAccounts | None = None):
        self._publisher = publisher
        self._write = write
        self._accounts = accounts

    def publish(self, msg) -> None:
        accounts = self._accounts
        if accounts is None or not accounts.counting():
            # bytes (given, or written here): rclpy publishes them as-is
            self._publisher.publish(msg if type(msg) is bytes else bytes(self._write(msg)))
            return
        cpu = time.thread_time_ns
        start = cpu()
        data = msg if type(msg) is bytes else bytes(self._write(msg))
        written = cpu()
        self._publisher.publish(data)
        tally = accounts.transport
        tally[0] += written - start
        tally[1] += cpu() - written
        tally[2] += 1

    def __getattr__(self, name):
        return getattr(self._publisher, name)


class FastTransportNode:
    """An rclpy node as the node classes see it, with `cdr` transport (module docstring).

    Everything but `create_publisher`, `create_subscription`, `create_service` and
    `create_client` is the rclpy node's own.
    """

    def __init__(self, node, accounts: CpuAccounts | None = None):
        self._node = node
        self._accounts = accounts  # the transport's tallies (None: not counted)

    def __getattr__(self, name):
        return getattr(self._node, name)

    @staticmethod
    def interface_class(name: str) -> type:
        """The rosidl class of a type, for rclpy's own APIs (parameter descriptors)."""
        from ismpc_ros.wire import msgs
        return msgs.rclpy_class(name)

    def create_publisher(self, msg_type, topic, qos, **kwargs):
        from ismpc_ros.wire import msgs
        name = msgs.type_name(msg_type)
        publisher = self._node.create_publisher(msgs.rclpy_class(name), topic, qos, **kwargs)
        return _RawPublisher(publisher, msgs.serializer(name), self._accounts)

    def create_service(self, srv_type, srv_name, callback, **kwargs):
        """rclpy's service of the rosidl class of `srv_type` (the callback gets rosidl's
        request and response: the nodes only read and set their fields)."""
        from ismpc_ros.wire import msgs
        return self._node.create_service(
            msgs.rclpy_service_class(msgs.service_type_name(srv_type)), srv_name, callback,
            **kwargs)

    def create_client(self, srv_type, srv_name, **kwargs):
        """rclpy's client of the rosidl class of `srv_type` (requests are rosidl's:
        `client.srv_type.Request()`)."""
        from ismpc_ros.wire import msgs
        return self._node.create_client(
            msgs.rclpy_service_class(msgs.service_type_name(srv_type)), srv_name, **kwargs)

    def create_subscription(self, msg_type, topic, callback, qos, *, raw: bool = False,
                            **kwargs):
        from ismpc_ros.wire import msgs
        name = msgs.type_name(msg_type)
        if raw:  # the caller reads the bytes itself (rclpy's raw subscription)
            on_data = callback
        elif self._accounts is None:
            read = msgs.deserializer(msg_type)

            def on_data(data):
                callback(read(data))
        else:
            read, accounts, cpu = msgs.deserializer(msg_type), self._accounts, time.thread_time_ns

            def on_data(data):
                if not accounts.counting():
                    callback(read(data))
                    return
                start = cpu()
                msg = read(data)
                tally = accounts.transport
                tally[3] += cpu() - start
                tally[4] += 1
                callback(msg)
        return self._node.create_subscription(msgs.rclpy_class(name), topic, on_data, qos,
                                              raw=True, **kwargs)


def _handle(node, accounts: CpuAccounts | None = None):
    """The node handle given to our node classes: callbacks timed into `accounts` (with the
    `cdr` transport the reading of the bytes included: it is the node's conversion)."""
    if accounts is not None:
        node = AccountedNode(node, accounts, node.get_name())
    return FastTransportNode(node, accounts) if transport() == 'cdr' else node


def _init(args):
    """rclpy.init without rclpy's signal handlers, the message backend of the transport."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from ismpc_ros.wire import msgs, ros_env
    if not ros_env.activate():
        raise msgs.MessageTypeError(
            "the suite's ROS messages (ismpc.msg) cannot be imported: source a workspace where "
            "the ismpc package is built, or run `ismpc ros-build` (pip install -e '.[ros]' "
            'first)')
    msgs.select_backend('rosbags' if transport() == 'cdr' else 'rclpy')
    rclpy.init(args=sys.argv if args is None else args,
               signal_handler_options=SignalHandlerOptions.NO)


def spin_until_stopped(executor, context, stop: threading.Event) -> None:
    """Spin until `stop` is set or the context is shut down.

    Errors that rclpy raises because the context became invalid under a callback end the
    loop quietly; any other error propagates.
    """
    from rclpy.executors import ExternalShutdownException
    while not stop.is_set() and context.ok():
        try:
            executor.spin_once(timeout_sec=_SPIN_PERIOD)
        except ExternalShutdownException:
            return
        except Exception:
            if stop.is_set() or not context.ok():
                return  # shutting down under a callback: nothing left to do
            raise


def _close(shells, nodes) -> None:
    for shell in shells:
        close = getattr(shell, 'close', None)
        if close is not None:
            try:
                close()  # the bridge's physics process
            except Exception as exc:  # noqa: BLE001 (shutting down: report, go on)
                print(f'[ismpc] closing {type(shell).__name__}: {exc}', file=sys.stderr)
    for node in nodes:
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001,S110 (already destroyed with its context)
            pass


class NodeSpec:
    """One node of a process: its logic class, name, parameter overrides, lifecycle or not."""

    def __init__(self, node_class, node_name: str, overrides: dict | None = None,
                 lifecycle: bool = False):
        self.node_class = node_class
        self.node_name = node_name
        self.overrides = dict(overrides or {})
        self.lifecycle = lifecycle


CLOCK_ACCOUNT = '/clock'  # the account of rclpy's time sources (`_account_clock`)


def _account_clock(node, accounts: CpuAccounts) -> None:
    """Time the `/clock` subscription of a node's time source (rclpy's own, one per node on
    sim time) into the `CLOCK_ACCOUNT` account: the executor calls a subscription's
    `callback` attribute, so it is replaced by its timed self (rclpy 7.1's `_time_source` and
    `_clock_sub`; without them the cost stays in `other`)."""
    subscription = getattr(getattr(node, '_time_source', None), '_clock_sub', None)
    if subscription is not None and callable(getattr(subscription, 'callback', None)):
        subscription.callback = accounts.wrap(CLOCK_ACCOUNT, subscription.callback)


def _parameter_overrides(values: dict) -> list:
    from rclpy.parameter import Parameter
    return [Parameter(name, value=value) for name, value in values.items()]


def _lifecycle_node(spec: NodeSpec, accounts: CpuAccounts | None = None):
    """A managed node whose `configure` builds `spec.node_class`'s logic (see
    `run_lifecycle_node`)."""
    from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

    class _Managed(LifecycleNode):
        shell = None
        autostart = True

        def on_configure(self, state):
            if self.shell is not None:  # configured again after a cleanup: same parameters
                return TransitionCallbackReturn.SUCCESS
            try:
                self.shell = spec.node_class(_handle(self, accounts))
            except IsmpcError as exc:
                self.get_logger().fatal(str(exc))
                return TransitionCallbackReturn.FAILURE
            # activation is the lifecycle's from here on: with autostart, the logic asks for
            # the transition once the robot is measured
            self.autostart = bool(self.shell.params.autostart)
            if self.autostart:
                self.shell.activation_request = self._request_activation
            else:
                self.shell.manual_activation()
            return TransitionCallbackReturn.SUCCESS

        def _request_activation(self):
            self.shell.activation_request = None  # once: later activations are manual
            self.trigger_activate()

        def on_activate(self, state):
            self.shell.activate()
            return super().on_activate(state)

        def on_deactivate(self, state):
            self.shell.deactivate()
            return super().on_deactivate(state)

    return _Managed(spec.node_name,
                    parameter_overrides=_parameter_overrides(spec.overrides))


def run_nodes(specs, args=None) -> int:
    """Create rclpy nodes, build each one's logic, spin them all on one executor.

    The process of one node executable, and the composed suite (`ismpc suite`: several nodes
    in one process, as a component container holds them).

    Args:
        specs: `NodeSpec`s (or `(node_class, node_name)` pairs): `node_class(node)` builds a
            node's logic on an rclpy node named `node_name` (`--ros-args -r __node:=...`
            renames a lone node); lifecycle specs are managed nodes (`run_lifecycle_node`).
        args: command-line arguments (default `sys.argv`), `--ros-args` included.

    Returns:
        The process exit code (with `$ISMPC_CPU_REPORT` set, the `CpuAccounts` report is
        written to that path first): 0 on a normal shutdown (SIGINT, SIGTERM, context shut down),
        1 when a node refused to start (e.g. a parameter out of range; logged as FATAL), 2
        when rclpy or the suite's ROS messages are missing (said on stderr).
    """
    try:
        import rclpy
        from rclpy.lifecycle import TransitionCallbackReturn
    except ImportError as exc:
        print(f"[ismpc] rclpy is not installed ({exc}): pip install -e '.[ros]' && "
              'ismpc ros-build, or source a ROS 2 Jazzy install', file=sys.stderr)
        return 2

    global _EARLY_STOP
    specs = [s if isinstance(s, NodeSpec) else NodeSpec(*s) for s in specs]
    if {'-h', '--help'} & set(_node_arguments(args)):
        argv = sys.argv if args is None else args
        program = os.path.basename(argv[0]) if argv and len(specs) == 1 else ''
        sys.stdout.write(help_text(specs, program))
        if _EARLY_STOP is not None:
            _EARLY_STOP.restore()
            _EARLY_STOP = None
        return 0
    _lower_priority(os.environ.get(NICENESS_ENV))
    accounts = CpuAccounts()
    report = os.environ.get(CPU_REPORT_ENV)
    if report and threading.current_thread() is threading.main_thread():
        accounts.listen()  # the walk that asked for the report opens and closes the window
        accounts.write(report)  # at once: the file says that this process listens
    stop, _EARLY_STOP = (_EARLY_STOP or _StopRequest()), None
    code = 0
    nodes, shells = [], []
    executor = None
    try:
        try:
            _init(args)
        except IsmpcError as exc:  # the suite's messages are not built
            print(f'[ismpc] {exc}', file=sys.stderr)
            return 2
        context = rclpy.get_default_context()
        executor = make_executor(context)
        for spec in specs:
            if stop.event.is_set():  # stopped while the nodes were being made
                break
            if spec.lifecycle:
                node = _lifecycle_node(spec, accounts)
                nodes.append(node)
                _account_clock(node, accounts)
                # rclpy turns an exception in a transition callback into ERROR: stop on
                # anything but SUCCESS rather than activating an unconfigured node
                if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                    code = 1
                    break
                shells.append(node.shell)
            else:
                node = rclpy.create_node(spec.node_name, parameter_overrides=_parameter_overrides(
                    spec.overrides))
                nodes.append(node)
                _account_clock(node, accounts)
                try:
                    shells.append(spec.node_class(_handle(node, accounts)))
                except IsmpcError as exc:
                    node.get_logger().fatal(str(exc))
                    code = 1
                    break
            executor.add_node(node)
        if code == 0:
            # the start-up's objects (modules, rclpy's, the nodes' set-up) live to the end:
            # out of the collector's generations, a collection in the loop scans only what
            # the callbacks made (few objects: numpy arrays are not tracked)
            gc.collect()
            gc.freeze()
            spin_until_stopped(executor, context, stop.event)
    finally:
        accounts.close()  # if still open: before the nodes' closing
        if report:
            accounts.write(report)
        if executor is not None:
            try:
                executor.shutdown(timeout_sec=1.0)
            except Exception:  # noqa: BLE001,S110 (shutting down: the context may be gone)
                pass
        _close(shells, nodes)
        rclpy.try_shutdown()
        stop.restore()
        accounts.restore()
    return code


def _lower_priority(value) -> None:
    """`$ISMPC_NICENESS` (a launch file's, suite.description.NICENESS): that much added to
    the process's niceness, as `nice -n` would without renaming the launch's process. Not a
    positive integer: said on stderr and ignored."""
    if not value:
        return
    try:
        increment = int(value)
        if increment < 0:
            raise ValueError
        os.nice(increment)
    except (ValueError, OSError) as exc:
        print(f'[ismpc] {NICENESS_ENV}={value!r} ignored: not a niceness increment >= 0 '
              f'({exc or "negative"})', file=sys.stderr)


def run_node(node_class, node_name: str, args=None) -> int:
    """`run_nodes` for one node: what every node executable's `main` calls."""
    return run_nodes([NodeSpec(node_class, node_name)], args)


def run_lifecycle_node(node_class, node_name: str, args=None) -> int:
    """Like run_node, as a managed (lifecycle) node: the node's logic is built on `configure`,
    `activate` calls its `activate()` (which arms the whole-body node's stiffness ramp: it
    starts once the robot is measured), `deactivate` stops its commands (LoLA keeps the last
    posture). With the node's `autostart` parameter true (the default) it configures itself at
    startup and takes the activate transition itself as soon as the robot is measured (the
    logic's `activation_request`); set it false to drive the transitions with
    `ros2 lifecycle set <node> configure|activate|deactivate`.

    Returns:
        0 on a normal shutdown, 1 when configuring failed (the reason is logged as FATAL).
    """
    return run_nodes([NodeSpec(node_class, node_name, lifecycle=True)], args)
