"""One executor for many independent tasks: in-process, a local Dask cluster, or an existing one.

``executor(scheduler, workers)`` is a context manager whose value maps a function over tasks and
returns the results in task order, whatever order they finish in::

    with executor("local", workers=2) as ex:
        results = ex.map(run_one, tasks, names=[...], progress=advance)

Schedulers: ``serial`` runs every task here, one after another; ``local`` (the default) starts
a ``dask.distributed`` LocalCluster of worker processes (``threads=True``: threads of this
process, for tasks whose time is in code that releases the GIL), at most one per task and
:data:`THREADS_PER_CORE` threads or :data:`PROCESSES_PER_CORE` processes per core
(:func:`worker_count`); ``tcp://HOST:PORT`` uses an existing cluster, probed within
:data:`CONNECT_TIMEOUT` first (:mod:`lugretool.scheduler_address`). Worker processes are
spawned: a script that starts them keeps its top level under ``if __name__ == "__main__":``.
Which commands use threads and which processes is measured by
``benchmarks/bench_scheduler.py`` and ``bench_sweep.py`` (``benchmarks/README.md``).

A batch of one task runs in this process whatever the scheduler says (``tasks=n`` with
``n <= 1`` starts no cluster). A task's error reaches the caller as a :class:`TaskError` naming
the task or, with ``map(..., keep_errors=True)``, as itself, its message prefixed with the
task's name; the first failing task in task order is raised, on every scheduler.

Results depend only on the tasks' arguments, so they are the same on every scheduler: every
task runs with one BLAS thread (:func:`task_threads`; a dot product split over threads sums in
another order), and the caller compiles jitted code before a cluster starts, so that its
workers load it from numba's cache. While a cluster lives its Dask loggers are quiet and no
dashboard is started; afterwards the loggers, and the environment a cluster of processes sets
for its workers, are as before.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import uuid
import weakref
from collections.abc import Callable, Iterator, Sequence
from typing import Any, NoReturn

from lugretool.errors import LugretoolError, UsageError
from lugretool.scheduler_address import parse_address, probe_scheduler

SERIAL = "serial"
LOCAL = "local"
_LOGGERS = ("distributed", "bokeh", "tornado")
#: what the executor tells its caller (a cluster smaller than asked for)
_log = logging.getLogger("lugretool.executor")
#: seconds within which an existing cluster's scheduler must answer (:func:`executor`)
CONNECT_TIMEOUT = 5.0


class TaskError(LugretoolError):
    """A task failed; the message names the task. The exit code is that of the task's error."""

    def __init__(self, message: str, exit_code: int = 1) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def available_cores() -> int:
    """The number of cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        return max(1, os.cpu_count() or 1)


def check_scheduler(scheduler: str, workers: int | None) -> None:
    """Raise :class:`UsageError` unless ``scheduler`` and ``workers`` make sense together; an
    address must have the form ``tcp://HOST:PORT`` (:func:`lugretool.scheduler_address.parse_address`)."""
    if scheduler not in (SERIAL, LOCAL):
        parse_address(scheduler)
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise UsageError(f"workers {workers!r} must be an integer >= 1")
        if scheduler.startswith("tcp://"):
            raise UsageError(f"workers cannot be set for an existing cluster ({scheduler}); its size is its own")
        if scheduler == SERIAL:
            raise UsageError("workers cannot be set for the serial scheduler; it runs in this process")


#: most workers a local cluster starts per core, of threads of this process and of processes:
#: the tasks are compiled or numpy code that keeps a core busy, so more workers than cores only
#: share the cores, and each worker costs its start-up (a Dask worker object and its thread; a
#: process also imports lugretool and loads the compiled code, about 0.5 s and 150 MB). Asking
#: for tens of thousands of them hung the start of the cluster.
THREADS_PER_CORE = 4
PROCESSES_PER_CORE = 2


