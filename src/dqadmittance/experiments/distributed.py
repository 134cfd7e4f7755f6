"""A cluster engine behind the executor seam: :class:`DaskExecutor` (Dask distributed).

``DaskExecutor("tcp://HOST:8786")`` connects to a running Dask scheduler (``dask scheduler``,
with ``dask worker`` processes on any number of machines, or a dask-jobqueue cluster on
SLURM/PBS) and runs the same picklable job function the local pool runs
(:func:`~dqadmittance.experiments.campaign.execute_trial` with a ``_Job``).  See
``docs/DISTRIBUTED.md`` for the commands.

The address is checked when the executor is made (:func:`check_address`, with Dask's own
parser: ``tcp``, ``tls``, ``ws`` or ``wss``, a host, a port 1-65535), so a malformed one is
refused before anything connects.  Connecting first probes the scheduler with
``distributed.comm.connect`` for at most ``connect_timeout`` seconds (default
:data:`DEFAULT_CONNECT_TIMEOUT`), so a refused port, an unknown host or a silent endpoint ends
in a :class:`ClusterError` after that long; only then is the ``Client`` made.

Contract (the one of :class:`~dqadmittance.experiments.executors.Executor`):

* at most ``in_flight_per_thread`` (default 2) × the cluster's worker threads jobs are
  submitted at a time, so a large campaign does not flood the scheduler, and results come
  back in completion order;
* the workers write their trial to the results store themselves, so the store path must be
  visible, under the same path, from every worker (a shared filesystem).  Before any job is
  submitted every connected worker is asked to read a token file the client wrote into each
  store root (:class:`StoreNotVisibleError` if one cannot), and every job checks its store root
  exists on the worker before it starts (a worker that joins later is checked too);
* every worker must run the same code and the same versions of the packages that produce a
  result (checked at the start: :class:`ClusterError` naming the difference);
* a worker that dies while running a job (killed, out of memory, a crash in native code): the
  scheduler runs the job again on another worker; a job on which ``allowed_failures + 1``
  workers died ends as an error record (``status = "error"``, written as ``.error.json``, so
  the next run retries it), never as a hang.  The executor sets the scheduler's
  ``distributed.scheduler.allowed-failures`` to ``allowed_failures`` (default 3) when it
  connects.  A trial only counts once its record has been written atomically, and the record
  file is named by the trial id, so a retried trial is stored once and counted once;
* KeyboardInterrupt (or any exception, or the consumer stopping): nothing new is submitted,
  the queued jobs are cancelled, the jobs already running on a worker are allowed to finish
  (and store their trial), then the exception propagates; a second Ctrl-C cancels them too
  (a worker thread cannot be stopped, so a running trial may still finish and be stored).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import os
import re
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence, TypeVar

from ..errors import DQAdmittanceError
from .executors import WorkerDiedError

T = TypeVar("T")
R = TypeVar("R")
_END = object()

#: workers that may die while running one job before it ends as an error (Dask's default too)
DEFAULT_ALLOWED_FAILURES = 3
#: seconds to reach the scheduler before giving up (``--cluster-timeout``), and the most allowed
DEFAULT_CONNECT_TIMEOUT = 5.0
MAX_CONNECT_TIMEOUT = 3600.0
#: the address schemes of a scheduler on another machine (Dask's network transports; its
#: ``inproc`` only reaches a scheduler in this process, and its ``ucx`` needs distributed-ucxx)
SCHEMES = ("tcp", "tls", "ws", "wss")
_PROBE_PREFIX = ".cluster-probe-"
_ALLOWED = (
    "allowed: SCHEME://HOST:PORT with SCHEME one of tcp, tls, ws, wss, HOST a host name or IP address "
    "(IPv6 in brackets) and PORT an integer from 1 to 65535, e.g. tcp://head-node:8786"
)
_HOST_NAME = re.compile(r"[A-Za-z0-9_]([A-Za-z0-9_.-]*[A-Za-z0-9_.])?")
_IPV6 = re.compile(r"[0-9A-Fa-f:.]+(%[A-Za-z0-9_.-]+)?")
_CLOSE_TIMEOUT = 2.0  # closing a client whose start failed (its loop thread still runs: quick)


class ClusterError(DQAdmittanceError, RuntimeError):
    """The cluster cannot run the jobs (no scheduler, no workers, mismatched software)."""


class StoreNotVisibleError(ClusterError):
    """A worker cannot see the results store (it is not on a filesystem shared with the client)."""


def _store_help(root: str) -> str:
    return (
        f"the workers write each trial into the results directory themselves, so {root!r} must be on a "
        "filesystem that every worker mounts under the same path (e.g. NFS: --out /shared/results); "
        "see docs/DISTRIBUTED.md"
    )


# --------------------------------------------------------------------------------------------
# the address, the timeout and the connection


def _distributed():
    try:
        import distributed
    except ImportError as err:  # pragma: no cover - an optional extra
        raise ClusterError("--cluster needs Dask distributed: pip install 'dqadmittance[cluster]'") from err
    return distributed


def check_address(address: Any) -> str:
    """``address`` (stripped of surrounding blanks) if it is a scheduler address this executor
    can connect to, else :class:`ClusterError` saying what is allowed; nothing is connected.

    Split by Dask's own parser (``distributed.comm.parse_address`` and the transport's
    ``get_address_host_port``); the scheme must be one of :data:`SCHEMES` and a transport Dask
    has, the host non-empty (a name or an IP address), the port an integer from 1 to 65535.
    """
    if not isinstance(address, str) or not address.strip():
        raise ClusterError(f"cluster address must be a Dask scheduler address, got {address!r}; {_ALLOWED}")
    text = address.strip()

    def bad(reason: str) -> ClusterError:
        return ClusterError(f"cluster address {text!r} is not a Dask scheduler address ({reason}); {_ALLOWED}")

    _distributed()
    from distributed.comm import parse_address, registry

    try:
        scheme, loc = parse_address(text, strict=True)
    except ValueError:
        hint = f"; did you mean tcp://{text}?" if re.fullmatch(r"[A-Za-z0-9_.-]+:[0-9]+", text) else ""
        raise bad(f"no SCHEME:// in front{hint}") from None
    if scheme not in SCHEMES or scheme not in registry.backends:
        raise bad(f"unknown scheme {scheme + '://'!r}")
    try:
        host, port = registry.backends[scheme].get_address_host_port(loc)
    except ValueError as err:
        if str(err).startswith("missing port"):
            raise bad("no :PORT") from None
        if not str(err).startswith("invalid literal for int()"):
            raise bad(str(err)) from None
        port = None
    port_text = loc.rpartition(":")[2]
    if port is None or not (port_text.isascii() and port_text.isdigit()):
        raise bad(f"the port {port_text!r} is not an integer")
    if not 1 <= port <= 65535:
        raise bad(f"the port {port} is not from 1 to 65535")
    if not host:
        raise bad("no host")
    if not (_IPV6 if loc.startswith("[") else _HOST_NAME).fullmatch(host):
        raise bad(f"the host {host!r} is not a host name or IP address")
    return text


def check_timeout(value: Any, name: str = "connect_timeout") -> float:
    """``value`` as a float if it is a number of seconds above 0 and at most
    :data:`MAX_CONNECT_TIMEOUT`, else :class:`ClusterError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= MAX_CONNECT_TIMEOUT:
        raise ClusterError(f"{name} must be a number of seconds above 0 and at most {MAX_CONNECT_TIMEOUT:g}, got {value!r}")
    return float(value)


def _security(address: str):
    """The client's TLS settings, found as ``Client`` finds them: the configured
    ``distributed.client.security-loader``, else the ``distributed.comm.tls`` configuration."""
    import dask
    from distributed.security import Security
    from distributed.utils import import_term

    loader = dask.config.get("distributed.client.security-loader", None)
    security = import_term(loader)({"address": address}) if loader else None
    return security or Security()


def _reason(err: BaseException) -> str:
    """The most telling error of ``err``'s chain (Dask wraps a refused connection or an unknown
    host into "Timed out trying to connect")."""
    chain, seen = [], set()
    while err is not None and id(err) not in seen:
        seen.add(id(err))
        chain.append(err)
        err = err.__cause__ or err.__context__
    for e in reversed(chain):
        if isinstance(e, OSError) and not isinstance(e, TimeoutError) and type(e).__module__ in ("builtins", "socket"):
            return f"{type(e).__name__}: {e}"
    return "no answer"


def probe_scheduler(address: str, timeout: float, security=None) -> None:
    """Connect to ``address`` with ``distributed.comm.connect`` (its handshake included) and
    close again, within ``timeout`` seconds in all, else :class:`ClusterError`.

    Runs in a thread of its own (its own event loop, also when the caller's thread has one).
    """
    import asyncio

    from distributed.comm import connect

    args = (security if security is not None else _security(address)).get_connection_args("client")
    outcome: dict[str, BaseException | None] = {}
    done = threading.Event()

    async def connect_and_close() -> None:
        comm = await connect(address, timeout=timeout, **args)
        await comm.close()

    async def attempt() -> None:  # the outcome is handed over before asyncio.run cleans up
        try:  # (a little over connect's own timeout, so that its error says why: refused, ...)
            await asyncio.wait_for(connect_and_close(), timeout + 0.5)
            outcome["error"] = None
        except BaseException as err:  # noqa: BLE001 - handed to the caller's thread
            outcome["error"] = err
        finally:
            done.set()

    def target() -> None:
        with contextlib.suppress(BaseException):
            asyncio.run(attempt())

    threading.Thread(target=target, name="dqadmittance-probe-scheduler", daemon=True).start()
    done.wait(timeout + 1.5)
    err = outcome.get("error", TimeoutError())
    if err is None:
        return
    if isinstance(err, (OSError, TimeoutError)):
        raise ClusterError(
            f"cannot reach the Dask scheduler at {address!r} within {timeout:g} s ({_reason(err)}); "
            f"check the address and that `dask scheduler` runs there, or allow longer (--cluster-timeout)"
        ) from None
    if address.startswith(("tls://", "wss://")) and isinstance(err, TypeError):
        raise ClusterError(
            f"cannot connect to the Dask scheduler at {address!r}: {address.split(':')[0]}:// needs the client's TLS "
            "certificate in the Dask configuration (distributed.comm.tls.ca-file, distributed.comm.tls.client.cert "
            f"and .key; see Dask's security documentation): {err}"
        ) from None
    raise ClusterError(f"cannot connect to the Dask scheduler at {address!r}: {type(err).__name__}: {err}") from None


@functools.lru_cache(maxsize=None)
def client_class():
    """``distributed.Client`` that closes itself when its start fails.

    A ``Client`` whose connection fails with anything but ``OSError`` (a ``ValueError`` for a
    bad address, a ``TypeError`` for TLS without certificates, ...) is left half started
    ("connecting", its event loop thread running) and is kept alive by the exception; at exit
    its ``__del__`` then waits twice the connect timeout for a loop that is gone (60 s by
    default) and prints "Exception ignored ... TimeoutError".  This one is closed at once, on
    its loop that still runs, and marked closed, so ``__del__`` has nothing left to do.
    """
    from distributed import Client

    class _Client(Client):
        def start(self, **kwargs):
            try:
                super().start(**kwargs)
            except BaseException:
                with contextlib.suppress(BaseException):
                    self.close(timeout=_CLOSE_TIMEOUT)
                self.status = "closed"
                raise

    return _Client


# --------------------------------------------------------------------------------------------
# functions that run on the workers (module level: pickled by reference)


def run_checked(fn: Callable[[T], R], item: T, roots: tuple[str, ...]) -> R:
    """``fn(item)`` after checking, on the worker, that every store root in ``roots`` exists
    (otherwise the store would be silently recreated on the worker's local disk)."""
    for root in roots:
        if not os.path.isdir(root):
            raise StoreNotVisibleError(f"worker on {os.uname().nodename}: {root!r} does not exist; " + _store_help(root))
    return fn(item)


def _probe_worker(checks: list[tuple[str, str, str]]) -> dict[str, Any]:
    """Runs on every worker: read each token file; report the software in use."""
    problems = []
    for root, name, token in checks:
        if not os.path.isdir(root):
            problems.append(f"{root!r} does not exist")
            continue
        try:
            seen = Path(root, name).read_text(encoding="utf-8")
        except OSError:
            seen = None
        if seen != token:
            problems.append(f"{root!r} exists but is not the client's directory (another disk: the probe file is missing)")
        elif not os.access(root, os.W_OK):
            problems.append(f"{root!r} is not writable")
    return {"host": os.uname().nodename, "pid": os.getpid(), "problems": problems, "software": software_fingerprint()}


def _executing_keys(dask_worker) -> list:
    """Runs on every worker: the keys of the tasks executing now."""
    return [ts.key for ts in dask_worker.state.executing]


def _set_allowed_failures(n: int, dask_scheduler) -> int:
    """Runs on the scheduler: set ``allowed_failures``; returns the previous value."""
    old = dask_scheduler.allowed_failures
    dask_scheduler.allowed_failures = n
    return old


def software_fingerprint() -> dict[str, str]:
    """Python, the versions of the packages that produce a result, and a hash of the
    dqadmittance sources (``*.py`` and package data): equal on every worker means every
    worker computes the same trial bit for bit."""
    import sys as _sys

    from .. import __file__ as pkg_init
    from .store import package_versions

    out = {k: v for k, v in package_versions().items() if k != "platform"}
    out["python"] = ".".join(_sys.version.split()[0].split(".")[:2])
    root = Path(pkg_init).resolve().parent
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".yaml", ".xml") and "__pycache__" not in p.parts):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    out["dqadmittance_sources"] = h.hexdigest()[:16]
    return out


# --------------------------------------------------------------------------------------------
# what a lost job becomes


def lost_trial_record(item: Any, err: BaseException) -> Any:
    """The result of a job whose workers kept dying (Dask's ``KilledWorker``).

    A job that knows what it becomes then (a trial job: its ``lost_record(err)``, the error
    record the job function itself would have written for a trial that raised: ``status =
    "error"``, stored as ``.error.json``; the next run retries it) is asked; any other item:
    WorkerDiedError.
    """
    lost = getattr(item, "lost_record", None)
    if lost is None:
        raise WorkerDiedError(f"workers died while running a job: {err}") from err
    return lost(err)


def _wait(client, futures: list, timeout: float | None = None, return_when: str = "ALL_COMPLETED") -> set:
    """``distributed.wait`` through ``client`` (that function only knows the default client,
    and this executor does not make its client the process's default)."""
    from distributed.client import _wait as wait_async

    return client.sync(wait_async, futures, timeout=timeout, return_when=return_when).done


def _absolute(item: Any) -> Any:
    """``item`` with an absolute ``store_root`` (workers have another working directory)."""
    root = getattr(item, "store_root", None)
    if isinstance(root, str) and not os.path.isabs(root) and dataclasses.is_dataclass(item):
        return dataclasses.replace(item, store_root=os.path.abspath(root))
    return item


def _roots(item: Any) -> tuple[str, ...]:
    root = getattr(item, "store_root", None)
    return (root,) if isinstance(root, str) else ()


# --------------------------------------------------------------------------------------------
# the executor


def _is_int(value: Any, minimum: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= minimum


class DaskExecutor:
    """Runs the jobs on a Dask distributed cluster (see the module docstring).

    Args:
        address: the scheduler, e.g. ``"tcp://head-node:8786"``.
        allowed_failures: workers that may die while running one job before it ends as an
            error record; set on the scheduler when connecting (``None``: leave the
            scheduler's ``distributed.scheduler.allowed-failures`` as it is).
        in_flight_per_thread: jobs submitted at a time per worker thread (>= 1).
        connect_timeout: seconds to reach the scheduler (above 0, at most
            :data:`MAX_CONNECT_TIMEOUT`; default :data:`DEFAULT_CONNECT_TIMEOUT`): a refused port, an unknown host or an endpoint that
            does not answer as a scheduler is a :class:`ClusterError` after that long.
        worker_timeout: seconds to wait for a first worker, and the longest the cluster may
            have no worker at all while jobs are pending before :class:`ClusterError`.
        on_lost: ``on_lost(item, KilledWorker) -> result`` for a job whose workers kept dying
            (default :func:`lost_trial_record`).
        check_software: refuse workers whose software differs from this process's.
        verbose: say on stderr which cluster runs the jobs.
    """

    def __init__(
        self,
        address: str,
        *,
        allowed_failures: int | None = DEFAULT_ALLOWED_FAILURES,
        in_flight_per_thread: int = 2,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
        worker_timeout: float = 120.0,
        on_lost: Callable[[Any, BaseException], Any] | None = None,
        check_software: bool = True,
        verbose: bool = True,
    ):
        self.address = check_address(address)
        if allowed_failures is not None and not _is_int(allowed_failures, 0):
            raise ClusterError(f"allowed_failures must be an integer >= 0, got {allowed_failures!r}")
        self.allowed_failures = None if allowed_failures is None else int(allowed_failures)
        if not _is_int(in_flight_per_thread, 1):
            raise ClusterError(f"in_flight_per_thread must be an integer >= 1, got {in_flight_per_thread!r}")
        self.in_flight_per_thread = int(in_flight_per_thread)
        self.connect_timeout = check_timeout(connect_timeout, "connect_timeout")
        if isinstance(worker_timeout, bool) or not (isinstance(worker_timeout, (int, float)) and worker_timeout > 0):
            raise ClusterError(f"worker_timeout must be a positive number of seconds, got {worker_timeout!r}")
        self.worker_timeout = float(worker_timeout)
        self.on_lost = lost_trial_record if on_lost is None else on_lost
        self.check_software = bool(check_software)
        self.verbose = bool(verbose)
        self.jobs = 0  #: worker threads of the cluster, known once connected

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address!r}, threads={self.jobs})"

    # -- connection and checks ---------------------------------------------------------------
    def check_reachable(self) -> None:
        """Connect to the scheduler and close again, within ``connect_timeout`` seconds, else
        :class:`ClusterError` (the command line calls it before any other work)."""
        _distributed()
        probe_scheduler(self.address, self.connect_timeout, _security(self.address))

    def _connect(self):
        """Probe the scheduler (at most ``connect_timeout`` s), then make the client.  The
        client's own timeout (its later connections, e.g. to the workers) stays at least Dask's
        ``distributed.comm.timeouts.connect``, so a short probe does not make it fragile."""
        _distributed()
        import dask
        from dask.utils import parse_timedelta

        security = _security(self.address)
        probe_scheduler(self.address, self.connect_timeout, security)
        timeout = max(self.connect_timeout, parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), "s") or 0)
        try:
            return client_class()(self.address, timeout=timeout, security=security, set_as_default=False)
        except Exception as err:  # the scheduler went away since the probe, or refused this client
            raise ClusterError(f"cannot connect to the Dask scheduler at {self.address!r}: {type(err).__name__}: {err}") from None

    def _threads(self, client) -> int:
        return sum(client.nthreads().values())

    def _wait_for_workers(self, client) -> int:
        try:
            client.wait_for_workers(1, timeout=self.worker_timeout)
        except TimeoutError as err:
            raise ClusterError(
                f"no Dask worker joined the scheduler at {self.address!r} within {self.worker_timeout:g} s; "
                f"start some with: dask worker {self.address} --nworkers 2 --nthreads 1"
            ) from err
        return self._threads(client)

    def _check_workers(self, client, roots: Sequence[str]) -> None:
        """Every connected worker sees each store root (same directory) and runs the same software."""
        token = uuid.uuid4().hex
        name = f"{_PROBE_PREFIX}{token}"
        written = []
        try:
            for root in roots:
                path = Path(root, name)
                path.write_text(token, encoding="utf-8")
                written.append(path)
            checks = [(root, name, token) for root in roots]
            for attempt in range(3):  # a network filesystem may show a new file a little late
                replies = client.run(_probe_worker, checks, on_error="return")
                bad = {a: r for a, r in replies.items() if isinstance(r, BaseException) or r["problems"]}
                if not bad or attempt == 2:
                    break
                time.sleep(1.0)
        finally:
            for path in written:
                path.unlink(missing_ok=True)
        for addr, reply in sorted(bad.items()):
            if isinstance(reply, BaseException):
                raise ClusterError(f"worker {addr} could not run the start-up check: {type(reply).__name__}: {reply}") from reply
            raise StoreNotVisibleError(
                f"worker {addr} (host {reply['host']}): {'; '.join(reply['problems'])}. " + _store_help(roots[0])
            )
        if self.check_software:
            here = software_fingerprint()
            for addr, reply in sorted(replies.items()):
                diff = [f"{k}: here {v!r}, worker {reply['software'].get(k)!r}" for k, v in here.items() if reply["software"].get(k) != v]
                if diff:
                    raise ClusterError(
                        f"worker {addr} (host {reply['host']}) runs other software than this process, so its trials "
                        f"would not be the same: {'; '.join(diff)}. Install the same dqadmittance and packages on every node."
                    )

    # -- running -----------------------------------------------------------------------------
    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[tuple[T, R]]:
        items = list(items)
        if not items:
            return
        from distributed.scheduler import KilledWorker

        client = self._connect()
        try:
            self.jobs = self._wait_for_workers(client)
            if self.allowed_failures is not None:
                client.run_on_scheduler(_set_allowed_failures, self.allowed_failures)
            submitted = [_absolute(item) for item in items]
            roots = sorted({r for s in submitted for r in _roots(s)})
            self._check_workers(client, roots)
            if self.verbose:
                workers = len(client.nthreads())
                print(f"cluster {self.address}: {workers} worker(s), {self.jobs} thread(s)", file=sys.stderr, flush=True)

            queue = iter(zip(items, submitted))
            in_flight: dict[Any, T] = {}
            prefix = getattr(fn, "__name__", "job")

            def fill(limit: int) -> None:
                while len(in_flight) < limit:
                    nxt = next(queue, _END)
                    if nxt is _END:
                        return
                    item, sub = nxt
                    fut = client.submit(run_checked, fn, sub, _roots(sub), key=f"{prefix}-{uuid.uuid4().hex}", pure=False)
                    in_flight[fut] = item

            try:
                fill(self.in_flight_per_thread * max(1, self.jobs))
                no_workers_since = None
                while in_flight:
                    try:
                        done = _wait(client, list(in_flight), timeout=min(10.0, self.worker_timeout), return_when="FIRST_COMPLETED")
                    except TimeoutError:
                        threads = self._threads(client)
                        if threads:
                            no_workers_since = None
                            continue
                        no_workers_since = no_workers_since or time.monotonic()
                        if time.monotonic() - no_workers_since > self.worker_timeout:
                            raise ClusterError(
                                f"the cluster at {self.address!r} has had no worker for {self.worker_timeout:g} s "
                                f"with {len(in_flight)} job(s) pending; the finished trials are kept — rerun to resume"
                            ) from None
                        continue
                    for fut in done:
                        item = in_flight.pop(fut)
                        try:
                            result = fut.result()
                        except KilledWorker as err:
                            result = self.on_lost(item, err)
                        fut.release()
                        self.jobs = self._threads(client) or self.jobs
                        fill(self.in_flight_per_thread * max(1, self.jobs))
                        yield item, result
            except BaseException as err:
                self._stop(client, in_flight)
                if isinstance(err, OSError):  # CommClosedError & co: the scheduler went away
                    raise ClusterError(
                        f"lost the connection to the Dask scheduler at {self.address!r} ({type(err).__name__}: {err}); "
                        "the finished trials are kept — rerun to resume"
                    ) from err
                raise
        finally:
            try:
                client.close(timeout=10)
            except Exception:  # pragma: no cover - the scheduler went away
                pass

    def _stop(self, client, in_flight: dict) -> None:
        """Cancel what has not started; let the running jobs finish (second Ctrl-C: cancel them too)."""
        if not in_flight:
            return
        try:
            executing = client.run(_executing_keys, on_error="return")
            keys = {k for v in executing.values() if isinstance(v, list) for k in v}
            running = [f for f in in_flight if f.key in keys and not f.done()]
            client.cancel([f for f in in_flight if f.key not in keys])
        except Exception:  # the scheduler is unreachable: nothing more can be done from here
            return
        if not running:
            return
        print(
            f"stopping: waiting for {len(running)} running job(s) on the cluster to finish and be stored "
            "(press Ctrl-C again to abandon them)",
            file=sys.stderr,
            flush=True,
        )
        try:
            _wait(client, running)
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(running)
            raise


__all__ = [
    "DEFAULT_ALLOWED_FAILURES",
    "DEFAULT_CONNECT_TIMEOUT",
    "MAX_CONNECT_TIMEOUT",
    "SCHEMES",
    "ClusterError",
    "DaskExecutor",
    "StoreNotVisibleError",
    "check_address",
    "check_timeout",
    "client_class",
    "probe_scheduler",
    "lost_trial_record",
    "run_checked",
    "software_fingerprint",
]
