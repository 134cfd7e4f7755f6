"""The executor seam: how a batch of independent jobs is run.

An :class:`Executor` takes a picklable module-level function and a list of items and yields
``(item, result)`` as each job completes, in completion order.  ``fn`` must handle its own
ordinary exceptions (the runner's job function turns them into error records); an exception
that escapes ``fn`` (KeyboardInterrupt, a worker that died) propagates out of :meth:`run`
after the executor has stopped every job it started.

Implementations: :class:`SerialExecutor` (in-process, for tests and ``--jobs 1``) and
:class:`LocalPoolExecutor` (``concurrent.futures.ProcessPoolExecutor`` over the local cores).
A cluster engine only needs to implement ``run`` the same way.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterable, Iterator, Protocol, Sequence, TypeVar

from ..errors import DQAdmittanceError
from . import lifeline

T = TypeVar("T")
R = TypeVar("R")
_END = object()


class WorkerDiedError(DQAdmittanceError, RuntimeError):
    """A worker process died (killed, out of memory, crashed in native code)."""


class Executor(Protocol):
    """Runs ``fn(item)`` for every item; yields ``(item, result)`` as jobs complete."""

    jobs: int

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[tuple[T, R]]: ...


class SerialExecutor:
    """Runs the jobs one after another in this process."""

    jobs = 1

    def run(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]:
        for item in items:
            yield item, fn(item)

    def __repr__(self) -> str:
        return "SerialExecutor()"


def _ignore_sigint() -> None:
    """Ctrl-C (SIGINT) and SIGTERM are handled by the main process only: it lets the running
    trials finish (see :class:`LocalPoolExecutor`).  A worker stops when the pool sends it the
    end-of-work sentinel, when it is killed, or when the main process dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


#: environment variables that size the thread pools of OpenBLAS, MKL, OpenMP and friends when
#: their library is loaded (set in every worker; the libraries already loaded are told directly)
THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
              "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
#: the thread-count setters of the native libraries NumPy/SciPy/Pinocchio may have loaded
#: (the wheels' OpenBLAS builds prefix theirs: ``scipy_openblas_set_num_threads[64_]``)
_THREAD_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
                   "openblas_set_num_threads", "MKL_Set_Num_Threads", "omp_set_num_threads")
_THREAD_LIBS = ("openblas", "mkl_rt", "libmkl", "libgomp", "libiomp", "libomp", "blis")


def pin_native_threads(n: int = 1) -> list[str]:
    """One thread per worker for the BLAS/OpenMP libraries (threadpoolctl's job, done without
    it): sets :data:`THREAD_ENV` for libraries loaded later, and calls the thread-count setter
    of every such library already loaded in this process (found in ``/proc/self/maps``).  A
    worker runs one trial on one core; an OpenBLAS pool woken by a small LAPACK call (SciPy's
    ``expm`` in ``Admittance.__init__``) would spin on the core of another worker.  Returns
    ``"<library>:<setter>"`` for each library it told."""
    import ctypes

    for key in THREAD_ENV:
        os.environ[key] = str(int(n))
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({line.split()[-1] for line in fh if line.rstrip().endswith(".so") or ".so." in line})
    except OSError:  # pragma: no cover - not Linux
        return []
    told = []
    for path in paths:
        name = os.path.basename(path).lower()
        if not any(tag in name for tag in _THREAD_LIBS):
            continue
        try:
            lib = ctypes.CDLL(path)  # already loaded: a handle to it, nothing is loaded anew
        except OSError:  # pragma: no cover
            continue
        for setter in _THREAD_SETTERS:
            fn = getattr(lib, setter, None)
            if fn is not None:
                fn.argtypes, fn.restype = [ctypes.c_int], None
                fn(int(n))
                told.append(f"{os.path.basename(path)}:{setter}")
                break
    return told


def _init_worker(main_pid: int) -> None:
    """Worker initializer: SIGINT and SIGTERM are ignored (the main process decides), and the
    worker dies with the main process ``main_pid``
    (:mod:`.lifeline`): a watchdog thread on the main process, plus, where the worker's parent
    is a forkserver, the kernel's parent-death signal (the forkserver itself dies with the main
    process).  A worker whose main process has died never writes a trial afterwards.  The BLAS and
    OpenMP libraries get one thread each (:func:`pin_native_threads`)."""
    pin_native_threads(1)
    _ignore_sigint()
    if os.getppid() != main_pid:  # forked by a forkserver (single-threaded): die with it
        lifeline.set_parent_death_signal()
    lifeline.watch(main_pid)


#: modules a ``forkserver`` imports once, so that every worker forked from it starts warm;
#: the first, :mod:`.lifeline`, makes the forkserver exit when the main process dies
PRELOAD = ("dqadmittance.experiments.lifeline", "numpy", "dqadmittance.experiments.campaign",
           "dqadmittance.experiments.sim_adapter", "dqadmittance.sim.trial", "dqadmittance.controllers",
           "dqadmittance.analysis.metrics")


