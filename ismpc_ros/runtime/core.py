"""The standalone runtime: rclpy's node API in one process, on a simulated clock.

A `Runtime` owns the simulated clock, the topic graph, the timers and (optionally) a rosbag2
recorder. Its nodes (`Runtime.create_node`) offer the subset of `rclpy.node.Node` that the
suite's nodes use, so the same node classes run here and under rclpy.

Scheduling is deterministic: time jumps to the earliest timer deadline (ties: creation order),
each due timer fires, and after every callback the messages it published are delivered in
publication order (a subscription keeps at most its QoS depth, like keep-last) before anything
else runs. Subscribers receive deserialised copies, as between ROS processes: a message is
serialised once (`msgs.serializer`; a publisher may also give its CDR bytes, as rclpy's publish
takes them), the same immutable bytes go to the bag and to every subscriber's queue, and each
delivery deserialises its own message from them. Nothing waits on
the wall clock: a run goes as fast as its callbacks compute.

A node can be stalled (`Runtime.stall`), as a process stopped by the scheduler, a page fault
storm or SIGSTOP stalls it, deterministically: for the stall's length its timers do not fire
and its subscriptions deliver nothing, while every other node (the physics too) goes on.
Messages queue meanwhile as the subscription's QoS depth allows (keep-last: the oldest are
dropped). When the stall ends each of its timers fires once (the periods it missed are not
made up: as an rcl timer that is late, it fires once and then keeps its phase), before the queued
messages are delivered, as rclpy's executor takes ready timers before subscriptions.

Services (`Node.create_service`, `Node.create_client`) too: a request sent with
`Client.call_async` is served after the current callback, in turn with the messages published
before it (the server's callback gets a deserialised copy of the request and a new response to
fill, as rclpy's; the client's future gets a deserialised copy of that response);
`Client.call` serves it at once and returns the response (no simulated time passes; unlike
rclpy's, it may be called inside a callback). A stalled server holds an asynchronous request
until its stall ends, as its messages. Service types come from `msgs.service`.
"""

import collections
import heapq
import itertools
import time as _walltime

import numpy as np

from ismpc_core.errors import IsmpcError
from ismpc_ros.runtime.log import RuntimeLogger
from ismpc_ros.runtime.names import normalize_namespace, resolve_topic_name, validate_node_name
from ismpc_ros.runtime.parameters import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    Parameter,
    ParameterAlreadyDeclaredException,
    ParameterNotDeclaredException,
    range_violation,
    set_result,
)
from ismpc_ros.runtime.recorder import BagRecorder, offered_qos
from ismpc_ros.runtime.time import Clock, Time
from ismpc_ros.wire import msgs

CLOCK_TOPIC = '/clock'
_NS = 1_000_000_000


class GraphError(IsmpcError):
    """Inconsistent graph: two types on one topic, a destroyed entity used, ..."""


def qos_depth(qos_profile) -> int:
    """The history depth of an rclpy-style QoS argument (an int or an object with `.depth`).

    Raises:
        GraphError: not a positive depth.
    """
    depth = getattr(qos_profile, 'depth', qos_profile)
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise GraphError(f'QoS depth must be a positive int, got {qos_profile!r}')
    return depth


def is_transient_local(qos_profile) -> bool:
    """Whether an rclpy-style QoS argument asks for transient-local durability (rclpy's
    `DurabilityPolicy.TRANSIENT_LOCAL`, or anything whose `durability` is named so)."""
    durability = getattr(qos_profile, 'durability', None)
    return str(getattr(durability, 'name', durability)).lower() == 'transient_local'


class _Topic:
    def __init__(self, name: str, msgtype: str, msg_class: type):
        self.name = name
        self.msgtype = msgtype
        self.msg_class = msg_class  # messages of this class need no type-name check
        self.serialize = msgs.serializer(msgtype)
        self.bag = None  # the recorder's channel handle once the topic is recorded
        self.publishers: list[Publisher] = []
        self.subscriptions: list[Subscription] = []
        self.message_count = 0