def worker_count(workers: int | None, tasks: int | None = None, threads: bool = False) -> int:
    """The workers a local cluster starts: ``workers`` (default: :func:`available_cores`), at
    most :data:`THREADS_PER_CORE` (``threads``) or :data:`PROCESSES_PER_CORE` per core and at
    most ``tasks`` when known. Fewer than ``workers`` is said as a warning of the
    ``lugretool`` logger (the command line prints it on stderr)."""
    cores = available_cores()
    per_core = THREADS_PER_CORE if threads else PROCESSES_PER_CORE
    count = min(cores if workers is None else workers, per_core * cores)
    if tasks is not None:
        count = max(1, min(count, tasks))
    if workers is not None and count < workers:
        reasons = []
        if count == per_core * cores:
            kind = "threads" if threads else "worker processes"
            reasons.append(f"a local cluster runs at most {per_core} {kind} per core ({cores} cores here)")
        if tasks is not None and count == tasks:
            reasons.append(f"the batch has {tasks} tasks")
        _log.warning("%d workers asked for, starting %d: %s", workers, count, " and ".join(reasons))
    return count


@contextlib.contextmanager
def task_threads() -> Iterator[None]:
    """The threading every task runs with: BLAS (numpy's dot products, LAPACK) on one thread, the
    same in this process and on any worker, whatever its environment (the module docstring).
    A caller that runs tasks in this process without :meth:`Executor.map` wraps them in it."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


def _task_error(name: str, err: BaseException, keep: bool = False) -> LugretoolError:
    """The error to raise for task ``name`` that raised ``err`` (see the module docstring)."""
    if isinstance(err, LugretoolError):
        if not keep:
            return TaskError(f"{name}: {err}", err.exit_code)
        if name not in str(err):
            err.args = (f"{name}: {err}", *err.args[1:])
        return err
    return TaskError(f"{name} failed: {type(err).__name__}: {err}")


def _raise_task_error(name: str, err: BaseException, keep: bool) -> NoReturn:
    raise _task_error(name, err, keep) from (None if isinstance(err, LugretoolError) else err)


class Executor:
    """Maps a function over tasks on one scheduler; made by :func:`executor`."""

    def __init__(self, scheduler: str, client: Any = None, in_process: bool = False) -> None:
        self.scheduler = scheduler
        self._client = client
        self._in_process = in_process  # the cluster's workers are threads of this process
        #: the cancel event of each map on a cluster of this process's threads, kept for the
        #: executor's life: a batch of a cancelled map that starts late still finds it set
        self._cancels: list[threading.Event] = []

    @property
    def address(self) -> str | None:
        """The cluster's scheduler address (``tcp://HOST:PORT``); None for the serial scheduler."""
        return None if self._client is None else self._client.scheduler.address

    @property
    def workers(self) -> int:
        """Workers (processes or threads) that run tasks (1 for the serial scheduler)."""
        if self._client is None:
            return 1
        return max(1, len(self._client.scheduler_info().get("workers", {})))

    def map(
        self,
        function: Callable[[Any], Any],
        tasks: Sequence[Any],
        names: Sequence[str] | None = None,
        progress: Callable[[int], None] | None = None,
        keep_errors: bool = False,
    ) -> list[Any]:
        """``[function(task) for task in tasks]``, run on the scheduler, in task order.

        A single task runs in this process, also on a cluster (the module docstring).

        Parameters
        ----------
        function : callable
            A module-level function (workers import it by name) of one argument.
        tasks : sequence
            The arguments, each picklable.
        names : sequence of str, optional
            A name per task for error messages (default ``task <index>``).
        progress : callable, optional
            Called with the number of tasks just completed: 1 at a time in this process, a
            batch at a time on a cluster (tasks go to the workers in a few batches each).
        keep_errors : bool
            Raise a task's :class:`~lugretool.errors.LugretoolError` as itself (named, see the
            module docstring) instead of as a :class:`TaskError`.

        Raises
        ------
        TaskError
            The error of the first failing task in task order (on every scheduler), with the
            task's name; the other tasks are cancelled.
        """
        tasks = list(tasks)
        labels = list(names) if names is not None else [f"task {i}" for i in range(len(tasks))]
        if len(labels) != len(tasks):
            raise ValueError(f"{len(labels)} names for {len(tasks)} tasks")
        if self._client is None or len(tasks) <= 1:
            return self._map_serial(function, tasks, labels, progress, keep_errors)
        return self._map_dask(function, tasks, labels, progress, keep_errors)

    @staticmethod
    def _map_serial(function: Any, tasks: Any, labels: Any, progress: Any, keep_errors: bool) -> list[Any]:
        results = []
        with task_threads():
            for task, label in zip(tasks, labels, strict=True):
                try:
                    results.append(function(task))
                except Exception as err:
                    _raise_task_error(label, err, keep_errors)
                if progress is not None:
                    progress(1)
        return results

    def _map_dask(self, function: Any, tasks: Any, labels: Any, progress: Any, keep_errors: bool) -> list[Any]:
        import dask
        from distributed import as_completed

        client = self._client
        # batches of tasks, a few per worker: short runs (tens of ms) would otherwise spend a
        # good part of their time in the scheduler's per-task round trip
        workers = max(1, sum(client.nthreads().values()))
        size = max(1, math.ceil(len(tasks) / (BATCHES_PER_WORKER * workers)))
        batches = [list(enumerate(tasks))[i : i + size] for i in range(0, len(tasks), size)]
        # threads of this process cannot be stopped, as worker processes are: a map that is
        # cancelled (a task failed, Ctrl-C) tells its running batches to stop at their next task
        token, cancel = "", threading.Event()
        if self._in_process:
            token = uuid.uuid4().hex
            _CANCEL_EVENTS[token] = cancel
            self._cancels.append(cancel)
        # the tasks' data (logs, simulated runs) are what goes to the workers: no warning about a
        # large graph, whose advice (load the data on the cluster) does not apply here
        with dask.config.set({"distributed.admin.large-graph-warning-threshold": "64GB"}):
            futures = client.map(
                _run_batch,
                [function] * len(batches),
                batches,
                [token] * len(batches),
                pure=False,
            )
        results: list[Any] = [None] * len(tasks)
        done = [False] * len(batches)
        failed: dict[int, tuple[int, BaseException]] = {}  # batch -> its failing task and error
        try:
            for future in as_completed(futures):
                batch = futures.index(future)
                try:
                    outcomes = future.result()
                except Exception as err:  # the cluster's own error (a worker died)
                    raise _task_error(labels[batches[batch][0][0]], err) from err
                done[batch] = True
                for i, ok, value in outcomes:
                    if ok:
                        results[i] = value
                    else:
                        failed[batch] = (i, value)
                future.release()
                if progress is not None:
                    progress(sum(1 for _, ok, _ in outcomes if ok))
                # the first failing task in task order, as in this process: raised once every
                # batch before it has finished
                if failed and all(done[: min(failed)]):
                    i, value = failed[min(failed)]
                    _raise_task_error(labels[i], value, keep_errors)
        except BaseException:
            cancel.set()
            client.cancel(futures)
            raise
        return results


