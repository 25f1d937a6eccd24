"""The LIP loop with rclpy's loop delay, reproduced in the runtime (lip_plant measurement_delay).

scenario_player + lip_plant + gait_planner with the LIP's own planner file
(config/gait_planner_lip.yaml: state feedback 1), the lip_plant's pendulum from that file
(`lip_plant_overrides`), and walk/com_state published 20 ms late (two samples, what rclpy's
delivery adds). The real planner, several seconds of walking per run.
"""

from dataclasses import dataclass

import numpy as np
import pytest

from ismpc_core.scenario import load_scenario
from ismpc_ros.nodes.gait_planner import GaitPlannerNode
from ismpc_ros.nodes.lip_plant import LipPlantNode
from ismpc_ros.nodes.scenario_player import ScenarioPlayerNode
from ismpc_ros.params.files import load_ros_parameters
from ismpc_ros.runtime import Runtime
from ismpc_ros.suite.description import lip_plant_overrides
from ismpc_ros.wire import msgs

_NS = 1_000_000_000


@dataclass
class LoopRun:
    fall_time: float | None
    statuses: list          # walk/mpc_status codes, in order
    final_com: np.ndarray   # (x, y) of the LIP at the end [m]
    reference_error: float  # max |walk/com_ref(t_k) - LIP CoM at t_k + delta| [m]


def run_lip_loop(repo, scenario: str, delay: float, compensation: bool = True) -> LoopRun:
    """The LIP loop of a scenario file with walk/com_state `delay` [s] late."""
    planner = load_ros_parameters(repo / 'config' / 'gait_planner_lip.yaml', 'gait_planner')
    planner['planner.delay_compensation'] = compensation
    plant = load_ros_parameters(repo / 'config' / 'lip_plant.yaml', 'lip_plant')
    plant.update(lip_plant_overrides(planner))
    plant['measurement_delay'] = delay
    loaded = load_scenario(repo / 'config' / 'scenarios' / scenario)
    runtime = Runtime()
    try:
        ScenarioPlayerNode(runtime.create_node('scenario_player'), scenario=loaded)
        lip = LipPlantNode(runtime.create_node('lip_plant', parameter_overrides=plant))
        GaitPlannerNode(runtime.create_node('gait_planner', parameter_overrides=planner))
        probe = runtime.create_node('probe')
        statuses, refs, truth = [], {}, {}

        def stamp(msg):
            return msg.header.stamp.sec * _NS + msg.header.stamp.nanosec

        probe.create_subscription(msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status',
                                  lambda m: statuses.append(m.status), 100)
        probe.create_subscription(msgs.get('ismpc/msg/CoMState'), 'walk/com_ref',
                                  lambda m: refs.__setitem__(stamp(m), m.position), 100)
        probe.create_subscription(msgs.get('ismpc/msg/CoMState'), 'sim/ground_truth/com',
                                  lambda m: truth.__setitem__(stamp(m), m.position), 100)
        while runtime.now_ns < loaded.duration * _NS - 1 and not lip.fallen:
            runtime.run(until=min(loaded.duration, runtime.now_ns / _NS + 1.0))
        step = int(round(plant['integration_period'] * _NS))
        errors = [np.hypot(ref.x - truth[t + step].x, ref.y - truth[t + step].y)
                  for t, ref in refs.items() if t + step in truth]
        return LoopRun(lip.fall_time, statuses, lip.state[0].copy(), float(max(errors)))
    finally:
        runtime.close()


def test_with_a_20_ms_delay_the_lip_loop_walks_as_without(repo):
    undelayed = run_lip_loop(repo, 'walk_and_stop.yaml', 0.0)
    delayed = run_lip_loop(repo, 'walk_and_stop.yaml', 0.02)
    assert undelayed.fall_time is None and delayed.fall_time is None
    # one NO_STATE tick: at 0.01 s no state is 20 ms old yet; then every tick plans, OK
    assert undelayed.statuses == [0] * 1000
    assert delayed.statuses == [4] + [0] * 999
    # the planner's next CoM is where the LIP is one sample later: the state predicted from
    # its stamp with the commanded ZMP is the LIP's own (exact, no force acts)
    assert undelayed.reference_error < 1e-9
    assert delayed.reference_error < 1e-9
    # and it walks the same 0.48 m, ending standing at the same place (the planner started
    # one tick later, so its steps are 10 ms later)
    assert undelayed.final_com[0] == pytest.approx(0.484, abs=1e-3)
    np.testing.assert_allclose(delayed.final_com, undelayed.final_com, atol=2e-3)


def test_without_compensation_the_delay_is_fed_back_as_a_state_error(repo):
    # the same loop planning from the 20 ms old state as if it were now: it does not fall on
    # this scenario, but every tick's reference is millimetres off the LIP and it ends 2 cm
    # sideways of the compensated walk
    compensated = run_lip_loop(repo, 'walk_and_stop.yaml', 0.02)
    plain = run_lip_loop(repo, 'walk_and_stop.yaml', 0.02, compensation=False)
    assert plain.fall_time is None
    assert plain.reference_error > 1e-3
    assert np.linalg.norm(plain.final_com - compensated.final_com) > 0.01


def test_three_samples_of_delay_and_the_papers_push_only_the_compensated_loop_survives(repo):
    # lateral_push.yaml: 10 N for 0.1 s in single support (Fig. 7) at 0.08 m/s. 30 ms late,
    # the push is seen 30 ms after it starts either way; without compensation the plans then
    # also start from stale states, and the LIP falls
    compensated = run_lip_loop(repo, 'lateral_push.yaml', 0.03)
    plain = run_lip_loop(repo, 'lateral_push.yaml', 0.03, compensation=False)
    assert compensated.fall_time is None
    assert 2 not in compensated.statuses and 3 not in compensated.statuses  # no FALLBACK
    assert plain.fall_time is not None and 4.1 < plain.fall_time < 6.0
