"""Under rclpy, each node process of a robot walk stopped (SIGSTOP) for 0.3 s and continued: the
walk goes on (no fall, no deadlock). `benchmarks/rclpy_stalls.py` does the same at random
moments over many runs (docs/stalls.md); here one stall per node, in the middle of the walk."""

import importlib.util
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
from ros_processes import process_env, rclpy_or_skip, wait_for

rclpy_or_skip()

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location('rclpy_stalls',
                                               REPO / 'benchmarks' / 'rclpy_stalls.py')
rclpy_stalls = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rclpy_stalls)

DURATION = 8.0  # [s] (as the 8 s robot walk of test_ros_processes: the exposure to this VM's
# slow spells, in which rclpy walks fall without any stall, docs/stalls.md)
SPEED = 0.1  # [m/s] from 1 s


@pytest.mark.parametrize('node', ['state_estimator', 'gait_planner', 'whole_body'])
def test_a_node_process_stopped_for_0_3_s_does_not_end_the_walk(tmp_path, node):
    from ismpc_ros.bags import reading
    scenario = tmp_path / 'walk.yaml'
    scenario.write_text(f'duration: {DURATION}\ncommands:\n  - {{t: 0.0, vx: 0.0}}\n'
                        f'  - {{t: 1.0, vx: {SPEED}}}\n', encoding='utf-8')
    out = tmp_path / 'run'
    domain = process_env()['ROS_DOMAIN_ID']
    clock = rclpy_stalls.SimClock(int(domain))
    walk = subprocess.Popen([sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware',
                             'rclpy', '--scenario', str(scenario), '--out', str(out),
                             '--no-plots', '--domain-id', str(domain)], cwd=REPO,
                            env=process_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        pids = {}
        assert wait_for(lambda: pids.update(rclpy_stalls._node_pids(walk.pid)) or
                        node in pids, 120.0), 'the node process did not start'
        # 3 s into walking, in the walk's sim time
        assert wait_for(lambda: clock.now >= 4.0 or walk.poll() is not None, 120.0)
        assert walk.poll() is None, walk.stdout.read()
        os.kill(pids[node], signal.SIGSTOP)
        time.sleep(0.3)
        os.kill(pids[node], signal.SIGCONT)
        log, _ = walk.communicate(timeout=240.0)
    finally:
        clock.close()
        if walk.poll() is None:
            walk.kill()
    assert walk.returncode == 0, f'{log}\nthe run is kept in {_keep(out, node)}'
    summary = json.loads((out / 'summary.json').read_text())
    assert not summary['fell'], f'{summary}\nthe run is kept in {_keep(out, node)}'
    run = reading.read_run(out)
    series = run.true_com or run.com_state
    t, xy = np.asarray(series.t), np.asarray(series.values['position'])[:, :2]
    late = t >= t[-1] - 2.0  # the last 2 s: still walking (no deadlock)
    assert np.linalg.norm(xy[late][-1] - xy[late][0]) > 0.4 * SPEED * 2.0, \
        f'{log}\nthe run is kept in {_keep(out, node)}'


def _keep(out: Path, node: str) -> Path:
    """A failed run's directory (bag, logs, summary) copied where pytest's rotation of its
    temporary directories does not delete it (it keeps the last three): $ISMPC_FAILED_RUNS, or
    ismpc-failed-runs in the temporary directory. A rare fall is diagnosed from its bag."""
    root = Path(os.environ.get('ISMPC_FAILED_RUNS') or
                Path(tempfile.gettempdir()) / 'ismpc-failed-runs')
    root.mkdir(parents=True, exist_ok=True)
    keep = Path(tempfile.mkdtemp(prefix=f'stall-{node}-', dir=root))
    shutil.copytree(out, keep / 'run', dirs_exist_ok=True)
    return keep / 'run'