class Publisher:
    """Returned by `Node.create_publisher`."""

    def __init__(self, runtime: 'Runtime', node: 'Node', topic: _Topic, msg_type: type,
                 depth: int):
        self._runtime = runtime
        self._node = node
        self._topic = topic
        self.msg_type = msg_type
        self.qos_depth = depth
        self.transient_local = False
        self._destroyed = False

    @property
    def topic_name(self) -> str:
        """The resolved topic name."""
        return self._topic.name

    def get_subscription_count(self) -> int:
        """Number of live subscriptions on the topic."""
        return len(self._topic.subscriptions)

    def publish(self, msg) -> None:
        """Publish a message, or its CDR bytes as rclpy's `publish` takes them (delivered after
        the current callback returns; the bag gets the bytes as they are).

        Raises:
            GraphError: the publisher was destroyed.
            MessageTypeError: the message is not of the topic's type.
        """
        if self._destroyed:
            raise GraphError(f'publisher of {self.topic_name} was destroyed')
        self._runtime._publish(self._topic, msg)

    def destroy(self) -> None:
        """Remove the publisher from the graph."""
        if not self._destroyed:
            self._destroyed = True
            self._topic.publishers.remove(self)


class Subscription:
    """Returned by `Node.create_subscription`."""

    def __init__(self, topic: _Topic, msg_type: type, callback, depth: int, raw: bool = False):
        self._topic = topic
        self.msg_type = msg_type
        self.callback = callback
        # raw (rclpy's raw=True): the callback gets the CDR bytes, deserialised when it wants
        self.deserialize = bytes if raw else msgs.deserializer(msg_type)
        self.queue: collections.deque = collections.deque(maxlen=depth)
        self._destroyed = False
        self.node = None  # the node that created it

    @property
    def topic_name(self) -> str:
        """The resolved topic name."""
        return self._topic.name

    def destroy(self) -> None:
        """Remove the subscription from the graph (queued messages are dropped)."""
        if not self._destroyed:
            self._destroyed = True
            self.queue.clear()
            self._topic.subscriptions.remove(self)


class Timer:
    """Returned by `Node.create_timer`: fires every period on the simulated clock."""

    def __init__(self, runtime: 'Runtime', period_ns: int, callback, seq: int):
        self._runtime = runtime
        self.timer_period_ns = period_ns
        self.callback = callback
        self.seq = seq
        self.next_call_ns = runtime.now_ns + period_ns
        self._canceled = False
        self._destroyed = False
        self._generation = 0  # heap entries of older generations are stale
        self.node = None  # the node that created it (None: the runtime's own)
        self.grid_ns = None  # a call held by a stall: the deadline it had

    def cancel(self) -> None:
        """Stop firing until `reset`."""
        self._canceled = True

    def is_canceled(self) -> bool:
        """Whether the timer is canceled."""
        return self._canceled

    def reset(self) -> None:
        """Restart: the next call is one period from now."""
        self._canceled = False
        self.next_call_ns = self._runtime.now_ns + self.timer_period_ns
        self._runtime._schedule(self)

    def time_until_next_call(self) -> int | None:
        """Nanoseconds to the next call (None when canceled)."""
        return None if self._canceled else self.next_call_ns - self._runtime.now_ns

    def destroy(self) -> None:
        """Remove the timer."""
        self._destroyed = True
        self._canceled = True


class Future:
    """The result of `Client.call_async` (rclpy's `Future`, the part the suite uses)."""

    def __init__(self):
        self._result = None
        self._done = False
        self._callbacks = []

    def done(self) -> bool:
        """Whether the response has arrived."""
        return self._done

    def result(self):
        """The response (None before it arrived)."""
        return self._result

    def add_done_callback(self, callback) -> None:
        """`callback(future)` once the response has arrived (at once if it has)."""
        if self._done:
            callback(self)
        else:
            self._callbacks.append(callback)

    def set_result(self, result) -> None:
        self._result = result
        self._done = True
        for callback in self._callbacks:
            callback(self)
        self._callbacks.clear()


