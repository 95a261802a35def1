"""One executor for many independent tasks: in-process, a local Dask cluster, or an existing one.

``executor(scheduler, workers)`` is a context manager whose value maps a function over tasks and
returns the results in task order, whatever order they finish in::

    with executor("local", workers=2) as ex:
        results = ex.map(run_one, tasks, names=[...], progress=advance)

Schedulers
----------
``serial``
    Every task in this process, one after another.
``local`` (the default)
    A ``dask.distributed`` LocalCluster of worker processes with one thread each; ``workers``
    sizes it (default: the cores this process may use), within what the machine can start:
    no more workers than tasks, and at most 2 processes or 4 threads per core
    (:func:`worker_count`, which says so when it starts fewer than asked for). The workers are
    new processes (the spawn start method): a script that starts one must keep its top level
    under ``if __name__ == "__main__":``, as with :mod:`multiprocessing`.

    With ``executor(..., threads=True)`` the LocalCluster's workers are instead threads of this
    process (``processes=False``), one per worker. Such a cluster starts in a few hundredths of
    a second, its workers import nothing and load no compiled code, and results come back
    without being pickled, where a cluster of processes spends a second or two starting on two
    cores; but the tasks take turns at the GIL wherever they run Python rather than compiled
    kernels (which release it, :func:`lugretool._jit.jit`), zstd or numpy's loops. The commands
    choose by what they measured (benchmarks/bench_scheduler.py, bench_sweep.py, 2 cores):
    simulations, identification, validation and replay run on threads (8 logs: identify 0.5 s
    and validate 0.5 s on threads, 2.5 s each on processes; with 32 logs threads are still
    ahead; a large enough batch would do better on processes); ``check`` keeps processes (as a
    command on the shipped manifest, 5.1-5.5 s on threads, 4.3-5.2 s on processes, although in
    a warm process threads were ahead: what a fresh process does first goes better on processes).
``tcp://HOST:PORT``
    An existing Dask cluster at that scheduler address; ``workers`` must then be left unset.
    Its workers must have lugretool installed. A malformed address is a usage error; the
    scheduler must answer Dask's handshake within a few seconds (:data:`CONNECT_TIMEOUT`), else
    the executor stops with an error naming the address (:mod:`lugretool.scheduler_address`).

One task runs here
------------------
A batch of one task runs in this process whatever the scheduler says: a cluster would only add
its start-up (seconds) to it, and the result is the same. ``executor(..., tasks=n)`` with
``n <= 1`` starts no cluster and connects to none (its :attr:`Executor.scheduler` is
``serial``, after the scheduler and workers given are checked), and :meth:`Executor.map` of a
single task on a cluster runs it here too. Commands that take a batch of logs or entries rely
on this rule rather than on one of their own.

Errors
------
A task's error reaches the caller as a :class:`TaskError` naming the task, or, with
``map(..., keep_errors=True)``, as itself (its type, exit code and fields, so that a caller can
still tell one error from another), its message prefixed with the task's name unless it names
it already (an error about a log names the log). The same on every scheduler.

A task's result depends only on its arguments, so results are the same whatever the scheduler
(the tests hold them bit-identical). Local workers are started with this process's
environment, so they find numba's cache where this process does (``lugretool._jit``); a caller
that runs jitted code compiles it here first, and the workers load it instead of compiling.
Every task runs with one BLAS thread (:func:`task_threads`), in this process and on every
worker: a dot product that BLAS splits over threads adds in another order with another thread
count (``numpy.linalg.norm`` of a long array differs in the last bit), and workers that each
ran as many BLAS threads as there are cores would compete for them. Results on an existing
cluster are bit-identical to this process's when its workers run the same installation.
Dask's logging is kept at critical only and no dashboard is started, so that the terminal
stays clean.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import uuid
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

    def __init__(self, message: str, exit_code: int = 1):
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

    def __init__(self, scheduler: str, client=None, in_process: bool = False):
        self.scheduler = scheduler
        self._client = client
        self._in_process = in_process  # the cluster's workers are threads of this process
        self._cancelled: list[str] = []  # tokens of this executor's maps that were cancelled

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
    def _map_serial(function, tasks, labels, progress, keep_errors: bool) -> list[Any]:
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

    def _map_dask(self, function, tasks, labels, progress, keep_errors: bool) -> list[Any]:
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
        token = uuid.uuid4().hex if self._in_process else ""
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
            if token:
                _CANCELLED.add(token)
                self._cancelled.append(token)
            client.cancel(futures)
            raise
        return results


#: batches per worker that a map on a cluster splits its tasks into: enough that the last ones
#: even out how much each worker has left at the end (4 left a worker idle for most of a batch),
#: few enough that each costs the scheduler one round trip for several tasks
BATCHES_PER_WORKER = 8


#: tokens of cancelled maps on a cluster of this process's threads (:meth:`Executor.map`)
_CANCELLED: set[str] = set()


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
    with contextlib.nullcontext() if token else task_threads():
        for i, task in batch:
            if token and token in _CANCELLED:
                break
            try:
                outcomes.append((i, True, function(task)))
            except Exception as err:
                outcomes.append((i, False, err))
                break
    return outcomes


def _quiet_dask() -> None:
    for name in _LOGGERS:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def local_cluster(workers: int, threads: bool = False):
    """A ``distributed.LocalCluster`` of ``workers`` processes with one thread each (with
    ``threads``: ``workers`` threads of this process, see the module docstring), quiet: no
    dashboard, its HTTP endpoint on a free localhost port (two clusters never compete for the
    default port 8787), worker logs at critical only (a failing task is reported once, as a
    :class:`TaskError`, not also by the worker's log)."""
    import dask
    from distributed import LocalCluster

    _quiet_dask()
    # send every task to the workers at once (they queue them) instead of one round trip to the
    # scheduler per finished task: the tasks here are many, short and alike. The workers keep
    # glibc's own heap trimming: Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536, which hands freed
    # memory back at once, so that every run faults its arrays' pages in anew (a 60 s run took
    # 77 ms instead of 59 ms of CPU with it); no statistical profiler samples the tasks; and the
    # workers' periodic housekeeping, which shares the cores with the tasks, is cut to what a
    # batch of small tasks needs: no memory spilling or pausing (the nanny still ends a worker
    # at 95 % of its memory), the system monitor every 10 s, the event-loop check every 1 s
    # (benchmarks/bench_sweep.py, 2 workers on a noisy 2-core machine: 22-24 runs/s before, 25-26 after)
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
    with dask.config.set(config):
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
    _quiet_dask()
    from distributed import Client

    if scheduler == LOCAL:
        with contextlib.ExitStack() as stack:
            if threads:  # one BLAS thread for the cluster's life: its workers share this process
                stack.enter_context(task_threads())
            ex = Executor(LOCAL, in_process=threads)
            # forgotten once the cluster has closed, when no batch looks for them any more
            stack.callback(lambda: _CANCELLED.difference_update(ex._cancelled))
            cluster = local_cluster(worker_count(workers, tasks, threads), threads)
            stack.callback(cluster.close)
            ex._client = stack.enter_context(Client(cluster))
            yield ex
        return
    timeout = CONNECT_TIMEOUT if connect_timeout is None else connect_timeout
    probe_scheduler(scheduler, timeout)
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


def _connected_client(address: str, timeout: float):
    """A ``distributed.Client`` of the scheduler at ``address``, connected within ``timeout`` [s].

    A client whose start fails (a peer that speaks Dask's handshake and then stops answering)
    is closed here, within ``timeout``, and marked closed: left to itself, it would keep its
    event-loop thread and try to close again when collected, reporting a second timeout then."""
    from distributed import Client

    class _Client(Client):
        def start(self, **kwargs):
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