#: batches per worker that a map on a cluster splits its tasks into: enough that the last ones
#: even out how much each worker has left at the end (4 left a worker idle for most of a batch),
#: few enough that each costs the scheduler one round trip for several tasks
BATCHES_PER_WORKER = 8


#: the cancel event of each map on a cluster of this process's threads, by its token: a batch is
#: sent the token (its arguments are pickled, an event cannot be) and looks the event up. Weak:
#: the executor holds the events, so an entry goes with its executor and nothing outlives it.
_CANCEL_EVENTS: weakref.WeakValueDictionary[str, threading.Event] = weakref.WeakValueDictionary()


def _run_batch(
    function: Callable[[Any], Any], batch: list[tuple[int, Any]], token: str = ""
) -> list[tuple[int, bool, Any]]:
    """``(index, True, function(task))`` for each task of ``batch``, in order; the first task
    that raises ends the batch as ``(index, False, error)``.

    ``token`` names the map on workers that are threads of the caller. There the batch stops
    before its next task once the map is cancelled (its remaining outcomes are never read), and
    it leaves BLAS's thread count alone: that is one setting per process, which
    :func:`executor` holds at one for the cluster's life (two workers that each set and
    restored it would restore it under each other's feet)."""
    outcomes: list[tuple[int, bool, Any]] = []
    cancel = _CANCEL_EVENTS.get(token) if token else None
    with contextlib.nullcontext() if token else task_threads():
        for i, task in batch:
            if cancel is not None and cancel.is_set():
                break
            try:
                outcomes.append((i, True, function(task)))
            except Exception as err:
                outcomes.append((i, False, err))
                break
    return outcomes