class Service:
    """Returned by `Node.create_service`."""

    def __init__(self, runtime: 'Runtime', name: str, srv_type: type, callback):
        self._runtime = runtime
        self.service_name = name
        self.srv_type = srv_type
        self.srv_name = msgs.service_type_name(srv_type)
        self.callback = callback
        self.node = None  # the node that created it
        self._request_reader = msgs.deserializer(srv_type.Request)
        self._destroyed = False

    def _serve(self, request_bytes, response_type: type):
        """The server's callback on a copy of the request; the response as the client's copy."""
        request = self._request_reader(request_bytes)
        response = self.callback(request, self.srv_type.Response())
        if response is None or msgs.type_name(response) != msgs.type_name(response_type):
            raise GraphError(f'service {self.service_name}: the callback must return the '
                             f'response ({self.srv_name} Response), got {response!r}')
        return msgs.deserialize(msgs.serialize(response), response_type)

    def destroy(self) -> None:
        """Remove the service from the graph."""
        if not self._destroyed:
            self._destroyed = True
            if self._runtime._services.get(self.service_name) is self:
                del self._runtime._services[self.service_name]


class _PendingCall:
    """A request on its way (in the runtime's ready queue, as a subscription is)."""

    def __init__(self, client: 'Client', data, future: Future, server_node):
        self.queue = collections.deque([data])
        self._client = client
        self._future = future
        self.node = server_node  # a stalled server holds the request (`Runtime.stall`)
        self.deserialize = bytes  # the server reads the bytes itself

    def callback(self, data) -> None:
        service = self._client._runtime._services.get(self._client.srv_name)
        if service is None:  # destroyed meanwhile: never answered, as under rclpy
            return
        self._future.set_result(self._client._answer(service, data))


class Client:
    """Returned by `Node.create_client`."""

    def __init__(self, runtime: 'Runtime', name: str, srv_type: type):
        self._runtime = runtime
        self.srv_name = name
        self.srv_type = srv_type
        self._type_name = msgs.service_type_name(srv_type)
        self._destroyed = False

    def service_is_ready(self) -> bool:
        """Whether a service of that name exists."""
        return self.srv_name in self._runtime._services

    def wait_for_service(self, timeout_sec: float | None = None) -> bool:
        """`service_is_ready()` (nothing can appear while the runtime waits)."""
        del timeout_sec
        return self.service_is_ready()

    def _service(self) -> Service:
        if self._destroyed:
            raise GraphError(f'client of {self.srv_name} was destroyed')
        service = self._runtime._services.get(self.srv_name)
        if service is None:
            raise GraphError(f'no service {self.srv_name}')
        return service

    def _answer(self, service: Service, data):
        if service.srv_name != self._type_name:
            raise GraphError(f'service {self.srv_name} is a {service.srv_name}, the client a '
                             f'{self._type_name}')
        return service._serve(data, self.srv_type.Response)

    def call(self, request, timeout_sec: float | None = None):
        """Serve the request now and return the response (module docstring).

        Raises:
            GraphError: no such service, another service type, or a callback that returns
                no response.
        """
        del timeout_sec
        service = self._service()
        return self._answer(service, msgs.serialize(request))

    def call_async(self, request) -> Future:
        """Send the request; it is served after the current callback (module docstring).

        Raises:
            GraphError: no such service (a request to nobody would never be answered).
        """
        service = self._service()
        future = Future()
        self._runtime._ready.append(_PendingCall(self, msgs.serialize(request), future,
                                                 service.node))
        return future

    def destroy(self) -> None:
        """Remove the client."""
        self._destroyed = True


