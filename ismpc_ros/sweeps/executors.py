"""Where a sweep's points run: a local pool (the default, nothing to install) or Ray.

Both take the same tasks and call the same `sweep_point.run_point`, which runs the point's
walk as a process of its own; they differ only in where that call happens. Results come back
as points finish (`imap_unordered`), so the caller can record each one at once.

* `LocalExecutor(workers)`: `workers` threads (default: one per core), each supervising one
  walk process at a time, so at most `workers` walks run at once.
* `RayExecutor(address, workers)`: one Ray task (1 CPU) per point. Without an address it
  starts a local Ray instance of its own with `workers` CPUs (default: all) and stops it
  when closed; with `auto` or a
  `host:port` it joins a running cluster, whose nodes must have ismpc installed (the same
  version) and see the output directory at the same path, since each point writes its run
  directory where its task runs.
"""

from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
import os

from ismpc_core.errors import IsmpcError
from ismpc_ros.sweeps.point import allow_running, run_point, stop_running

EXECUTORS = ('local', 'ray')
NICENESS_ENV = 'RAY_worker_niceness'  # read by the raylet that ray.init starts


class ExecutorError(IsmpcError):
    """An executor cannot start (Ray not installed, cluster unreachable, bad worker count)."""


def default_workers() -> int:
    """One per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _error_row(task: dict, exc: BaseException) -> dict:
    from ismpc_ros.sweeps.point import metrics_of
    return {'point': task['id'], 'status': 'error', **task['params'],
            **metrics_of({}, task['metrics']), 'seconds': None, 'cpu_seconds': None,
            'peak_rss_mb': None, 'run_dir': str(task['run_dir']),
            'message': f'{type(exc).__name__}: {exc}'}


class LocalExecutor:
    """A pool of `workers` threads, each running one point's walk process at a time."""

    name = 'local'

    def __init__(self, workers: int | None = None):
        if workers is not None and workers < 1:
            raise ExecutorError(f'workers must be >= 1, got {workers}')
        self.workers = workers or default_workers()
        self._pool = ThreadPoolExecutor(self.workers, thread_name_prefix='sweep')

    def imap_unordered(self, tasks):
        """Yield each task's row as it finishes (a task that raises gives an error row).

        At most `workers` tasks are handed to the pool at a time (a million-point sweep is
        not a million futures), and when the caller stops (an interrupt, or it closes the
        generator) no new walk starts and the running ones are stopped (`stop_running`)."""
        allow_running()
        tasks = iter(tasks)
        futures = {}

        def submit() -> bool:
            task = next(tasks, None)
            if task is None:
                return False
            futures[self._pool.submit(run_point, task)] = task
            return True
        for _ in range(self.workers):
            if not submit():
                break
        try:
            while futures:
                done, _ = wait(list(futures), return_when=FIRST_COMPLETED)
                for future in done:
                    task = futures.pop(future)
                    try:
                        row = future.result()
                    except Exception as exc:  # recorded, the sweep goes on
                        row = _error_row(task, exc)
                    submit()
                    yield row
        finally:
            if futures:  # stopped before the end (an interrupt): stop what runs
                stop_running()
                for future in futures:
                    future.cancel()

    def close(self) -> None:
        stop_running()
        self._pool.shutdown(wait=True, cancel_futures=True)
        allow_running()  # none of this pool's threads is left to start a walk


class RayExecutor:
    """One Ray task per point, on a local Ray instance or on a cluster."""

    name = 'ray'

    def __init__(self, address: str | None = None, workers: int | None = None):
        try:
            import ray
        except ImportError as exc:
            raise ExecutorError("--executor ray needs Ray: pip install 'ismpc[cluster]' "
                                '(or pip install ray)') from exc
        if workers is not None and workers < 1:
            raise ExecutorError(f'workers must be >= 1, got {workers}')
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            kwargs = {'include_dashboard': False, 'log_to_driver': False,
                      'configure_logging': False}
            # the workers import ismpc as this process does (a checkout on PYTHONPATH too)
            kwargs['runtime_env'] = {'env_vars': {
                k: os.environ[k] for k in ('PYTHONPATH', 'ISMPC_CONFIG_DIR')
                if k in os.environ}}
            niceness = os.environ.get(NICENESS_ENV)
            if address is None:
                # 'local': a new instance even where a cluster runs (ray.init(None) would join
                # the machine's latest one)
                address = 'local'
                kwargs['num_cpus'] = workers or default_workers()
                # Ray starts its workers at niceness 15: on a shared machine the points would
                # then run behind every other process (a cluster's own setting is kept)
                os.environ.setdefault(NICENESS_ENV, '0')
            try:
                ray.init(address=address, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ExecutorError(f'cannot start or reach Ray at {address}: {exc}') from exc
            finally:
                if niceness is None:
                    os.environ.pop(NICENESS_ENV, None)
        self.workers = int(ray.cluster_resources().get('CPU', 1))
        self._remote = ray.remote(num_cpus=1, max_retries=0)(run_point)

    def imap_unordered(self, tasks):
        """Yield each task's row as it finishes (a lost worker gives an error row)."""
        ray = self._ray
        refs = {self._remote.remote(task): task for task in tasks}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        yield ray.get(ref)
                    except Exception as exc:  # a crashed worker; go on
                        yield _error_row(refs[ref], exc)
        finally:
            for ref in pending:
                ray.cancel(ref)  # a KeyboardInterrupt in run_point, which kills its walk

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()


def make_executor(name: str, *, workers: int | None = None, address: str | None = None):
    """The executor called `name` ('local' or 'ray').

    Raises:
        ExecutorError: unknown name, an address given to the local executor, Ray missing.
    """
    if name == 'local':
        if address is not None:
            raise ExecutorError('--address is for --executor ray')
        return LocalExecutor(workers)
    if name == 'ray':
        return RayExecutor(address, workers)
    raise ExecutorError(f'unknown executor {name!r}; available: {list(EXECUTORS)}')
