"""A scenario's `bridge:` section: the simulated driver's start-up and accelerometer."""

import pytest

from ismpc_core.errors import ScenarioError
from ismpc_core.scenario import BRIDGE_OPTIONS, parse_scenario


def test_the_bridge_section_is_optional_and_keeps_the_keys_given():
    assert parse_scenario({'duration': 1.0}).bridge == {}
    assert parse_scenario({'duration': 1.0, 'bridge': None}).bridge == {}
    assert parse_scenario({'duration': 1.0, 'bridge': {'startup': 'limp'}}).bridge == \
        {'startup': 'limp'}
    both = {'startup': 'limp', 'accelerometer': 'lola'}
    assert parse_scenario({'duration': 1.0, 'bridge': both}).bridge == both
    assert BRIDGE_OPTIONS['startup'][0] == 'standing'  # the defaults: the bridge's own
    assert BRIDGE_OPTIONS['accelerometer'][0] == 'sim'


@pytest.mark.parametrize('bridge, message', [
    ({'startup': 'sitting'}, "'startup' must be one of"),
    ({'accelerometer': 'naoqi'}, "'accelerometer' must be one of"),
    ({'startup': True}, "'startup' must be one of"),
    ({'hold': 'yes'}, 'unknown key'),
    (['limp'], 'expected a mapping'),
])
def test_a_bad_bridge_section_names_the_file_and_key(bridge, message):
    with pytest.raises(ScenarioError, match=message) as info:
        parse_scenario({'duration': 1.0, 'bridge': bridge}, 'x.yaml')
    assert 'x.yaml: bridge' in str(info.value)
