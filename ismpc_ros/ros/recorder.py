"""The bag recorder of the rclpy route: what `ros2 bag record` would leave, without rosbag2.

    python -m ismpc_ros.ros.recorder --output DIR [--exclude-regex REGEX] [--use-sim-time] \\
        [--ros-args -p use_sim_time:=true]

stands for ``ros2 bag record --all-topics --exclude-regex '^/clock$' --storage mcap
--use-sim-time -o DIR`` (rosbag2 is not installable here). One rclpy node, `ismpc_recorder`,
subscribes to every topic with raw (serialised) subscriptions and hands the bytes to the
standalone runtime's `BagRecorder`, which writes metadata.yaml version 9 and one MCAP file
(ros2msg schemas with the concatenated definitions from `ismpc_ros.wire.typestore`, CDR, one
channel per topic).

What it does as rosbag2 Jazzy's recorder does (rosbag2_transport recorder.cpp, topic_filter.cpp,
rosbag2_storage qos.cpp, rosbag2_storage_mcap):

- Discovery: `get_topic_names_and_types()` polled every 0.1 s (rosbag2's
  `topic_polling_interval`) on a steady-clock timer, so late topics are caught. A topic is taken
  when it has exactly one type, is not matched by the exclude regex (`re.search`, as
  `std::regex_search`), is not hidden (a name token starting with '_'), has at least one
  publisher (rosbag2's default without `--include-unpublished-topics`: a topic with only
  subscribers is taken later, when a publisher appears) and its type is known: here, the
  Python class imports and the typestore can describe it (rosbag2 asks for the C++
  typesupport). Unknown types are skipped with one warning per type.
- Subscription QoS from the publishers' offers (`Rosbag2QoS::adapt_request_to_offers`):
  reliable if every publisher is reliable, else best effort; transient local if every
  publisher is, else volatile; keep last. metadata.yaml stores every publisher's offered QoS
  as the rmw reports it (Fast DDS reports history 'unknown' and depth 0 for remote endpoints)
  and the type description hash the publishers agree on (empty if they disagree).
- With use_sim_time the recorder waits for the clock to start (a /clock message with a
  non-zero time) before subscribing to anything ("use_sim_time set, waiting for /clock before
  starting recording..."), so nothing published before the first /clock is recorded and no
  message is stamped 0. Then the log time of a message is the node clock (sim time) when its
  callback runs. Without sim time it is the rmw's reception timestamp (system time). The MCAP
  publish time is the sender's DDS source timestamp (system time), the sequence 0. Under
  rclpy's EventsExecutor (`$ISMPC_EXECUTOR`, the default, see `ismpc_ros.ros.adapter`), which
  cannot pass the message info, the log time is the node clock in both cases and the publish
  time equals it.
- Stopping: SIGINT, SIGTERM and SIGHUP end the recording; messages already received are
  taken, the bag is closed (metadata.yaml written), exit code 0. rclpy's own signal handling
  is off (it would shut the context down under running callbacks): the handlers only set a
  flag that the spin loop reads at least every 0.1 s (the discovery timer wakes it), so a
  second signal during the close changes nothing, and after the close they are ignored to
  the end (the interpreter's finalisation puts the default handlers back, which a late
  signal would end with -2). An output directory that exists already is
  refused with exit code 2 (`ros2 bag record` refuses it too).

What differs:

- Subscription depth: keep last `SUBSCRIPTION_DEPTH` (1000) instead of rosbag2's 10, because
  a Python callback is slower than rosbag2's C++ one and a burst must not drop messages.
- rosbags names the file `DIR/<name>.mcap` (rosbag2: `<name>_0.mcap`) and writes
  `ros_distro: rosbags`; no file splitting, no compression, no snapshot mode, no services, no
  `/events/write_split` publisher, no pause/resume or record services, no QoS overrides.
- Definitions come from our typestore (rosbags' Jazzy types + nao_lola + ismpc), not from the
  .msg files of the installed packages; a publisher whose type hash differs from the
  typestore's is warned about (the bag then stores the publishers' hash, as rosbag2 does).
- A topic whose publishers' QoS changes after subscribing keeps its first subscription (as
  rosbag2) but is not warned about.
- On a stop, the messages already in the readers are taken (at most `DRAIN_LIMIT` of wall
  time) before the close, so a publisher that saw its reliable samples acknowledged finds them
  all in the bag.
- SIGKILL leaves an MCAP without its summary and no metadata.yaml.

Like `ros2 bag record -a`, it records /rosout and /parameter_events (its own log lines too)
unless the exclude regex names them. Cost (2 vCPUs, machine shared): 20-37 % of one core for
20 topics at 80-100 Hz (1600-2000 messages/s), nearly all of it rclpy's executor; 1.4 % idle.
"""

