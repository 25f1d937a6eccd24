"""Fuzz test of every node's inputs, through the standalone runtime.

Each node of the suite runs alone in a runtime, with a fuzzer node that publishes on every topic
the node subscribes to and a monitor that checks every message the node publishes. The fuzzer's
messages are real ones, recorded from a short walk of the whole suite, replayed with their stamps
moved to the fuzzer's clock, and mutated by a seeded generator: NaN, +-inf and +-1e300 in a
field, sequences of the wrong length or empty, stamps duplicated, out of order, from the future
or ancient, bursts of several messages in one cycle, and silence. At every step:

- no exception escapes a callback (the runtime raises it out of `run`, failing the test);
- no published joint command is non-finite or outside the joint limits;
- every status is truthful: the planner says OK only when one of the state estimates it kept was
  usable (finite, fresh, not from the future, within the physical bounds), the estimator only
  publishes finite estimates stamped as the joint state it was made from, the whole-body node
  tracks (does not hold) only a usable reference.

`ISMPC_FUZZ_MESSAGES` sets the messages per topic (default 10,000, the issue's minimum); the
counts are printed (`pytest -s`) and the whole module takes about a minute here.
"""

import copy
import dataclasses
import math
import os

import numpy as np
import pytest

from ismpc_ros.nodes.gait_planner import GaitPlannerNode
from ismpc_ros.nodes.lip_plant import LipPlantNode
from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeNode
from ismpc_ros.nodes.state_estimator import StateEstimatorNode
from ismpc_ros.nodes.whole_body import WholeBodyNode
from ismpc_ros.runs.standalone import _planner_classes, build_suite
from ismpc_ros.runtime import Runtime
from ismpc_ros.suite import description
from ismpc_ros.wire import msgs
from ismpc_ros.wire.conversions import stamp_ns
from ismpc_sim_bridge import model as nao

MESSAGES = int(os.environ.get('ISMPC_FUZZ_MESSAGES', '10000'))  # per subscribed topic
BAD_FLOATS = (math.nan, math.inf, -math.inf, 1e300, -1e300)
FLOAT32_MAX = float(np.finfo(np.float32).max)  # what a float32 field holds instead of 1e300
_NS = 1_000_000_000

# every node with the topics it subscribes to (type) and the period of its input cycle [s]
NODES = {
    'state_estimator': (0.012, {'imu': 'sensor_msgs/msg/Imu',
                                'sensors/fsr': 'nao_lola_sensor_msgs/msg/FSR',
                                'joint_states': 'sensor_msgs/msg/JointState'}),
    'gait_planner': (0.01, {'cmd_vel': 'geometry_msgs/msg/Twist',
                            'walk/com_state': 'ismpc/msg/CoMState',
                            'odom': 'nav_msgs/msg/Odometry',
                            'sensors/angle': 'nao_lola_sensor_msgs/msg/Angle',
                            'walk/ready': 'std_msgs/msg/Bool'}),
    'whole_body': (0.012, {'joint_states': 'sensor_msgs/msg/JointState',
                           'walk/com_ref': 'ismpc/msg/CoMState',
                           'walk/footsteps': 'ismpc/msg/FootstepPlan',
                           'sensors/joint_stiffnesses':
                               'nao_lola_sensor_msgs/msg/JointStiffnesses',
                           'sensors/angle': 'nao_lola_sensor_msgs/msg/Angle',
                           'sensors/gyroscope': 'nao_lola_sensor_msgs/msg/Gyroscope'}),
    'lip_plant': (0.01, {'walk/zmp_ref': 'geometry_msgs/msg/PointStamped',
                         'walk/com_ref': 'ismpc/msg/CoMState',
                         'sim/push': 'ismpc/msg/Push'}),
    'nao_sim_bridge': (0.012, {
        'effectors/joint_positions': 'nao_lola_command_msgs/msg/JointPositions',
        'effectors/joint_stiffnesses': 'nao_lola_command_msgs/msg/JointStiffnesses',
        'sim/push': 'ismpc/msg/Push'}),
}
TOTALS = {'messages': 0, 'mutated': 0, 'steps': 0, 'outputs_checked': 0, 'escaped': 0}
COUNT_LINES = []  # printed at the end of the run (test/conftest.py)
# the standard suite runs it; the ROS run of test/ros (ISMPC_REQUIRE_ROS) is for rclpy
pytestmark = pytest.mark.skipif(bool(os.environ.get('ISMPC_REQUIRE_ROS')),
                                reason='runs in the standard suite (no rclpy needed)')


