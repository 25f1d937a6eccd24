"""nao_lola's command timing over the simulator, with the physics optionally in its own process.

Timing. nao_lola_client's loop receives LoLA's sensor packet of cycle k, publishes it, and right
away sends the commands it has retained so far. A command that reacts to the sensors of cycle k
cannot be in that packet: it goes out with packet k + 1. On the robot a command therefore acts
one LoLA cycle (12 ms) after the sensor sample it answers. :class:`PipelinedSim` gives the
simulator the same timing. At each cycle boundary t_k:

1. it collects the physics of [t_(k-1), t_k] (the state at t_k);
2. it hands the commands retained *now* to the physics of [t_k, t_(k+1)] and starts it;
3. the caller publishes the state at t_k; the commands sent in reply act over [t_(k+1), t_(k+2)].

Pushes requested during a cycle start at the next boundary, as commands do.

Parallelism. Step 2 needs nothing that is published after t_k. So, with ``process=True``, the
physics of the next cycle runs in a child process while this process's nodes handle the state
at t_k: on two cores, the physics and the nodes overlap. The child runs the same calls in the
same order as the in-process mode, so both give bit-identical samples (a test checks this).

The LoLA command state is mirrored in this process, so a bad command is rejected at once, with
the same :class:`~ismpc_sim_bridge.errors.LolaCommandError`, and never reaches the child.

The child is ``python -m ismpc_sim_bridge.pipeline FD`` (POSIX: the socket is inherited). It
talks pickles over a socket pair (FD), not stdout, because PyBullet prints to stdout; a step's
sample goes as one buffer of its arrays (see `_pack_sample`), which unpickles in a third of the
time of the sample's 21 arrays pickled one by one; with an `encoder` (`PipelinedSim`), what it
makes of the sample (the bridge: its messages' bytes) goes along, made in the child. It ignores
SIGINT and SIGTERM (a terminal or `timeout` signals the whole group; the parent shuts it down)
and exits when the parent goes away. A failure in the child
is raised again in the parent, from the call that collects the result.
"""

from collections.abc import Callable
import multiprocessing.connection
import os
import pickle
import signal
import socket
import subprocess
import sys
import time
from typing import Any

import numpy as np

from ismpc_sim_bridge.errors import SimulationProcessError
from ismpc_sim_bridge.lola import LolaCommandState
from ismpc_sim_bridge.physics import validate_push

_START_TIMEOUT = 60.0  # [s] for the child to import PyBullet and build the world


class _LocalStepper:
    """The simulator in this process (requests run when made)."""

    def __init__(self, sim_cls: Callable, kwargs: dict, encoder=None):
        self.sim = sim_cls(**kwargs)
        self._encoder = encoder
        self._result = None

    def call(self, method: str, *args, **kwargs):
        return _run_call(self.sim, method, args, kwargs)

    def start(self, operations: list, context=None) -> None:
        self._result = _step_and_encode(self.sim, operations, self._encoder, context)

    def collect(self):
        result, self._result = self._result, None
        return result

    def cpu_seconds(self) -> float:
        return 0.0  # counted in this process's own CPU time

    def close(self) -> None:
        self.sim.close()


