"""The simulated runs' priorities (suite.description.NICENESS): the plant, the recorder and
the scenario player run at a higher niceness than the controllers, set by the walk's process
start (`runs.processes._child_setup`) or, under a launch file, by the node process itself
(`$ISMPC_NICENESS`, `ros.adapter._lower_priority`)."""

import os
import subprocess
import sys

from ismpc_ros.ros.adapter import NICENESS_ENV
from ismpc_ros.runs.processes import _child_setup
from ismpc_ros.suite import description

REPORT = 'import os; print(os.nice(0))'


def test_the_world_and_the_logging_yield_to_the_controllers():
    roles = description.NICENESS
    assert roles[description.SUITE] == 0
    assert roles[description.PLANT] > 0 and description.RECORDER_NICENESS > 0
    assert roles[description.PLAYER] > 0


def test_a_walks_child_starts_at_the_niceness_given():
    base = os.nice(0)
    out = subprocess.run([sys.executable, '-c', REPORT], capture_output=True, text=True,
                         preexec_fn=_child_setup(os.getpid(), 5), check=True).stdout
    assert int(out) == min(19, base + 5)


def test_a_node_process_lowers_its_own_priority_from_the_environment():
    base = os.nice(0)
    code = ('import os, sys; from ismpc_ros.ros.adapter import _lower_priority; '
            '_lower_priority(os.environ.get(sys.argv[1])); print(os.nice(0))')
    for value, wanted, said in (('4', base + 4, ''), ('', base, ''), ('-3', base, 'ignored'),
                                ('x', base, 'ignored')):
        run = subprocess.run([sys.executable, '-c', code, NICENESS_ENV], capture_output=True,
                             text=True, env={**os.environ, NICENESS_ENV: value}, check=True)
        assert int(run.stdout) == min(19, wanted), (value, run.stderr)
        assert (said in run.stderr) if said else not run.stderr, run.stderr