import argparse
from collections.abc import Iterable, Sequence
from pathlib import Path
import re
import signal
import sys
import time

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

NODE_NAME = 'ismpc_recorder'
DEFAULT_EXCLUDE = '^/clock$'
DISCOVERY_PERIOD = 0.1  # [s] rosbag2's default topic_polling_interval
SUBSCRIPTION_DEPTH = 1000  # keep last; rosbag2 uses 10 (see the module docstring)
DRAIN_LIMIT = 2.0  # [s] of wall time spent at most taking the already received messages
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
EXIT_OUTPUT_EXISTS = 2

# rmw's policy enums (rmw/types.h) have the values of rosbags' enums; rclpy's are IntEnums.
_HISTORY = {policy.value: policy for policy in QosHistory}
_RELIABILITY = {policy.value: policy for policy in QosReliability}
_DURABILITY = {policy.value: policy for policy in QosDurability}
_LIVELINESS = {policy.value: policy for policy in QosLiveliness}


def split_type_name(name: str) -> tuple[str, str, str]:
    """'pkg/msg/Name' -> ('pkg', 'msg', 'Name').

    Raises:
        ValueError: not of that form (three non-empty parts, the middle one 'msg').
    """
    parts = name.split('/')
    if len(parts) != 3 or not all(parts) or parts[1] != 'msg':
        raise ValueError(f'not a message type name: {name!r} (expected pkg/msg/Name)')
    return parts[0], parts[1], parts[2]


def topic_is_hidden(topic: str) -> bool:
    """Whether a name token starts with '_' (rclpy's and rosbag2's definition)."""
    return any(token.startswith('_') for token in topic.split('/') if token)


def request_policies(offers: Iterable) -> tuple[bool, bool]:
    """(reliable, transient_local) of the subscription that connects to all `offers`.

    rosbag2's `adapt_request_to_offers`: reliable only if every publisher offers reliable,
    transient local only if every publisher offers it. No publisher: (True, False), rosbag2's
    default profile (reliable, volatile).

    Args:
        offers: the publishers' QoS profiles (anything with integer-valued `reliability` and
            `durability` in rmw's numbering: rclpy's QoSProfile, rosbags' Qos).
    """
    offers = list(offers)
    if not offers:
        return True, False
    reliable = all(_policy_value(q.reliability) == QosReliability.RELIABLE.value for q in offers)
    transient = all(_policy_value(q.durability) == QosDurability.TRANSIENT_LOCAL.value
                    for q in offers)
    return reliable, transient