class _ProcessStepper:
    """The simulator in a child process (a step runs while this process goes on)."""

    def __init__(self, sim_cls: Callable, kwargs: dict, encoder=None):
        parent, child = socket.socketpair()
        env = dict(os.environ)
        # the child imports what this process can import (pytest's rootdir, an unsourced
        # workspace), whatever the environment says
        env['PYTHONPATH'] = os.pathsep.join(p for p in sys.path if p)
        try:
            self._process = subprocess.Popen(
                [sys.executable, '-m', 'ismpc_sim_bridge.pipeline', str(child.fileno())],
                pass_fds=(child.fileno(),), env=env, stdin=subprocess.DEVNULL)
        finally:
            child.close()
        self._conn = multiprocessing.connection.Connection(parent.detach())
        self._in_flight = False  # a 'step' was sent and its reply not yet read
        self._step_reply = None
        try:
            self._send(('init', sim_cls, kwargs, encoder))
            if not self._conn.poll(_START_TIMEOUT):
                raise SimulationProcessError(f'the physics process did not start within '
                                             f'{_START_TIMEOUT:g} s')
            self._reply()  # re-raises what the simulator's constructor raised
        except BaseException:
            self.close()
            raise

    def _send(self, request) -> None:
        try:
            self._conn.send(request)
        except (BrokenPipeError, ConnectionError, OSError) as exc:
            raise SimulationProcessError(self._gone(f'cannot reach it ({exc})')) from exc

    def _receive(self):
        try:
            return self._conn.recv()
        except (EOFError, ConnectionError, OSError) as exc:
            raise SimulationProcessError(self._gone('it closed the connection')) from exc

    def _gone(self, what: str) -> str:
        code = self._process.poll()
        status = 'is still running' if code is None else f'exited with status {code}'
        return f'the physics process {status}: {what} (its traceback, if any, is on stderr)'

    def _reply(self):
        status, value = self._receive()
        if status == 'error':
            raise value
        return value

    def _settle(self) -> None:
        """Read the reply of a step in flight (requests are answered in order)."""
        if self._in_flight:
            self._in_flight = False
            self._step_reply = self._receive()

    def call(self, method: str, *args, **kwargs):
        self._settle()
        self._send(('call', method, args, kwargs))
        return self._reply()

    def start(self, operations: list, context=None) -> None:
        self._settle()
        self._step_reply = None
        self._send(('step', operations, context))
        self._in_flight = True

    def collect(self):
        self._settle()
        reply, self._step_reply = self._step_reply, None
        if reply is None:
            return None
        status, value = reply
        if status == 'error':
            raise value
        packed, encoded = value
        return _unpack_sample(packed), encoded

    def cpu_seconds(self) -> float:
        return float(self.call('__cpu_seconds__'))

    def close(self) -> None:
        if self._process.poll() is None:
            try:
                self._settle()
                self._conn.send(('close',))
            except (SimulationProcessError, OSError):
                pass
            try:
                self._process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._conn.close()


def _command(indexes, values) -> tuple[list, list[float]]:
    """A validated command's (indexes, values) as lists (they pickle in a fraction of the time
    of arrays): LolaCommandState reads the values as float64 and the indexes as integers, so the
    simulator's command state is the same, bit for bit."""
    return (np.asarray(indexes).reshape(-1).tolist(),
            np.asarray(values, dtype=float).reshape(-1).tolist())


# --- the sample over the socket -------------------------------------------------------------
def _pack_sample(sample):
    """A `SimSample` as (marker, time, fall, the bytes of its sensors' and ground truth's 1-D
    float64 arrays, their lengths (None: a field kept in the next item), their other fields,
    the classes and the field names); anything that is not a sample as it is.

    `_unpack_sample` gives the same sample back: the same field values, bit for bit (its
    arrays are views of one writable buffer).
    """
    try:
        parts = (vars(sample.sensors), vars(sample.ground_truth))
        arrays, lengths, others = [], [], []
        for part in parts:
            for value in part.values():
                if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1:
                    arrays.append(value)
                    lengths.append(value.shape[0])
                else:
                    lengths.append(None)
                    others.append(value)
        packed = (_PACKED_SAMPLE, sample.time, sample.fall,
                  b''.join(a.tobytes() for a in arrays), tuple(lengths), tuple(others),
                  type(sample), type(sample.sensors), type(sample.ground_truth),
                  tuple(parts[0]), tuple(parts[1]))
    except (AttributeError, TypeError):
        return sample
    return packed


