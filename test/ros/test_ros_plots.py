"""The walk plots render for every shipped scenario (LIP walks) and for a recorded run."""

import dataclasses
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from ismpc_core.scenario import load_scenario
from ismpc_core.sim.lip_walk import run_lip_walk
from ismpc_ros.plots import walk as walk_plots
from ismpc_ros.plots.lip_walk import lip_trace, plot_walk

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / 'config' / 'scenarios').glob('*.yaml'))


def _check_png(path: Path, minimum_size=(300, 600)) -> None:
    image = matplotlib.image.imread(path)
    assert image.shape[0] >= minimum_size[0] and image.shape[1] >= minimum_size[1], path
    assert np.std(image[..., :3]) > 0.05, path  # not a blank canvas


def _shortened(path: Path):
    """The scenario, cut 1 s after its last push and to at most 5.5 s (the test's cost)."""
    scenario = load_scenario(path)
    end = max([3.5] + [p.t + 1.0 for p in scenario.pushes])
    return dataclasses.replace(scenario, duration=min(scenario.duration, end, 5.5))


@pytest.mark.parametrize('path', SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_the_lip_walk_plots_render_for_every_shipped_scenario(path, tmp_path):
    scenario = _shortened(path)
    log = run_lip_walk(scenario)
    plot_walk(tmp_path, log, scenario.description or path.stem)
    for name in ('top_view.png', 'time_series.png'):
        _check_png(tmp_path / name)
    trace = lip_trace(log, path.stem)
    assert len(trace.pushes) == sum(p.t < scenario.duration for p in scenario.pushes)
    assert path.stem in trace.title


def test_the_top_view_is_tight_around_a_straight_walk():
    scenario = dataclasses.replace(load_scenario(SCENARIOS[0].parent / 'straight.yaml'),
                                   duration=6.0)
    trace = lip_trace(run_lip_walk(scenario), 'straight')
    low, high = walk_plots._limits(trace)
    # soles of 0.16 x 0.088 m about 0.1 m apart: the strip is about 0.25 m wide
    assert high[1] - low[1] < 0.3
    assert low[0] < trace.com[0, 0] and high[0] > trace.com[-1, 0]


def test_per_step_velocity_is_the_gait_cycle_mean():
    t = np.arange(0.0, 3.0, 0.01)
    sway = 0.02 * np.sin(2 * np.pi * t / 0.6)          # one sway period per gait cycle
    com = np.column_stack([0.1 * t, sway])
    velocity = np.column_stack([np.full_like(t, 0.1), np.gradient(sway, t)])
    steps = [(k % 2, 0.0, 0.0, 0.0, 0.3 * k) for k in range(10)]
    trace = walk_plots.WalkTrace(title='', t=t, com=com, com_velocity=velocity, footsteps=steps)
    mids, values = walk_plots.step_velocities(trace)
    assert len(mids) == 8
    assert np.allclose(values[:, 0], 0.1, atol=1e-3)   # vx
    assert np.allclose(values[:, 1], 0.0, atol=1e-3)   # the sway cancels over a cycle
    assert np.allclose(values[:, 2], 0.0)


def test_a_pushed_walk_draws_the_plan_before_and_after_each_push(tmp_path):
    """The paper's Fig. 7 from a recorded run (`ismpc_ros.plots.push`): a lateral push on the
    LIP plant's walk moves the footsteps planned after it, and the walk's run directory, like
    `ismpc plot`, gets push_response.png; a walk without a push gets none."""
    from ismpc_ros.bags.reading import read_run
    from ismpc_ros.cli import main
    from ismpc_ros.plots.push import moved_footsteps, push_responses
    from ismpc_ros.runs.standalone import run_walk
    scenario = dataclasses.replace(load_scenario(SCENARIOS[0].parent / 'lateral_push.yaml'),
                                   duration=5.0)
    assert scenario.pushes and scenario.pushes[0].t < 4.5
    out = tmp_path / 'pushed'
    run_walk(scenario, out, plant='lip')
    _check_png(out / 'push_response.png', minimum_size=(300, 400))
    run = read_run(out)
    responses = push_responses(run, out)
    assert len(responses) == len(run.pushes) >= 1
    first = responses[0]
    end = first.time + first.duration
    assert first.before.time <= first.time + 1e-6 and end - 1e-6 <= first.after.time < end + 0.05
    assert first.before.com is not None and first.after.zmp is not None
    moved = moved_footsteps(first)
    assert moved and max(d for _t, d in moved) > 0.005  # the plan answered the push
    (out / 'push_response.png').unlink()
    assert main(['plot', str(out), '--overwrite']) == 0
    _check_png(out / 'push_response.png', minimum_size=(300, 400))
    calm = tmp_path / 'calm'
    run_walk(dataclasses.replace(scenario, pushes=()), calm, plant='lip')
    assert (calm / 'top_view.png').is_file() and not (calm / 'push_response.png').exists()
