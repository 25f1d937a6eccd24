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