@pytest.fixture(scope='module')
def recorded():
    """Real messages of every fuzzed topic, from a 2 s walk of the whole suite."""
    from ismpc_core.scenario import parse_scenario
    scenario = parse_scenario({'duration': 2.0, 'commands': [{'t': 0.0, 'vx': 0.0},
                                                             {'t': 0.3, 'vx': 0.08}],
                               'pushes': [{'t': 1.0, 'force': [0.0, 5.0, 0.0],
                                           'duration': 0.1}]}, 'fuzz_seed')
    topics = {topic: name for _, types in NODES.values() for topic, name in types.items()}
    samples = {topic: [] for topic in topics}
    runtime = Runtime(seed=0)
    bridge = build_suite(runtime, 'pybullet', scenario, physics_process=False)['nao_sim_bridge']
    tap = runtime.create_node('tap')
    for topic, name in topics.items():
        tap.create_subscription(msgs.get(name), topic,
                                lambda msg, topic=topic: samples[topic].append(msg), 100)
    try:
        runtime.run(until=scenario.duration)
    finally:
        runtime.close()
        bridge.close()
    if not samples['sim/push']:  # a push is published once: give the fuzzer a few
        push = msgs.get('ismpc/msg/Push')()
        samples['sim/push'] = [push]
    missing = [topic for topic, found in samples.items() if not found]
    assert not missing, f'the walk published nothing on {missing}'
    return samples


# --- the generator ------------------------------------------------------------------------------
def _float_paths(msg, prefix=()):
    """Paths (tuples of attribute names / indexes) of the float fields and float arrays."""
    paths = []
    for f in dataclasses.fields(msg):
        value = getattr(msg, f.name)
        path = prefix + (f.name,)
        if isinstance(value, float):
            paths.append((path, 'float'))
        elif isinstance(value, np.ndarray) and value.dtype.kind == 'f':
            paths.append((path, 'array'))
        elif isinstance(value, list):
            paths.append((path, 'list'))
            for i, item in enumerate(value[:3]):
                if dataclasses.is_dataclass(item):
                    paths.extend(_float_paths(item, path + (i,)))
        elif dataclasses.is_dataclass(value) and f.name != 'header':
            paths.extend(_float_paths(value, path))
    return paths


def _get(msg, path):
    for part in path:
        msg = msg[part] if isinstance(part, int) else getattr(msg, part)
    return msg


def _set(msg, path, value):
    parent = _get(msg, path[:-1])
    if isinstance(path[-1], int):
        parent[path[-1]] = value
    else:
        setattr(parent, path[-1], value)


def _stamp(msg, t_ns: int) -> None:
    header = getattr(msg, 'header', None)
    if header is not None:
        t_ns = max(0, min(int(t_ns), (2**31 - 1) * _NS))  # what builtin_interfaces/Time holds
        header.stamp.sec, header.stamp.nanosec = t_ns // _NS, t_ns % _NS


