"""A scenario's `silent` entry: the scenario player stops publishing cmd_vel (a silent teleop)."""

import pytest

from ismpc_core.errors import ScenarioError
from ismpc_core.scenario import parse_scenario
from ismpc_core.types import VelocityReference
from ismpc_ros.nodes.scenario_player import ScenarioPlayerNode
from ismpc_ros.wire import msgs

SILENT = {'duration': 3.0, 'commands': [{'t': 0.0, 'vx': 0.0}, {'t': 0.5, 'vx': 0.1},
                                        {'t': 1.0, 'silent': True}, {'t': 2.0, 'vx': 0.05}]}


def test_a_silent_entry_parses_and_reads_as_zero():
    scenario = parse_scenario(SILENT, 'silent.yaml')
    assert [c.silent for c in scenario.commands] == [False, False, True, False]
    assert scenario.reference_at(0.7) == VelocityReference(0.1)
    assert scenario.reference_at(1.5) == VelocityReference() and scenario.silent_at(1.5)
    assert not scenario.silent_at(0.99) and not scenario.silent_at(2.0)
    assert not scenario.silent_at(-1.0)


@pytest.mark.parametrize('entry, match', [({'t': 1.0, 'silent': True, 'vx': 0.1}, 'sends nothing'),
                                          ({'t': 1.0, 'silent': 'yes'}, 'true or false'),
                                          ({'t': 1.0, 'silent': 1}, 'true or false')])
def test_bad_silent_entries_are_refused(entry, match):
    with pytest.raises(ScenarioError, match=match):
        parse_scenario({'duration': 2.0, 'commands': [entry]}, 'bad.yaml')


def test_the_player_publishes_nothing_while_silent(runtime):
    received = []
    probe = runtime.create_node('probe')
    probe.create_subscription(msgs.get('geometry_msgs/msg/Twist'), 'cmd_vel',
                              lambda m: received.append((runtime.now_ns * 1e-9, m.linear.x)),
                              100)
    ScenarioPlayerNode(runtime.create_node('scenario_player'),
                       scenario=parse_scenario(SILENT, 'silent.yaml'))
    runtime.run(until=3.0)
    times = [t for t, _ in received]
    assert not [t for t in times if 1.0 - 1e-9 <= t < 2.0 - 1e-9]
    assert max(t for t in times if t < 1.5) == pytest.approx(0.95)
    assert min(t for t in times if t > 1.5) == pytest.approx(2.0)
    assert [vx for t, vx in received if t >= 2.0] == [0.05] * 21