def _dask_loggers() -> list[logging.Logger]:
    """Dask's loggers (``distributed``, ``bokeh``, ``tornado`` and those under them) that exist now."""
    names = [n for n in logging.Logger.manager.loggerDict if n.split(".")[0] in _LOGGERS]
    return [logging.getLogger(n) for n in dict.fromkeys([*_LOGGERS, *names])]


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's loggers at critical only while a cluster lives (a failing task is reported once, as
    a :class:`TaskError`, not also by a worker's log); afterwards every level Dask's loggers and
    their handlers had is restored, and the in-memory log handlers a cluster's scheduler and
    workers add to them (``DequeHandler``, for their ``get_logs``) go with the cluster."""
    before = {logger: (logger.level, [(h, h.level) for h in logger.handlers]) for logger in _dask_loggers()}
    for logger in before:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        from distributed.utils import DequeHandler

        for logger in _dask_loggers():
            level, handlers = before.get(logger, (logging.NOTSET, []))
            logger.setLevel(level)
            for handler, handler_level in handlers:
                handler.setLevel(handler_level)
            kept = {h for h, _ in handlers}
            for handler in list(logger.handlers):
                if isinstance(handler, DequeHandler) and handler not in kept:
                    logger.removeHandler(handler)


@contextlib.contextmanager
def _environ_restored(environ: dict[str, str]) -> Iterator[None]:
    """Run the block, then make ``os.environ`` equal to ``environ`` again."""
    try:
        yield
    finally:
        for key in [k for k in os.environ if k not in environ]:
            del os.environ[key]
        for key, value in environ.items():
            if os.environ.get(key) != value:
                os.environ[key] = value


def local_cluster(workers: int, threads: bool = False) -> Any:
    """A ``distributed.LocalCluster`` of ``workers`` processes with one thread each (with
    ``threads``: ``workers`` threads of this process, see the module docstring), quiet: no
    dashboard, its HTTP endpoint on a free localhost port (two clusters never compete for the
    default port 8787), worker logs at critical only (a failing task is reported once, as a
    :class:`TaskError`, not also by the worker's log)."""
    import dask
    from distributed import LocalCluster

    # send every task to the workers at once (they queue them) instead of one round trip to the
    # scheduler per finished task: the tasks here are many, short and alike. The workers keep
    # glibc's own heap trimming (Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536, which hands freed
    # memory back at once, so that every run faults its arrays' pages in anew), run no
    # statistical profiler, and do only the housekeeping a batch of small tasks needs: no memory
    # spilling or pausing (the nanny still ends a worker at 95 % of its memory), the system
    # monitor every 10 s, the event-loop check every 1 s (benchmarks/README.md, bench_sweep.py)
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    config = {
        "distributed.scheduler.worker-saturation": "inf",
        "distributed.worker.profile.enabled": False,
        "distributed.nanny.pre-spawn-environ": environ,
        "distributed.worker.memory.target": False,
        "distributed.worker.memory.spill": False,
        "distributed.worker.memory.pause": False,
        "distributed.admin.system-monitor.interval": "10s",
        "distributed.admin.tick.interval": "1s",
    }
    # a cluster of processes sets variables in this process's environment for the workers it
    # spawns (OMP_NUM_THREADS, PYTHONHASHSEED, ...) and leaves them: they are put back once the
    # workers have started (each task runs with one BLAS thread anyway, task_threads)
    environ = dict(os.environ)
    with dask.config.set(config), _environ_restored(environ):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=not threads,
            dashboard_address=None,
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL,
        )