class Node:
    """A node of the runtime: the subset of `rclpy.node.Node` the suite uses.

    Create it with `Runtime.create_node`. Every node runs on the runtime's simulated clock,
    whatever its `use_sim_time` parameter says (the runtime has no other clock).
    """

    def __init__(self, runtime: 'Runtime', node_name: str, namespace: str,
                 parameter_overrides: dict | None):
        self._runtime = runtime
        self._name = validate_node_name(node_name)
        self._namespace = normalize_namespace(namespace)
        self._overrides = dict(parameter_overrides or {})
        self._parameters: dict[str, Parameter] = {}
        self._descriptors: dict[str, object] = {}
        self._callbacks: list = []
        self._publishers: list[Publisher] = []
        self._subscriptions: list[Subscription] = []
        self._timers: list[Timer] = []
        self._services: list[Service] = []
        self._clients: list[Client] = []
        self._clock = Clock(lambda: runtime.now_ns)
        logger_name = '.'.join([t for t in self._namespace.split('/') if t] + [self._name])
        self._logger = RuntimeLogger(logger_name, lambda: runtime.now_ns)
        self._destroyed = False
        self.declare_parameter('use_sim_time', True)

    # --- identity ---------------------------------------------------------------------------
    def get_name(self) -> str:
        """The node name."""
        return self._name

    def get_namespace(self) -> str:
        """The node namespace ('/' for none)."""
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        """'/namespace/name'."""
        return self._namespace.rstrip('/') + '/' + self._name

    def get_clock(self) -> Clock:
        """The node clock (simulated time)."""
        return self._clock

    def get_logger(self) -> RuntimeLogger:
        """The node logger."""
        return self._logger

    def resolve_topic_name(self, topic: str) -> str:
        """The fully qualified name of a topic for this node."""
        return resolve_topic_name(topic, self._namespace, self._name)

    # --- graph ------------------------------------------------------------------------------
    def create_publisher(self, msg_type: type, topic: str, qos_profile, **_kwargs) -> Publisher:
        """Advertise a topic (relative names join the node namespace).

        Raises:
            GraphError: the topic exists with another type, or the QoS is invalid.
        """
        self._check_alive()
        entity = self._runtime._topic(self.resolve_topic_name(topic), msg_type)
        publisher = Publisher(self._runtime, self, entity, msg_type, qos_depth(qos_profile))
        publisher.transient_local = is_transient_local(qos_profile)  # recorded as offered
        entity.publishers.append(publisher)
        self._publishers.append(publisher)
        self._runtime._on_advertise(entity, publisher)
        return publisher

    def create_subscription(self, msg_type: type, topic: str, callback, qos_profile,
                            *, raw: bool = False, **_kwargs) -> Subscription:
        """Subscribe to a topic; `callback(msg)` runs after each publishing callback.

        With `raw` (as rclpy's), `callback` gets the message's CDR bytes (`msgs.deserialize`
        reads them).

        Raises:
            GraphError: the topic exists with another type, or the QoS is invalid.
        """
        self._check_alive()
        entity = self._runtime._topic(self.resolve_topic_name(topic), msg_type)
        subscription = Subscription(entity, msg_type, callback, qos_depth(qos_profile), raw)
        subscription.node = self
        entity.subscriptions.append(subscription)
        self._subscriptions.append(subscription)
        return subscription

    def create_timer(self, timer_period_sec: float, callback, callback_group=None, clock=None,
                     autostart: bool = True) -> Timer:
        """Call `callback()` every period of simulated time, first one period from now.

        Raises:
            GraphError: the period is not positive.
        """
        del callback_group, clock
        self._check_alive()
        period_ns = int(round(float(timer_period_sec) * _NS))
        if period_ns <= 0:
            raise GraphError(f'timer period must be positive, got {timer_period_sec} s')
        timer = Timer(self._runtime, period_ns, callback, next(self._runtime._seq))
        timer.node = self
        self._timers.append(timer)
        if autostart:
            self._runtime._schedule(timer)
        else:
            timer.cancel()
        return timer

    def create_service(self, srv_type: type, srv_name: str, callback, **_kwargs) -> Service:
        """Offer a service (`callback(request, response) -> response`, as rclpy's); `~/name`
        is private to the node.

        Raises:
            GraphError: a service of that name exists already.
        """
        self._check_alive()
        name = self.resolve_topic_name(srv_name)
        if name in self._runtime._services:
            raise GraphError(f'a service named {name} exists already')
        service = Service(self._runtime, name, srv_type, callback)
        service.node = self
        self._runtime._services[name] = service
        self._services.append(service)
        return service

    def create_client(self, srv_type: type, srv_name: str, **_kwargs) -> Client:
        """A client of a service (which may not exist yet)."""
        self._check_alive()
        client = Client(self._runtime, self.resolve_topic_name(srv_name), srv_type)
        self._clients.append(client)
        return client

    def destroy_service(self, service: Service) -> bool:
        """Destroy one of this node's services."""
        service.destroy()
        return True

    def destroy_client(self, client: Client) -> bool:
        """Destroy one of this node's clients."""
        client.destroy()
        return True

    def get_service_names_and_types(self) -> list[tuple[str, list[str]]]:
        """[(service, [type])] of the whole graph, sorted by name."""
        return self._runtime.service_names_and_types()

    def destroy_publisher(self, publisher: Publisher) -> bool:
        """Destroy one of this node's publishers."""
        publisher.destroy()
        return True

    def destroy_subscription(self, subscription: Subscription) -> bool:
        """Destroy one of this node's subscriptions."""
        subscription.destroy()
        return True

    def destroy_timer(self, timer: Timer) -> bool:
        """Destroy one of this node's timers."""
        timer.destroy()
        return True

    def get_topic_names_and_types(self) -> list[tuple[str, list[str]]]:
        """[(topic, [type])] of the whole graph, sorted by name."""
        return self._runtime.topic_names_and_types()

    def destroy_node(self) -> None:
        """Destroy every entity of the node; the node is unusable afterwards."""
        if self._destroyed:
            return
        for entity in (self._publishers + self._subscriptions + self._timers + self._services
                       + self._clients):
            entity.destroy()
        self._destroyed = True
        self._runtime._forget(self)

    def _check_alive(self) -> None:
        if self._destroyed:
            raise GraphError(f'node {self.get_fully_qualified_name()} was destroyed')

    # --- parameters -------------------------------------------------------------------------
    def declare_parameter(self, name: str, value=None, descriptor=None,
                          ignore_override: bool = False) -> Parameter:
        """Declare a parameter; an override given at node creation replaces the default.

        The type is that of the default (no dynamic typing); the descriptor's range bounds the
        value; on-set-parameters callbacks are consulted, as in rclpy.

        Raises:
            ParameterAlreadyDeclaredException: declared before.
            InvalidParameterTypeException: the override's type differs from the default's.
            InvalidParameterValueException: out of range, or a callback rejected it.
        """
        if name in self._parameters:
            raise ParameterAlreadyDeclaredException(f'parameter {name!r} already declared')
        if descriptor is None:
            descriptor = msgs.get('rcl_interfaces/msg/ParameterDescriptor')()
        declared_type = Parameter.Type.from_parameter_value(value)
        if not ignore_override and name in self._overrides:
            value = self._overrides[name]
        parameter = Parameter(name, value=value)
        if declared_type != Parameter.Type.NOT_SET and parameter.type_ != declared_type:
            raise InvalidParameterTypeException(
                f'{self.get_fully_qualified_name()}: parameter {name!r} is of type '
                f'{declared_type.name}, got {parameter.value!r} ({parameter.type_.name})')
        reason = range_violation(name, parameter.value, descriptor) or self._ask_callbacks(
            [parameter])
        if reason:
            raise InvalidParameterValueException(f'{self.get_fully_qualified_name()}: {reason}')
        descriptor.name = name
        descriptor.type = int(declared_type)
        self._descriptors[name] = descriptor
        self._parameters[name] = parameter
        return parameter

    def declare_parameters(self, namespace: str, parameters) -> list[Parameter]:
        """Declare `(name, value[, descriptor])` tuples under `namespace.`."""
        prefix = f'{namespace}.' if namespace else ''
        return [self.declare_parameter(prefix + entry[0], *entry[1:]) for entry in parameters]

    def has_parameter(self, name: str) -> bool:
        """Whether the parameter is declared."""
        return name in self._parameters

    def get_parameter(self, name: str) -> Parameter:
        """A declared parameter.

        Raises:
            ParameterNotDeclaredException: not declared.
        """
        if name not in self._parameters:
            raise ParameterNotDeclaredException(
                f'{self.get_fully_qualified_name()}: parameter {name!r} not declared')
        return self._parameters[name]

    def get_parameters(self, names) -> list[Parameter]:
        """Several declared parameters."""
        return [self.get_parameter(name) for name in names]

    def describe_parameter(self, name: str):
        """The descriptor of a declared parameter."""
        self.get_parameter(name)
        return self._descriptors[name]

    def add_on_set_parameters_callback(self, callback) -> None:
        """`callback([Parameter]) -> SetParametersResult` vets every later change."""
        self._callbacks.append(callback)

    def remove_on_set_parameters_callback(self, callback) -> None:
        """Remove a callback added before."""
        self._callbacks.remove(callback)

    def set_parameters(self, parameter_list) -> list:
        """Set parameters one by one, as `ros2 param set` does; returns SetParametersResults.

        A change is refused (result unsuccessful, value kept) when the parameter is undeclared or
        read-only, of another type, out of range, or rejected by a callback.
        """
        results = []
        for parameter in parameter_list:
            reason = self._refusal(parameter)
            if reason:
                self._logger.warning(f'refused to set {parameter.name!r}: {reason}')
                results.append(set_result(False, reason))
                continue
            self._parameters[parameter.name] = parameter
            results.append(set_result(True))
        return results

    def _refusal(self, parameter: Parameter) -> str:
        if parameter.name not in self._parameters:
            return f'parameter {parameter.name!r} not declared'
        descriptor = self._descriptors[parameter.name]
        if descriptor.read_only:
            return f'Trying to set a read-only parameter: {parameter.name}.'
        declared = Parameter.Type(descriptor.type)
        if parameter.type_ != declared:
            return (f'parameter {parameter.name!r} is of type {declared.name}, got '
                    f'{parameter.value!r} ({parameter.type_.name})')
        return range_violation(parameter.name, parameter.value, descriptor) or \
            self._ask_callbacks([parameter])

    def _ask_callbacks(self, parameters) -> str:
        for callback in self._callbacks:
            result = callback(parameters)
            if not result.successful:
                return result.reason or 'rejected by the node'
        return ''


