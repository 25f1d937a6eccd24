"""Parameter declaration from schemas: descriptors, ranges, startup and live rejection."""

from dataclasses import dataclass

from fake_planner import FakeConfig
import pytest

from ismpc_ros.params.declaration import (
    ParameterError,
    declare_config_parameters,
    declare_parameters,
    parameter,
    watch_parameters,
)
from ismpc_ros.runtime import Parameter, Runtime


@dataclass(frozen=True)
class Schema:
    gain: float = parameter(1.0, 'a gain [1]', minimum=0.0, maximum=2.0)
    count: int = parameter(3, 'a count', minimum=1, maximum=10)
    mode: str = parameter('a', 'a mode', choices=('a', 'b'))
    frame: str = parameter('odom', 'a frame', read_only=True)
    enabled: bool = parameter(True, 'a switch')

    def __post_init__(self):
        if self.count > 5 and self.gain > 1.5:
            raise ValueError('count > 5 needs gain <= 1.5')


def _node(**overrides):
    runtime = Runtime()
    return runtime, runtime.create_node('n', parameter_overrides=overrides)


def test_defaults_and_descriptors():
    runtime, node = _node()
    values = declare_parameters(node, Schema)
    assert values == Schema()
    descriptor = node.describe_parameter('gain')
    assert descriptor.description == 'a gain [1]'
    assert (descriptor.floating_point_range[0].from_value,
            descriptor.floating_point_range[0].to_value) == (0.0, 2.0)
    assert node.describe_parameter('count').integer_range[0].to_value == 10
    assert node.describe_parameter('frame').read_only
    assert 'one of: a, b' in node.describe_parameter('mode').description
    runtime.close()


def test_overrides_are_read_back():
    runtime, node = _node(gain=0.5, mode='b', enabled=False)
    assert declare_parameters(node, Schema) == Schema(gain=0.5, mode='b', enabled=False)
    runtime.close()


@pytest.mark.parametrize('overrides, match', [
    ({'gain': 3.0}, "'gain'.*out of range"),
    ({'count': 0}, "'count'.*out of range"),
    ({'mode': 'c'}, "mode = 'c' is not one of"),
    ({'gain': 1}, "'gain'.*DOUBLE"),
    ({'count': 6, 'gain': 1.8}, 'count > 5 needs gain'),
])
def test_bad_values_fail_at_startup_with_a_clear_message(overrides, match):
    runtime, node = _node(**overrides)
    with pytest.raises(ParameterError, match=match) as error:
        declare_parameters(node, Schema)
    assert '/n' in str(error.value)
    runtime.close()


def test_live_changes_are_vetted_and_applied():
    runtime, node = _node()
    state = {'values': declare_parameters(node, Schema)}
    watch_parameters(node, Schema, lambda: state['values'],
                     lambda new: state.update(values=new))
    ok, too_big, bad_choice, combo, read_only = node.set_parameters([
        Parameter('gain', value=1.6), Parameter('gain', value=2.5),
        Parameter('mode', value='z'), Parameter('count', value=7),
        Parameter('frame', value='map')])
    assert ok.successful and state['values'].gain == 1.6
    assert not too_big.successful and 'out of range' in too_big.reason
    assert not bad_choice.successful and 'not one of' in bad_choice.reason
    assert not combo.successful and 'count > 5 needs gain' in combo.reason
    assert not read_only.successful and 'read-only' in read_only.reason
    assert state['values'] == Schema(gain=1.6)
    assert node.get_parameter('gain').value == 1.6
    runtime.close()


def test_config_fields_become_read_only_prefixed_parameters():
    runtime, node = _node(**{'planner.horizon_steps': 30, 'planner.sampling_period': 0.02})
    config = declare_config_parameters(node, FakeConfig, 'planner.')
    assert config == FakeConfig(horizon_steps=30, sampling_period=0.02)
    assert node.describe_parameter('planner.sampling_period').read_only
    assert node.describe_parameter('planner.sampling_period').floating_point_range[0] \
        .to_value == 0.1
    runtime.close()


def test_config_validation_errors_name_the_parameter():
    runtime, node = _node(**{'planner.horizon_steps': 1})
    with pytest.raises(ParameterError, match='planner.horizon_steps: must be at least 2'):
        declare_config_parameters(node, FakeConfig, 'planner.')
    runtime.close()
    runtime, node = _node(**{'planner.sampling_period': 0.5})
    with pytest.raises(ParameterError, match='sampling_period.*out of range'):
        declare_config_parameters(node, FakeConfig, 'planner.')
    runtime.close()