def stored_qos(profile) -> Qos:
    """A publisher's offered QoS as metadata.yaml stores it (rosbags' `Qos`).

    Args:
        profile: rclpy's QoSProfile (or anything with its attribute names; durations have
            `.nanoseconds`, policies are rmw's integers).
    """
    return Qos(
        history=_HISTORY.get(_policy_value(profile.history), QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=_RELIABILITY.get(_policy_value(profile.reliability),
                                     QosReliability.UNKNOWN),
        durability=_DURABILITY.get(_policy_value(profile.durability), QosDurability.UNKNOWN),
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness=_LIVELINESS.get(_policy_value(profile.liveliness), QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def agreed_type_hash(hashes: Iterable[str]) -> str:
    """The type description hash all publishers report ('' if they disagree or give none).

    As rosbag2's `type_description_hash_for_topic`: empty hashes are ignored.
    """
    found = {h for h in hashes if h}
    return found.pop() if len(found) == 1 else ''


def _policy_value(policy) -> int:
    return int(getattr(policy, 'value', policy))


def _qos_time(duration) -> QosTime:
    """A duration as rmw_time_t (infinite, 2**63 - 1 ns, is 9223372036 s 854775807 ns)."""
    seconds, nanoseconds = divmod(int(duration.nanoseconds), 1_000_000_000)
    return QosTime(sec=seconds, nsec=nanoseconds)


class TopicRecorder:
    """Discovers topics on an rclpy node and records them to a `BagRecorder`.

    Everything runs in the node's executor thread: the discovery timer, the subscription
    callbacks and `close`, so the bag needs no lock.
    """

    def __init__(self, node, bag, typestore, exclude_regex: str = DEFAULT_EXCLUDE,
                 depth: int = SUBSCRIPTION_DEPTH, message_info: bool = True):
        """Start discovering (the first poll runs at once).

        Args:
            node: an rclpy Node (its clock stamps the messages under use_sim_time).
            bag: an open `BagRecorder`.
            typestore: the bag's typestore; a type it lacks (not in `fielddefs`) is skipped.
            exclude_regex: topics matched by it (`re.search`) are not recorded.
            depth: the subscriptions' keep-last depth.
            message_info: take the rmw's message info (receive and source timestamps) with
                each message; rclpy's EventsExecutor cannot pass it (SystemError), so without
                it the node clock stamps the message and the MCAP publish time is the log
                time.

        Raises:
            re.error: the regex does not compile.
        """
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self._node = node
        self._bag = bag
        self._exclude = re.compile(exclude_regex) if exclude_regex else None
        self._typestore = typestore
        self._logger = node.get_logger()
        self._clock = node.get_clock()
        self._sim_time = bool(node.get_parameter('use_sim_time').value)
        self._clock_started = not self._sim_time
        self._subscriptions: dict[str, object] = {}
        self._refused: set[str] = set()  # topics never to look at again (warned once)
        self._warned_types: set[str] = set()
        self._qos_classes = (QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy)
        self._depth = int(depth)
        self._message_info = bool(message_info)
        if self._sim_time:
            self._logger.info('use_sim_time set, waiting for /clock before starting recording...')
        self._timer = node.create_timer(DISCOVERY_PERIOD, self.discover,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    @property
    def message_count(self) -> int:
        """Messages recorded so far, all topics."""
        return sum(self._bag.message_counts.values())

    def discover(self) -> None:
        """Subscribe to the topics that appeared since the last poll (the timer's callback)."""
        if not self._clock_started:
            if self._clock.now().nanoseconds == 0:
                return
            self._clock_started = True
            self._logger.info('Sim time /clock found, starting recording.')
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self._refused:
                continue
            if len(set(types)) != 1:
                self._refuse(topic, f"Topic '{topic}' has more than one type associated. Only "
                                    'topics with one type are supported')
                continue
            if (self._exclude is not None and self._exclude.search(topic)) or \
                    topic_is_hidden(topic):
                self._refused.add(topic)
                continue
            self._subscribe(topic, types[0])

    def _subscribe(self, topic: str, type_name: str) -> None:
        publishers = self._node.get_publishers_info_by_topic(topic)
        if not publishers:
            return  # unpublished: rosbag2 takes it once a publisher appears
        msg_class = self._message_class(topic, type_name)
        if msg_class is None:
            return
        offers = [info.qos_profile for info in publishers]
        hashes = [str(info.topic_type_hash) for info in publishers]
        type_hash = agreed_type_hash(hashes)
        own_hash = self._typestore.hash_rihs01(type_name)
        if type_hash and type_hash != own_hash:
            self._logger.warning(
                f"Topic '{topic}': the publishers' type hash {type_hash} differs from the "
                f"typestore's {own_hash} for '{type_name}'; its stored definition may not "
                'describe the recorded bytes')
        self._bag.add_topic(topic, type_name, [stored_qos(q) for q in offers],
                            type_hash=type_hash or own_hash)
        channel = self._bag.channel(topic)
        QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy = self._qos_classes
        reliable, transient = request_policies(offers)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self._depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                        else DurabilityPolicy.VOLATILE))
        if any(_policy_value(q.reliability) == ReliabilityPolicy.RELIABLE.value
               for q in offers) and not reliable:
            self._logger.warning(
                f"Some, but not all, publishers on topic '{topic}' are offering reliable. "
                'Falling back to best effort as it will connect to all publishers.')
        self._subscriptions[topic] = self._node.create_subscription(
            msg_class, topic, self._callback(channel), qos, raw=True)
        self._logger.info(f"Subscribed to topic '{topic}'")

    def _message_class(self, topic: str, type_name: str):
        """The rosidl class of a type the typestore knows too; None (warned once) otherwise."""
        import importlib

        reason = None
        try:
            package, _, name = split_type_name(type_name)
            msg_class = getattr(importlib.import_module(f'{package}.msg'), name)
        except (ValueError, ImportError, AttributeError) as exc:
            reason = f'cannot import it: {exc}'
        else:
            if type_name not in self._typestore.fielddefs:
                reason = 'the typestore cannot describe it'
        if reason is None:
            return msg_class
        self._refused.add(topic)
        if type_name not in self._warned_types:
            self._warned_types.add(type_name)
            self._logger.warning(f"Topic '{topic}' has unknown type '{type_name}' . Only "
                                 f'topics with known type are supported. Reason: {reason}')
        return None

    def _refuse(self, topic: str, message: str) -> None:
        self._refused.add(topic)
        self._logger.error(message)

    def _callback(self, channel):
        """The raw subscription's callback for one recorded topic (the hot path)."""
        append = self._bag.append
        if not self._message_info:
            now = self._clock.now

            def record_node_time(data):
                append(channel, now().nanoseconds, data)
            return record_node_time
        if self._sim_time:
            now = self._clock.now

            def record_sim_time(data, info):
                append(channel, now().nanoseconds, data, info['source_timestamp'])
            return record_sim_time

        def record_system_time(data, info):
            append(channel, info['received_timestamp'], data, info['source_timestamp'])
        return record_system_time

    def close(self) -> None:
        """Stop discovering and drop the subscriptions (the bag stays open)."""
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
        for subscription in self._subscriptions.values():
            self._node.destroy_subscription(subscription)
        self._subscriptions.clear()


class StopRequest:
    """Set by SIGINT / SIGTERM / SIGHUP; the handlers do nothing else (safe during close)."""

    def __init__(self):
        self.signal = None

    def __bool__(self) -> bool:
        return self.signal is not None

    def handle(self, signum, _frame) -> None:
        if self.signal is None:
            self.signal = signum

    def install(self, signals: Sequence[int] = STOP_SIGNALS) -> None:
        for signum in signals:
            signal.signal(signum, self.handle)


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """The recorder's own arguments (the --ros-args sections are rclpy's).

    Raises:
        SystemExit: bad arguments (code 2, argparse's message).
    """
    own, ros_section = [], False
    for arg in argv:  # rcl's rule: --ros-args ... up to '--' or the end
        if arg == '--ros-args':
            ros_section = True
        elif ros_section and arg == '--':
            ros_section = False
        elif not ros_section:
            own.append(arg)
    parser = argparse.ArgumentParser(
        prog='python -m ismpc_ros.ros.recorder',
        description="record every topic to a rosbag2 directory (MCAP, metadata version 9), as "
                    "'ros2 bag record --all-topics --storage mcap' would")
    parser.add_argument('-o', '--output', type=Path, required=True,
                        help='bag directory to create (must not exist)')
    parser.add_argument('--exclude-regex', default=DEFAULT_EXCLUDE,
                        help=f'topics not to record (re.search; default {DEFAULT_EXCLUDE!r})')
    parser.add_argument('--use-sim-time', action='store_true',
                        help="stamp with /clock (as -p use_sim_time:=true; ros2 bag record's "
                             'flag of that name)')
    parser.add_argument('--depth', type=int, default=SUBSCRIPTION_DEPTH,
                        help='keep-last depth of the subscriptions '
                             f'(default {SUBSCRIPTION_DEPTH})')
    args = parser.parse_args(own)
    try:
        re.compile(args.exclude_regex)
    except re.error as exc:
        parser.error(f'--exclude-regex does not compile: {exc}')
    if args.depth < 1:
        parser.error('--depth must be at least 1')
    return args


def _spin_until(executor, stop: StopRequest, recorder: TopicRecorder) -> None:
    """Spin until a stop is requested, then take what has been received already."""
    while not stop:
        executor.spin_once(timeout_sec=DISCOVERY_PERIOD)
    # Take the messages waiting in the readers: until a few spins in a row record nothing.
    deadline = time.monotonic() + DRAIN_LIMIT
    idle, count = 0, recorder.message_count
    while idle < 5 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.0)
        idle, count = (idle + 1, count) if recorder.message_count == count else \
            (0, recorder.message_count)


def main(argv: Sequence[str] | None = None) -> int:
    """Record until SIGINT / SIGTERM / SIGHUP; 0 when the bag was closed, 2: output exists."""
    argv = list(sys.argv[1:] if argv is None else argv)
    stop = StopRequest()
    stop.install()
    args = parse_arguments(argv)
    if args.output.exists():
        print(f"error: output folder '{args.output}' already exists; choose a new one",
              file=sys.stderr)
        return EXIT_OUTPUT_EXISTS

    from ismpc_ros.wire import ros_env
    ros_env.activate()  # the suite's messages of `ismpc ros-build`, if built and not sourced

    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from ismpc_ros.runtime.recorder import BagRecorder, RecorderError
    from ismpc_ros.wire.typestore import build_typestore

    typestore = build_typestore()
    try:
        bag = BagRecorder(args.output, typestore)
    except RecorderError as exc:  # created meanwhile
        print(f'error: {exc}', file=sys.stderr)
        return EXIT_OUTPUT_EXISTS
    cpu_start, wall_start = time.process_time(), time.monotonic()
    context = rclpy.Context()
    node = recorder = None
    try:
        rclpy.init(args=['ros_recorder', *argv], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        overrides = [Parameter('use_sim_time', value=True)] if args.use_sim_time else []
        node = rclpy.create_node(NODE_NAME, context=context, parameter_overrides=overrides)
        from ismpc_ros.ros.adapter import make_executor
        executor = make_executor(context)  # $ISMPC_EXECUTOR, as the nodes'
        executor.add_node(node)
        recorder = TopicRecorder(node, bag, typestore, args.exclude_regex, args.depth,
                                 message_info=isinstance(executor, rclpy.executors.Executor))
        node.get_logger().info(f"Recording to '{args.output}'")
        _spin_until(executor, stop, recorder)
    finally:
        if recorder is not None:
            recorder.close()
        bag.close()
        if node is not None:
            counts = bag.message_counts
            node.get_logger().info(
                f'Recording stopped ({_signal_name(stop.signal)}): {sum(counts.values())} '
                f'messages on {len(counts)} topics in {args.output}; CPU '
                f'{time.process_time() - cpu_start:.2f} s over '
                f'{time.monotonic() - wall_start:.2f} s')
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        if stop:  # the bag is closed: a later signal (a ^C to the group, then the walk's own)
            for signum in STOP_SIGNALS:  # must not kill the interpreter's finalisation
                signal.signal(signum, signal.SIG_IGN)
    return 0


def _signal_name(signum) -> str:
    return signal.Signals(signum).name if signum is not None else 'no signal'


if __name__ == '__main__':
    sys.exit(main())