class Runtime:
    """One process, one simulated clock, many nodes (see the module docstring).

    Example::

        runtime = Runtime(record='out/bag')
        planner = GaitPlannerNode(runtime.create_node('gait_planner'))
        runtime.run(until=10.0)
        runtime.close()
    """

    def __init__(self, *, start_time: float = 0.0, seed: int = 0, record=None,
                 record_exclude: tuple[str, ...] = (CLOCK_TOPIC,),
                 stats_clock=_walltime.perf_counter):
        """Create a runtime.

        Args:
            start_time: initial simulated time [s].
            seed: seed of `rng`, for nodes or tools that need runtime-level randomness.
            record: a new bag directory to record every topic to (None: no recording).
            record_exclude: resolved topics never recorded.
            stats_clock: the clock of `stats` [s] (benchmarks on a loaded machine pass
                `time.thread_time`, the runtime thread's CPU time).
        """
        # the standalone runtime is the same with or without ROS installed: typestore messages
        # unless $ISMPC_MSG_BACKEND asks for rclpy's
        msgs.prefer_backend('rosbags')
        self.now_ns = int(round(start_time * _NS))
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self._seq = itertools.count()
        self._topics: dict[str, _Topic] = {}
        self._services: dict[str, Service] = {}
        self._nodes: list[Node] = []
        self._timer_heap: list[tuple[int, int, int, Timer]] = []
        self._ready: collections.deque = collections.deque()
        self._stop = False
        self._stalls: dict = {}  # node -> [(start_ns, end_ns)] (`stall`)
        self._held: dict = {}  # node -> subscriptions with messages held during its stall
        self._clock_cls = msgs.get('rosgraph_msgs/msg/Clock')
        self.recorder = (BagRecorder(record, msgs.typestore(), exclude=record_exclude)
                         if record is not None else None)
        if self.recorder is not None:
            self.recorder.defer_chunk_close = True  # closed between callbacks (_deliver)
        # Time spent in publish (serialise, record, enqueue) and delivery (deserialise), and
        # the number of published messages: the runtime's own overhead.
        self._stats_clock = stats_clock
        self.stats = {'publish_seconds': 0.0, 'deliver_seconds': 0.0, 'published': 0,
                      'delivered': 0, 'timer_calls': 0}

    @property
    def now(self) -> Time:
        """Current simulated time."""
        return Time.from_nanoseconds(self.now_ns)

    def create_node(self, node_name: str, *, namespace: str = '',
                    parameter_overrides: dict | None = None) -> Node:
        """A new node (`parameter_overrides` play the role of `--ros-args -p` / YAML)."""
        node = Node(self, node_name, namespace, parameter_overrides)
        fqn = node.get_fully_qualified_name()
        if any(n.get_fully_qualified_name() == fqn for n in self._nodes):
            raise GraphError(f'a node named {fqn} exists already')
        self._nodes.append(node)
        return node

    @property
    def nodes(self) -> list[Node]:
        """The live nodes, in creation order."""
        return list(self._nodes)

    def topic_names_and_types(self) -> list[tuple[str, list[str]]]:
        """[(topic, [type])], sorted by name."""
        return sorted((t.name, [t.msgtype]) for t in self._topics.values())

    def service_names_and_types(self) -> list[tuple[str, list[str]]]:
        """[(service, [type])], sorted by name."""
        return sorted((name, [s.srv_name]) for name, s in self._services.items())

    def topic_message_counts(self) -> dict[str, int]:
        """Messages published so far per resolved topic."""
        return {t.name: t.message_count for t in self._topics.values()}

    def stall(self, node_name: str, start: float, duration: float) -> None:
        """Stall a node from `start` [s] for `duration` [s] of simulated time (see the module
        docstring): no timer fires and nothing is delivered to it meanwhile; then its timers
        fire once each and the messages its queues kept are delivered.

        Args:
            node_name: the node's name or fully qualified name.

        Raises:
            GraphError: no such node, or a stall that is not in the future or not positive.
        """
        nodes = [n for n in self._nodes
                 if node_name in (n.get_name(), n.get_fully_qualified_name())]
        if len(nodes) != 1:
            raise GraphError(f'stall: no single node named {node_name!r}')
        start_ns, length_ns = int(round(start * _NS)), int(round(duration * _NS))
        if length_ns <= 0 or start_ns < self.now_ns:
            raise GraphError(f'stall: {duration} s from {start} s is not a future interval')
        node = nodes[0]
        self._stalls.setdefault(node, []).append((start_ns, start_ns + length_ns))
        wake = Timer(self, length_ns, None, next(self._seq))  # after the node's own timers

        def release():
            wake.cancel()  # once, at the stall's end
            for subscription in self._held.pop(node, ()):
                self._ready.extend([subscription] * len(subscription.queue))  # oldest first
        wake.callback = release
        wake.next_call_ns = start_ns + length_ns
        self._schedule(wake)

    def _stalled(self, node) -> bool:
        stalls = self._stalls.get(node)
        return bool(stalls) and any(a <= self.now_ns < b for a, b in stalls)

    def request_shutdown(self) -> None:
        """Stop `run` after the current callback (e.g. a node detected a fall)."""
        self._stop = True

    def run(self, *, until: float | None = None, duration: float | None = None) -> None:
        """Advance simulated time, firing timers and delivering messages.

        Args:
            until: absolute simulated time to stop at [s] (timers due at it still fire).
            duration: or, time to run from now [s].
        """
        if (until is None) == (duration is None):
            raise ValueError('give exactly one of until= and duration=')
        end_ns = (int(round(until * _NS)) if until is not None
                  else self.now_ns + int(round(duration * _NS)))
        self._stop = False
        self._deliver()
        while not self._stop:
            timer = self._next_timer(end_ns)
            if timer is None:
                break
            node = timer.node
            if node is not None and self._stalls and self._stalled(node):
                # a stalled node's timer fires once when the stall ends, then on its grid
                if timer.grid_ns is None:
                    timer.grid_ns = timer.next_call_ns
                timer.next_call_ns = max(b for a, b in self._stalls[node]
                                         if a <= self.now_ns < b)
                self._schedule(timer)
                continue
            if timer.grid_ns is not None:  # late: the next call is the grid's next after now
                period = timer.timer_period_ns
                timer.next_call_ns = timer.grid_ns + period * (
                    (self.now_ns - timer.grid_ns) // period)
                timer.grid_ns = None
            timer.next_call_ns += timer.timer_period_ns
            self._schedule(timer)
            self.stats['timer_calls'] += 1
            timer.callback()
            self._deliver()
        if not self._stop and end_ns > self.now_ns:
            self._advance(end_ns)
            self._deliver()

    def close(self) -> None:
        """Destroy all nodes and finish the bag (if recording)."""
        for node in list(self._nodes):
            node.destroy_node()
        if self.recorder is not None:
            self.recorder.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # --- internals --------------------------------------------------------------------------
    def _topic(self, name: str, msg_type: type) -> _Topic:
        msgtype = msgs.type_name(msg_type)
        topic = self._topics.get(name)
        if topic is None:
            topic = self._topics[name] = _Topic(name, msgtype, msg_type)
        elif topic.msgtype != msgtype:
            raise GraphError(f'topic {name} has type {topic.msgtype}, not {msgtype}')
        return topic

    def _on_advertise(self, topic: _Topic, publisher: Publisher) -> None:
        if self.recorder is not None:
            self.recorder.add_topic(topic.name, topic.msgtype, offered_qos(
                publisher.qos_depth, transient_local=publisher.transient_local))
            topic.bag = self.recorder.channel(topic.name)

    def _forget(self, node: Node) -> None:
        self._nodes.remove(node)

    def _schedule(self, timer: Timer) -> None:
        timer._generation += 1
        heapq.heappush(self._timer_heap,
                       (timer.next_call_ns, timer.seq, timer._generation, timer))

    def _next_timer(self, end_ns: int) -> Timer | None:
        while self._timer_heap:
            deadline, _, generation, timer = self._timer_heap[0]
            if timer._canceled or generation != timer._generation:
                heapq.heappop(self._timer_heap)  # stale entry (canceled or reset)
                continue
            if deadline > end_ns:
                return None
            heapq.heappop(self._timer_heap)
            if deadline > self.now_ns:
                self._advance(deadline)
                self._deliver()  # /clock first, as a simulator's clock tick would be
            return timer
        return None

    def _advance(self, new_ns: int) -> None:
        self.now_ns = new_ns
        clock_topic = self._topics.get(CLOCK_TOPIC)
        if clock_topic is not None and clock_topic.subscriptions:
            message = self._clock_cls()
            message.clock = self.now.to_msg()
            self._publish(clock_topic, message)

    def _publish(self, topic: _Topic, msg) -> None:
        # Everything between the two clock reads is the runtime's cost of a publication:
        # type check, serialising once, recording those bytes, queueing them per subscriber.
        start = self._stats_clock()
        serialized = type(msg) is bytes  # (already CDR: rclpy's publish of serialized data)
        if not serialized and type(msg) is not topic.msg_class and \
                msgs.type_name(msg) != topic.msgtype:
            raise msgs.MessageTypeError(
                f'{topic.name} carries {topic.msgtype}, got {msgs.type_name(msg)}')
        topic.message_count += 1
        bag = topic.bag
        subscriptions = topic.subscriptions
        if subscriptions or bag is not None:
            # immutable bytes: shared by the bag and every queue
            data = msg if serialized else topic.serialize(msg)
            if bag is not None:
                self.recorder.append(bag, self.now_ns, data)
            ready = self._ready
            for subscription in subscriptions:
                subscription.queue.append(data)
                ready.append(subscription)
        stats = self.stats
        stats['published'] += 1
        stats['publish_seconds'] += self._stats_clock() - start

    def _deliver(self) -> None:
        ready, stats, clock, recorder = self._ready, self.stats, self._stats_clock, self.recorder
        if recorder is not None and recorder.chunk_full:
            recorder.flush()  # filled by the timer callback that just returned
        while ready and not self._stop:
            subscription = ready.popleft()
            queue = subscription.queue
            if not queue:
                continue  # dropped by keep-last, or the subscription was destroyed
            if self._stalls and self._stalled(subscription.node):
                held = self._held.setdefault(subscription.node, [])
                if subscription not in held:
                    held.append(subscription)
                continue  # kept in its queue (as deep as its QoS) until the stall ends
            start = clock()
            # a new message per subscriber: callbacks may change theirs
            message = subscription.deserialize(queue.popleft())
            stats['deliver_seconds'] += clock() - start
            stats['delivered'] += 1
            subscription.callback(message)
            if recorder is not None and recorder.chunk_full:
                recorder.flush()  # between callbacks: no node pays for the bag's I/O