@contextlib.contextmanager
def executor(
    scheduler: str = LOCAL,
    workers: int | None = None,
    connect_timeout: float | None = None,
    tasks: int | None = None,
    threads: bool = False,
) -> Iterator[Executor]:
    """An :class:`Executor` on ``scheduler`` (see the module docstring); closed on exit.

    ``connect_timeout`` [s] (default :data:`CONNECT_TIMEOUT`) bounds the wait for an existing
    cluster's scheduler: its address is probed first, so that a refused port, a peer that says
    nothing and one that is not a Dask scheduler (an HTTP server) fail within it
    (:mod:`lugretool.scheduler_address`). ``tasks``, the number of tasks the caller will map,
    when known: with one task (or none) the executor runs in this process whatever ``scheduler``
    says (the module docstring), and a local cluster has no more workers than tasks
    (:func:`worker_count`). ``threads``: a local cluster's workers are threads of this process,
    for tasks whose time is mostly in code that releases the GIL (the module docstring); it
    changes nothing for the other schedulers.

    Raises
    ------
    UsageError
        If the scheduler is unknown or a malformed address, ``workers`` is not a positive integer
        or is given for an existing cluster.
    LugretoolError
        If the cluster at a ``tcp://`` address cannot be reached, or what answers there is not a
        Dask scheduler, within ``connect_timeout``.
    """
    check_scheduler(scheduler, workers)
    if scheduler == SERIAL or (tasks is not None and tasks <= 1):
        yield Executor(SERIAL)
        return
    from distributed import Client

    if scheduler == LOCAL:
        with contextlib.ExitStack() as stack:
            stack.enter_context(_quiet_dask())
            if threads:  # one BLAS thread for the cluster's life: its workers share this process
                stack.enter_context(task_threads())
            ex = Executor(LOCAL, in_process=threads)
            cluster = local_cluster(worker_count(workers, tasks, threads), threads)
            stack.callback(cluster.close)
            ex._client = stack.enter_context(Client(cluster))
            yield ex
        return
    timeout = CONNECT_TIMEOUT if connect_timeout is None else connect_timeout
    probe_scheduler(scheduler, timeout)
    with _quiet_dask():
        try:
            client = _connected_client(scheduler, timeout)
        except (OSError, TimeoutError) as err:
            raise LugretoolError(f"cannot reach the Dask scheduler at {scheduler}: {err}") from None
        except Exception as err:  # a Dask peer that is not a scheduler (a worker) fails its first call
            raise LugretoolError(f"cannot use {scheduler} as a Dask scheduler: {type(err).__name__}: {err}") from None
        try:
            yield Executor(scheduler, client)
        finally:
            client.close()


def _connected_client(address: str, timeout: float) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``, connected within ``timeout`` [s].

    A client whose start fails (a peer that speaks Dask's handshake and then stops answering)
    is closed here, within ``timeout``, and marked closed: left to itself, it would keep its
    event-loop thread and try to close again when collected, reporting a second timeout then."""
    from distributed import Client

    class _Client(Client):
        def start(self, **kwargs: Any) -> Any:
            try:
                super().start(**kwargs)
            except BaseException:
                with contextlib.suppress(Exception):
                    self.close(timeout=timeout)
                self.status = "closed"
                with contextlib.suppress(Exception):
                    self._loop_runner.stop()
                raise

    return _Client(address, timeout=f"{timeout}s", set_as_default=False)