def _unpack_sample(value):
    """The sample of `_pack_sample` (a value it did not pack is returned as is)."""
    if type(value) is not tuple or not value or value[0] != _PACKED_SAMPLE:
        return value
    (_, time_, fall, data, lengths, others, sample_cls, sensors_cls, truth_cls, sensor_names,
     truth_names) = value
    flat = np.frombuffer(bytearray(data), dtype=np.float64)
    values, start, other = [], 0, iter(others)
    for length in lengths:
        if length is None:
            values.append(next(other))
        else:
            values.append(flat[start:start + length])
            start += length
    count = len(sensor_names)
    sensors = _restore(sensors_cls, sensor_names, values[:count])
    truth = _restore(truth_cls, truth_names, values[count:])
    return sample_cls(time=time_, sensors=sensors, ground_truth=truth, fall=fall)


def _restore(cls, names, values):
    """An instance of a (frozen) dataclass with these attributes, as unpickling makes it."""
    obj = object.__new__(cls)
    obj.__dict__.update(zip(names, values))
    return obj


_PACKED_SAMPLE = 'ismpc_sim_bridge.pipeline packed sample v1'


def _run_call(sim, method: str, args, kwargs):
    attribute = getattr(sim, method)
    return attribute(*args, **kwargs) if callable(attribute) else attribute


def _run_step(sim, operations: list):
    """Apply the queued commands and pushes, then step one LoLA cycle."""
    for method, args in operations:
        getattr(sim, method)(*args)
    return sim.step_cycle()


def _step_and_encode(sim, operations: list, encoder, context):
    """(the cycle's sample, what `encoder` makes of it with `context`; None without one)."""
    sample = _run_step(sim, operations)
    return sample, None if encoder is None else encoder(sample, context)


class PipelinedSim:
    """A :class:`~ismpc_sim_bridge.physics.NaoSim` with nao_lola's timing (see the module doc).

    Args:
        sim_cls: The simulator class (or a factory taking the keyword arguments below); with
            ``process=True`` it must be importable by name (picklable).
        seed: Seed of the sensor noise.
        gui: Open PyBullet's window.
        config: The simulator's configuration.
        process: Step the physics in a child process, in parallel with the caller.
        encoder: ``encoder(sample, context) -> value``, run where the physics runs, on each
            cycle's sample right after its step, with the `encoder_context` of when the step
            was started; `step_cycle` leaves the value in `encoded`. The bridge makes its
            messages' bytes so, in the child process (picklable, like `sim_cls`; its
            ``prepare()``, if any, is called there at start).

    Raises:
        SimulationProcessError: The child process could not be started or died.
    """

    def __init__(self, sim_cls: Callable, *, seed: int = 0, gui: bool = False, config=None,
                 process: bool = True, encoder=None):
        kwargs = {'seed': seed, 'gui': gui, 'config': config}
        self._stepper = (_ProcessStepper if process else _LocalStepper)(sim_cls, kwargs,
                                                                      encoder)
        self.process = process
        self.encoder_context = None  # given to the encoder with the steps started from now
        self.encoded = None  # the encoder's value for the sample step_cycle returned last
        try:
            self.config = self._stepper.call('config')
            self.total_mass = float(self._stepper.call('total_mass'))
            self.link_names = tuple(self._stepper.call('link_names'))
            self.standing_posture = np.asarray(self._stepper.call('standing_posture'))
            self.last_sample = self._stepper.call('last_sample')
            self.lola = LolaCommandState()
            self._sync_lola()
        except BaseException:
            self._stepper.close()
            raise
        self._operations: list = []  # commands and pushes for the next cycle, in order
        self._in_flight = False

    def _sync_lola(self) -> None:
        state = self._stepper.call('lola')
        self.lola.reset(state.positions, state.stiffnesses)

    @property
    def time(self) -> float:
        """Sim time of the last collected sample [s] (the physics may be a cycle ahead)."""
        return self.last_sample.time

    # --- commands (validated here, applied at the next cycle boundary) -------------------------
    def apply_joint_positions(self, indexes, positions) -> None:
        """Merge an ``effectors/joint_positions`` command; it acts from the next boundary.

        Raises:
            LolaCommandError: If rejected (nothing applied).
        """
        self.lola.apply_positions(indexes, positions)
        self._operations.append(('apply_joint_positions', _command(indexes, positions)))

    def apply_joint_stiffnesses(self, indexes, stiffnesses) -> None:
        """Merge an ``effectors/joint_stiffnesses`` command; it acts from the next boundary.

        Raises:
            LolaCommandError: If rejected (nothing applied).
        """
        self.lola.apply_stiffnesses(indexes, stiffnesses)
        self._operations.append(('apply_joint_stiffnesses', _command(indexes, stiffnesses)))

    def push(self, force, duration: float, link: str = '') -> None:
        """Push a link from the next cycle boundary on (see :meth:`NaoSim.push`).

        Raises:
            ValueError: On an unknown link, a negative or non-finite duration or a bad force.
        """
        force = validate_push(force, duration, link, self.link_names)
        self._operations.append(('push', (force, float(duration), link)))

    # --- stepping ---------------------------------------------------------------------------
    def reset(self, **kwargs) -> Any:
        """Reset the world (see :meth:`NaoSim.reset`); queued commands and pushes are dropped.

        Returns:
            The sample of the initial state.
        """
        if self._in_flight:
            self._stepper.collect()
            self._in_flight = False
        self._operations = []
        self.last_sample = self._stepper.call('reset', **kwargs)
        self._sync_lola()
        return self.last_sample

    def _start(self) -> None:
        operations, self._operations = self._operations, []
        self._stepper.start(operations, self.encoder_context)
        self._in_flight = True

    def step_cycle(self) -> Any:
        """At a cycle boundary: the state now, and the next cycle started with today's commands.

        Returns:
            The SimSample at the end of the cycle that just ended.
        """
        if not self._in_flight:  # after a reset: nothing to lag behind yet
            self._start()
        self._in_flight = False  # even if the step failed: its reply has been read
        sample, self.encoded = self._stepper.collect()
        self._start()
        self.last_sample = sample
        return sample

    def urdf_joint_positions(self) -> dict[str, float]:
        """True URDF joint positions of the physics now (a cycle ahead of `last_sample`)."""
        return self._stepper.call('urdf_joint_positions')

    def worker_cpu_seconds(self) -> float:
        """CPU time used by the child process so far [s] (0 in-process)."""
        return self._stepper.cpu_seconds()

    def close(self) -> None:
        """Stop the physics (and its process)."""
        self._stepper.close()