class Fuzzer:
    """Seeded mutations of recorded messages (see the module docstring)."""

    def __init__(self, recorded: dict, seed: int):
        self.rng = np.random.default_rng(seed)
        self.recorded = recorded
        self.index = {topic: 0 for topic in recorded}
        self.last_stamp = {}
        self.kinds = {}

    def message(self, topic: str, now_ns: int):
        """The next recorded message of the topic, stamped now, mutated half of the time."""
        rng = self.rng
        source = self.recorded[topic]
        msg = copy.deepcopy(source[self.index[topic] % len(source)])
        self.index[topic] += 1
        stamp = now_ns
        kind = 'nominal'
        if rng.random() < 0.5:
            kind = str(rng.choice(['value', 'value', 'length', 'empty', 'duplicate',
                                   'out_of_order', 'future', 'ancient']))
            paths = _float_paths(msg)
            if kind in ('value', 'length', 'empty') and paths:
                path, what = paths[int(rng.integers(len(paths)))]
                value = _get(msg, path)
                try:
                    if what == 'float':
                        bad = float(rng.choice(BAD_FLOATS))
                        _set(msg, path, bad if kind == 'value' else value)
                        try:
                            msgs.serialize(msg)
                        except OverflowError:  # a float32 field: its largest value instead
                            _set(msg, path, math.copysign(FLOAT32_MAX, bad))
                    elif what == 'array' and kind == 'value' and value.size:
                        bad = value.copy()
                        bad[int(rng.integers(bad.size))] = rng.choice(BAD_FLOATS)
                        _set(msg, path, bad)
                    elif what == 'array':
                        size = 0 if kind == 'empty' else int(rng.integers(0, 2 * value.size + 2))
                        _set(msg, path, rng.normal(size=size).astype(value.dtype))
                    elif what == 'list' and kind != 'value':
                        _set(msg, path, [] if kind == 'empty' else value * 2)
                except (msgs.MessageTypeError, TypeError, ValueError, AssertionError):
                    kind = 'not representable'  # a fixed-size array: no middleware sends it
            elif kind == 'duplicate':
                stamp = self.last_stamp.get(topic, now_ns)
            elif kind == 'out_of_order':
                stamp = self.last_stamp.get(topic, now_ns) - int(rng.integers(1, 50)) * 1_000_000
            elif kind == 'future':
                stamp = now_ns + int(10 ** rng.uniform(7, 17))  # 10 ms to 3 years
            elif kind == 'ancient':
                stamp = int(rng.integers(0, max(1, now_ns // 2)))
        _stamp(msg, stamp)
        self.last_stamp[topic] = stamp
        self.kinds[kind] = self.kinds.get(kind, 0) + 1
        return msg, kind


# --- the checks ---------------------------------------------------------------------------------
def _finite_msg(msg) -> bool:
    for path, what in _float_paths(msg):
        value = _get(msg, path)
        if what in ('float', 'array') and not np.all(np.isfinite(value)):
            return False
    return True


def _usable_state(msg, now_ns: int, node) -> bool:
    """What the planner may plan from: finite, fresh, not ahead beyond the early-arrival
    allowance, within the physical bounds (independent of the node's own selection)."""
    p = node.params
    age = now_ns - stamp_ns(msg.header)
    ahead_allowance = int(1.5 * node.config.sampling_period * _NS) + int(
        p.future_stamp_tolerance * _NS) + 1
    position = np.array([msg.position.x, msg.position.y])
    velocity = np.array([msg.velocity.x, msg.velocity.y])
    return (bool(np.all(np.isfinite(position)) and np.all(np.isfinite(velocity)))
            and -ahead_allowance <= age <= int(p.state_timeout * _NS) + 1
            and math.hypot(*velocity) <= p.max_com_speed)


def _tap(publisher, check) -> None:
    """Run `check(msg)` on every message the publisher publishes, as it is published (CDR
    bytes, as the planner publishes, are checked as the message they carry)."""
    publish = publisher.publish

    def checked(msg):
        check(msgs.deserialize(msg, publisher.msg_type) if type(msg) is bytes else msg)
        publish(msg)
    publisher.publish = checked


def _node(runtime, name: str):
    params = description.node(name, 'lip' if name == 'lip_plant' else 'pybullet').values()
    if name == 'gait_planner':
        config_cls, planner_cls = _planner_classes(None, None)
        # the IMU's angle is fuzzed for what escapes its callback, but a fuzzed tilt would
        # latch FALLEN and stop the planning the rest of the test checks: no tilt exceeds pi
        params['fall_tilt'] = 3.1416
        return GaitPlannerNode(runtime.create_node(name, parameter_overrides=params),
                               config_cls=config_cls, planner_cls=planner_cls)
    if name == 'nao_sim_bridge':
        params.update({'physics_process': False, 'publish_clock': False})
        return NaoSimBridgeNode(runtime.create_node(name, parameter_overrides=params))
    if name == 'whole_body':
        params['fall_tilt'] = 3.1416  # (as the planner's: a fuzzed tilt would latch the fall)
    cls = {'state_estimator': StateEstimatorNode, 'whole_body': WholeBodyNode,
           'lip_plant': LipPlantNode}[name]
    return cls(runtime.create_node(name, parameter_overrides=params))


@pytest.mark.parametrize('name', list(NODES))
def test_fuzzed_inputs_raise_nothing_and_every_output_is_safe_and_truthful(name, recorded):
    period, topics = NODES[name]
    runtime = Runtime(seed=1)
    # the monitor subscribes before the node: it has each input before the node reacts to it
    delivered = {topic: [] for topic in topics}  # what the node received, newest last
    monitor = runtime.create_node('monitor')
    for topic, type_name in topics.items():
        monitor.create_subscription(msgs.get(type_name), topic,
                                    lambda msg, topic=topic: delivered[topic].append(msg), 10)
    node = _node(runtime, name)
    fuzzer = Fuzzer(recorded, seed=sum(map(ord, name)))
    driver = runtime.create_node('fuzzer')
    publishers = {topic: driver.create_publisher(msgs.get(type_name), topic, 10)
                  for topic, type_name in topics.items()}
    counts = {topic: 0 for topic in topics}
    checked = {'outputs': 0}
    statuses = {}  # the node's statuses seen at its publications
    lower, upper = nao.LOLA_LOWER_LIMITS, nao.LOLA_UPPER_LIMITS

    def on_positions(msg):
        positions = np.asarray(msg.positions, dtype=float)
        assert np.all(np.isfinite(positions)), f'non-finite joint command {positions}'
        indexes = np.asarray(msg.indexes, dtype=int)
        assert np.all(positions >= lower[indexes] - 1e-9) and \
            np.all(positions <= upper[indexes] + 1e-9), 'joint command outside the limits'
        status = getattr(node, 'last_status', None)
        key = status.name if status is not None else 'RAMP'
        statuses[key] = statuses.get(key, 0) + 1
        if status is not None and not status.holding:  # tracking: a usable reference
            com, plan = delivered['walk/com_ref'], delivered['walk/footsteps']
            assert com and plan and _finite_msg(com[-1]) and _finite_msg(plan[-1]), \
                f'{status.name} on a non-finite reference'
            ahead = max(stamp_ns(com[-1].header), stamp_ns(plan[-1].header)) - runtime.now_ns
            assert ahead <= node.params.future_stamp_tolerance * _NS + 1, \
                f'{status.name} on a reference from the future'
            speed = math.hypot(com[-1].velocity.x, com[-1].velocity.y, com[-1].velocity.z)
            assert speed <= node.params.max_com_speed, f'{status.name} at {speed} m/s'
        checked['outputs'] += 1

    def on_status(msg):
        now_ns = runtime.now_ns
        statuses[int(msg.status)] = statuses.get(int(msg.status), 0) + 1
        if msg.status == msg.OK:
            recent = delivered['walk/com_state'][-4:]
            assert any(_usable_state(m, now_ns, node) for m in recent), \
                f'OK at {now_ns * 1e-9:.3f} s without a usable state: {msg.message}'
        checked['outputs'] += 1

    def on_estimate(msg):
        assert _finite_msg(msg), 'non-finite estimate published'
        assert stamp_ns(msg.header) == stamp_ns(delivered['joint_states'][-1].header), \
            'estimate not stamped as its joint state'
        assert stamp_ns(msg.header) <= runtime.now_ns + int(
            node.params.future_stamp_tolerance * _NS), 'estimate from a future joint state'
        checked['outputs'] += 1

    # the checks run when the node publishes, inside its callback: what the monitor received
    # last is what the node reacts to (the monitor gets every input just before the node)
    taps = {'whole_body': ('_pub_positions', on_positions),
            'gait_planner': ('_pub_status', on_status),
            'state_estimator': ('_pub_state', on_estimate)}
    if name in taps:
        attribute, check = taps[name]
        _tap(getattr(node, attribute), check)

    def step():
        now_ns = runtime.now_ns
        for topic, publisher in publishers.items():
            if counts[topic] >= MESSAGES or fuzzer.rng.random() < 0.1:
                continue  # silence
            burst = 1 if fuzzer.rng.random() < 0.7 else int(fuzzer.rng.integers(2, 10))
            for _ in range(min(burst, MESSAGES - counts[topic])):
                msg, kind = fuzzer.message(topic, now_ns)
                publisher.publish(msg)
                counts[topic] += 1
                TOTALS['mutated'] += kind != 'nominal'
        TOTALS['steps'] += 1

    driver.create_timer(period, step)
    try:
        steps = 0
        while min(counts.values()) < MESSAGES:
            runtime.run(duration=period)  # raises what escaped a callback
            steps += 1
        runtime.run(duration=0.5)  # silence at the end
    finally:
        runtime.close()
        if hasattr(node, 'close'):
            node.close()
    TOTALS['messages'] += sum(counts.values())
    TOTALS['outputs_checked'] += checked['outputs']
    COUNT_LINES.append(f'fuzz {name}: {sum(counts.values())} messages '
                       f'({min(counts.values())}+ per topic), '
                       f'{sum(n for k, n in fuzzer.kinds.items() if k != "nominal")} mutated, '
                       f'{checked["outputs"]} outputs checked, exceptions escaped 0')
    print(f'\nfuzz {name}: {sum(counts.values())} messages '
          f'({", ".join(f"{t} {n}" for t, n in counts.items())}) in {steps} steps; '
          f'mutations {dict(sorted(fuzzer.kinds.items()))}; outputs checked '
          f'{checked["outputs"]} (statuses {statuses}); exceptions escaped 0; totals so far '
          f'{TOTALS}')
    assert all(n >= MESSAGES for n in counts.values())