def default_jobs() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class LocalPoolExecutor:
    """A pool of ``jobs`` worker processes on this machine (default: every usable core).

    At most ``jobs`` jobs are in flight.  Workers (and the forkserver) ignore SIGINT and
    SIGTERM, so signalling the whole process group acts as signalling the main process: on
    KeyboardInterrupt (Ctrl-C, or SIGTERM turned into one by ``dqadmittance`` — see
    :func:`dqadmittance.cli.main`) or any error in the parent no new job starts, the running
    ones are allowed to finish (and store their trial), then the exception propagates; a second
    Ctrl-C / SIGTERM while waiting kills the workers at once (their unfinished trials are
    simply run again next time).  When the main process dies (SIGKILL, out of memory), the
    workers and the forkserver exit within milliseconds and write nothing more
    (:mod:`.lifeline`).

    Args:
        jobs: number of worker processes.
        start_method: ``multiprocessing`` start method.  Default ``"forkserver"`` where the
            platform has it (workers are forked from a clean server process that has imported
            :data:`PRELOAD` once: fast to start and safe, unlike forking a parent that runs
            threads), else the platform's default.  The job function and its arguments must be
            importable by module name (module-level functions and classes).
    """

    def __init__(self, jobs: int | None = None, start_method: str | None = None):
        self.jobs = default_jobs() if jobs is None else int(jobs)
        if self.jobs < 1:
            raise DQAdmittanceError(f"jobs must be >= 1, got {jobs}")
        if start_method is None and "forkserver" in multiprocessing.get_all_start_methods():
            start_method = "forkserver"
        self.start_method = start_method

    def __repr__(self) -> str:
        return f"LocalPoolExecutor(jobs={self.jobs})"

    def run(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]:
        """``items`` may be a lazy iterable: the next item is taken only when a worker is free
        (so an item may depend on the results of the ones before)."""
        queue = iter(items)
        first = next(queue, _END)
        if first is _END:
            return
        queue = itertools.chain([first], queue)
        workers = min(self.jobs, len(items)) if isinstance(items, Sequence) else self.jobs
        ctx = multiprocessing.get_context(self.start_method)
        if self.start_method == "forkserver":
            ctx.set_forkserver_preload([m for m in PRELOAD if _importable(m)])
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
        )
        in_flight: dict[Any, T] = {}
        try:
            for item in queue:  # fill the pool, then keep it full
                in_flight[pool.submit(fn, item)] = item
                if len(in_flight) >= self.jobs:
                    break
            while in_flight:
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for fut in done:
                    item = in_flight.pop(fut)
                    try:
                        result = fut.result()
                    except BrokenProcessPool as err:
                        raise WorkerDiedError(
                            "a worker process died (killed, out of memory or a crash in native code); "
                            "the trials already finished are kept — run the command again to resume"
                        ) from err
                    nxt = next(queue, _END)
                    if nxt is not _END:
                        in_flight[pool.submit(fn, nxt)] = nxt
                    yield item, result
        except BaseException:
            # interrupted (Ctrl-C, an exception from a job, the consumer stopped): start nothing
            # new, but let the jobs already running finish, so that no finished trial is lost
            running = [f for f in in_flight if not f.cancel() and not f.done()]
            if running:
                print(
                    f"stopping: waiting for {len(running)} running job(s) to finish and be stored "
                    "(press Ctrl-C again to abandon them)",
                    file=sys.stderr,
                    flush=True,
                )
                try:
                    wait(running)
                except BaseException:
                    _stop_pool(pool)
                    raise
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


def _importable(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel pending jobs and kill the workers now (SIGKILL: they ignore SIGTERM; their running
    trials are lost, which is safe: a trial only counts once its record has been written
    atomically)."""
    processes = list(getattr(pool, "_processes", {}).values() or [])
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.kill()
    for proc in processes:
        proc.join(timeout=5)


def make_executor(jobs: int | None = None, cluster: str | None = None, *, connect_timeout: float | None = None) -> Executor:
    """``cluster`` (a Dask scheduler address) → :class:`~.distributed.DaskExecutor` (its address
    checked now; ``connect_timeout``: seconds to reach the scheduler, default
    :data:`~.distributed.DEFAULT_CONNECT_TIMEOUT`); else ``jobs == 1`` → :class:`SerialExecutor`,
    otherwise a :class:`LocalPoolExecutor`."""
    if cluster is not None:
        if jobs is not None:
            raise DQAdmittanceError("--jobs and --cluster exclude each other: the cluster's workers set the parallelism")
        from .distributed import DEFAULT_CONNECT_TIMEOUT, DaskExecutor

        return DaskExecutor(cluster, connect_timeout=DEFAULT_CONNECT_TIMEOUT if connect_timeout is None else connect_timeout)
    if connect_timeout is not None:
        raise DQAdmittanceError("--cluster-timeout applies to --cluster (the time to reach its scheduler)")
    if jobs is not None and int(jobs) < 1:
        raise DQAdmittanceError(f"--jobs must be >= 1, got {jobs}")
    if jobs == 1:
        return SerialExecutor()
    return LocalPoolExecutor(jobs)


__all__ = ["THREAD_ENV", "Executor", "LocalPoolExecutor", "SerialExecutor", "WorkerDiedError", "default_jobs", "make_executor", "pin_native_threads"]
