"""nao_lola's command timing (PipelinedSim), in this process and with the physics in a child."""

import dataclasses
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from ismpc_sim_bridge import model, pipeline
from ismpc_sim_bridge.errors import LolaCommandError, SimulationProcessError
from ismpc_sim_bridge.physics import NaoSim, NaoSimConfig
from ismpc_sim_bridge.pipeline import PipelinedSim

HEAD_YAW = model.LOLA_INDEX['HeadYaw']
CONFIG = NaoSimConfig()


def _vector(sample) -> np.ndarray:
    """Every number of a sample (sensors and ground truth) in one array."""
    parts = [np.atleast_1d(np.asarray(sample.time, dtype=float))]
    for part in (sample.sensors, sample.ground_truth):
        for f in dataclasses.fields(part):
            value = getattr(part, f.name)
            if f.name == 'contact_links':
                continue
            parts.append(np.atleast_1d(np.asarray(np.nan if value is None else value,
                                                  dtype=float)).ravel())
    return np.concatenate(parts)


def _script(sim, cycles: int = 60, bad_command: bool = False) -> list:
    """Step `sim` through commands, a push and a reset; the samples."""
    samples = []
    for k in range(cycles):
        if k == 5:
            sim.apply_joint_positions([HEAD_YAW], [0.6])
        if k == 10:
            sim.apply_joint_stiffnesses([HEAD_YAW], [0.5])
        if k == 15:
            sim.push([0.0, 12.0, 0.0], 0.05, '')
        if bad_command and k == 20:
            with pytest.raises(LolaCommandError):
                sim.apply_joint_positions([HEAD_YAW, 0], [0.1])
            with pytest.raises(ValueError, match='link'):
                sim.push([0.0, 1.0, 0.0], 0.1, 'no_such_link')
        if k == 40:
            samples.append(sim.reset(seed=3))
        samples.append(sim.step_cycle())
    return samples


@pytest.fixture(scope='module')
def in_process_run():
    sim = PipelinedSim(NaoSim, seed=3, config=CONFIG, process=False)
    try:
        yield _script(sim)
    finally:
        sim.close()


def test_the_child_process_gives_the_same_samples_bit_for_bit(in_process_run):
    sim = PipelinedSim(NaoSim, seed=3, config=CONFIG, process=True)
    try:
        # the rejected command and push never reach the child: the run stays the same
        samples = _script(sim, bad_command=True)
        assert sim.worker_cpu_seconds() > 0.0
    finally:
        sim.close()
    assert len(samples) == len(in_process_run)
    for ours, theirs in zip(samples, in_process_run):
        np.testing.assert_array_equal(_vector(ours), _vector(theirs))


def test_a_command_acts_one_cycle_after_the_sample_it_answers():
    # commands given after the sample of cycle k act over cycle k + 2's interval, as
    # nao_lola_client sends them with the next packet: sample k + 1 is unchanged
    plain = PipelinedSim(NaoSim, seed=1, config=CONFIG, process=False)
    commanded = PipelinedSim(NaoSim, seed=1, config=CONFIG, process=False)
    try:
        for _ in range(3):
            np.testing.assert_array_equal(_vector(plain.step_cycle()),
                                          _vector(commanded.step_cycle()))
        commanded.apply_joint_positions([HEAD_YAW], [0.6])
        commanded.push([0.0, 20.0, 0.0], 0.05)
        np.testing.assert_array_equal(_vector(plain.step_cycle()),
                                      _vector(commanded.step_cycle()))
        after_plain, after_commanded = plain.step_cycle(), commanded.step_cycle()
        assert after_commanded.sensors.joint_positions[HEAD_YAW] > \
            after_plain.sensors.joint_positions[HEAD_YAW] + 1e-3
        assert after_commanded.ground_truth.com_velocity[1] > \
            after_plain.ground_truth.com_velocity[1] + 1e-3
        assert commanded.time == pytest.approx(5 * CONFIG.lola_cycle)  # the published state's
    finally:
        plain.close()
        commanded.close()