def _serve(fd: int) -> int:
    """The child's loop: build the simulator, then answer requests in order."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    conn = multiprocessing.connection.Connection(fd)
    sim = encoder = None
    try:
        while True:
            try:
                request = conn.recv()
            except (EOFError, ConnectionError):
                return 0  # the parent went away (closed, or exited with a reply unread)
            op = request[0]
            try:
                if op == 'init':
                    sim_cls, kwargs, encoder = request[1], request[2], request[3]
                    sim = sim_cls(**kwargs)
                    if hasattr(encoder, 'prepare'):
                        encoder.prepare()  # its start-up cost, at the child's
                    value = None
                elif op == 'step':
                    sample, encoded = _step_and_encode(sim, request[1], encoder, request[2])
                    value = (_pack_sample(sample), encoded)
                elif op == 'call':
                    method, args, kwargs = request[1], request[2], request[3]
                    value = (time.process_time() if method == '__cpu_seconds__'
                             else _run_call(sim, method, args, kwargs))
                elif op == 'close':
                    return 0
                else:
                    raise ValueError(f'unknown request {op!r}')
            except Exception as exc:  # noqa: BLE001 - every failure goes back to the parent
                value = exc
                status = 'error'
            else:
                status = 'ok'
            try:
                try:
                    conn.send((status, value))
                except (pickle.PicklingError, TypeError, AttributeError):
                    # an exception (or value) that does not pickle: its text does
                    conn.send(('error', SimulationProcessError(
                        f'{type(value).__name__}: {value}')))
            except ConnectionError:
                return 0  # the parent went away
    finally:
        if sim is not None:
            sim.close()
        conn.close()


if __name__ == '__main__':
    sys.exit(_serve(int(sys.argv[1])))