def test_the_mirrored_command_state_and_the_child_agree():
    sim = PipelinedSim(NaoSim, seed=0, config=CONFIG, process=True)
    try:
        np.testing.assert_allclose(sim.standing_posture, sim.lola.positions)
        assert sim.total_mass == pytest.approx(model.TOTAL_MASS, rel=0.02)
        sim.apply_joint_positions([model.LOLA_INDEX['LHipYawPitch']], [-0.2])
        for _ in range(40):
            sim.step_cycle()
        joints = sim.urdf_joint_positions()
        assert joints['LHipYawPitch'] == pytest.approx(-0.2, abs=0.01)
        assert joints['RHipYawPitch'] == pytest.approx(joints['LHipYawPitch'], abs=0.005)
        with pytest.raises(ValueError, match='posture'):
            sim.reset(posture=[0.0] * 3)  # raised in the child, re-raised here
        sim.step_cycle()  # and the child goes on
    finally:
        sim.close()


def test_a_dead_child_is_a_clear_error_and_close_stops_it():
    sim = PipelinedSim(NaoSim, seed=0, config=CONFIG, process=True)
    process = sim._stepper._process
    sim.step_cycle()
    process.kill()
    process.wait()
    with pytest.raises(SimulationProcessError, match='physics process exited'):
        for _ in range(3):
            sim.step_cycle()
    sim.close()
    healthy = PipelinedSim(NaoSim, seed=0, config=CONFIG, process=True)
    process = healthy._stepper._process
    healthy.step_cycle()
    healthy.close()
    assert process.poll() is not None


class _BrokenSim(NaoSim):
    """A simulator whose constructor fails (a bad model, a missing display, ...)."""

    def __init__(self, **kwargs):
        raise RuntimeError('no world today')


def test_a_simulator_that_cannot_start_is_reported_and_leaves_no_process(monkeypatch):
    started, original = [], subprocess.Popen

    def popen(*args, **kwargs):
        started.append(original(*args, **kwargs))
        return started[-1]
    monkeypatch.setattr(pipeline.subprocess, 'Popen', popen)
    with pytest.raises(RuntimeError, match='no world today'):  # the child's error, here
        PipelinedSim(_BrokenSim, process=True)
    assert len(started) == 1 and started[0].poll() is not None


def test_a_parent_that_exits_without_closing_leaves_no_child_and_no_traceback():
    # a step in flight (its reply unread) when the parent exits: the child sees the socket
    # reset, exits quietly; run() returns only once the child has closed the shared stderr
    code = ('from ismpc_sim_bridge.physics import NaoSim\n'
            'from ismpc_sim_bridge.pipeline import PipelinedSim\n'
            'sim = PipelinedSim(NaoSim)\n'
            'sim.step_cycle()\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120, env=env)
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr


def test_a_packed_sample_unpacks_to_the_same_fields_bit_for_bit():
    # the child sends a step's sample as one buffer of its arrays (pipeline._pack_sample)
    sim = NaoSim(seed=2, config=CONFIG)
    try:
        sample = sim.step_cycle()
    finally:
        sim.close()
    lifted = dataclasses.replace(sample, ground_truth=dataclasses.replace(
        sample.ground_truth, cop=None, contact_links=()))
    for original in (sample, lifted):
        copy = pipeline._unpack_sample(pickle.loads(pickle.dumps(
            pipeline._pack_sample(original))))
        assert type(copy) is type(original)
        assert (copy.time, copy.fall) == (original.time, original.fall)
        for part in ('sensors', 'ground_truth'):
            ours, theirs = getattr(copy, part), getattr(original, part)
            assert type(ours) is type(theirs)
            for f in dataclasses.fields(theirs):
                a, b = getattr(ours, f.name), getattr(theirs, f.name)
                assert type(a) is type(b), f.name
                if isinstance(b, np.ndarray):
                    assert (a.dtype, a.shape, a.tobytes()) == (b.dtype, b.shape, b.tobytes())
                    assert a.flags.writeable
                else:
                    assert a == b, f.name
    assert pipeline._unpack_sample(('ok', 1)) == ('ok', 1)  # not a packed sample: as it is
