"""The Dask cluster engine (experiments/distributed.py) against a real local cluster: one
``dask scheduler`` and two ``dask worker`` processes (``--nworkers 1 --nthreads 1`` each) on
free ports.  A real campaign and the wrench experiment run through ``--cluster`` are bit
identical to the local pool's, and so is a small study (the --full path in test size); a worker
killed mid-trial loses nothing and duplicates nothing;
a trial that keeps killing its workers ends as an error record; Ctrl-C lets the running trials
finish and cancels the rest; a store the workers cannot
see is refused before anything runs; the cluster stops without leftover processes."""

from __future__ import annotations

import json
import importlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from dqadmittance.cli import main
from dqadmittance.errors import DQAdmittanceError
from dqadmittance.experiments.campaign import campaign_requests, open_campaign_store, run_trials
from dqadmittance.experiments.config import load_config
from dqadmittance.experiments.distributed import (
    DEFAULT_CONNECT_TIMEOUT,
    ClusterError,
    DaskExecutor,
    StoreNotVisibleError,
    _probe_worker,
    check_address,
    run_checked,
    software_fingerprint,
)
from dqadmittance.experiments.executors import LocalPoolExecutor, SerialExecutor, make_executor
from dqadmittance.experiments.pipeline import run_experiments
from dqadmittance.experiments.store import ResultsStore

from .exp_fakes import FakeLog, fake_metrics

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
START_TIMEOUT = 90.0  # generous: the suite may run on 2 busy cores


# --------------------------------------------------------------------------------------------
# a real local cluster in subprocesses


def _dask_command(*args: str) -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script), *args] if script.exists() else [sys.executable, "-m", "dask", *args]


class LocalDaskCluster:
    """``dask scheduler`` + ``dask worker`` processes started here, stopped by pid."""

    def __init__(self, folder: Path, workers: int = 2):
        self.folder = folder
        self.n_workers = workers
        self.procs: list[subprocess.Popen] = []
        self.logs = []
        self.address: str | None = None
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(SRC), str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
        env.setdefault("MUJOCO_GL", "osmesa")
        env["DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES"] = "3"
        self.env = env

    def _spawn(self, name: str, *args: str) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "wb")
        self.logs.append(log)
        proc = subprocess.Popen(_dask_command(*args), env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                cwd=self.folder, start_new_session=True)
        self.procs.append(proc)
        return proc

    def start(self) -> "LocalDaskCluster":
        sched_file = self.folder / "scheduler.json"
        self._spawn("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(sched_file))
        deadline = time.monotonic() + START_TIMEOUT
        while self.address is None:
            if self.procs[0].poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"dask scheduler did not start:\n{self.log_text()}")
            try:
                self.address = json.loads(sched_file.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.1)
        for i in range(self.n_workers):
            self._spawn(f"worker{i}", "worker", self.address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                        "--host", "127.0.0.1", "--local-directory", str(self.folder / f"w{i}"), "--death-timeout", "60")
        self.wait_for_workers(self.n_workers)
        return self

    def client(self):
        from distributed import Client

        return Client(self.address, timeout=30, set_as_default=False)

    def wait_for_workers(self, n: int) -> None:
        with self.client() as c:
            try:
                c.wait_for_workers(n, timeout=START_TIMEOUT)
            except TimeoutError:
                raise RuntimeError(f"{n} dask workers did not join:\n{self.log_text()}") from None

    def log_text(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-3000:]}" for p in sorted(self.folder.glob("*.log")))

    def processes(self) -> list[psutil.Process]:
        """Every process of the cluster: the ones started here and all their descendants."""
        found = {}
        for proc in self.procs:
            try:
                top = psutil.Process(proc.pid)
                found[top.pid] = top
                for child in top.children(recursive=True):
                    found[child.pid] = child
            except psutil.NoSuchProcess:
                pass
        return list(found.values())

    def stop(self) -> list[psutil.Process]:
        """Shut the cluster down through the scheduler (workers and nannies close with it), then
        SIGTERM and at last SIGKILL, by pid, whatever is still running; returns the processes
        still alive afterwards (should be none)."""
        every = self.processes()
        if self.address is not None and self.procs[0].poll() is None:
            try:
                with self.client() as c:
                    c.shutdown()
            except Exception:  # noqa: BLE001 - the signals below still stop everything
                pass
        for sig_name, wait_s in (("SIGTERM", 15.0), ("SIGKILL", 10.0)):
            deadline = time.monotonic() + wait_s
            while _alive(every) and time.monotonic() < deadline:
                time.sleep(0.05)
            for p in _alive(every):
                try:
                    p.send_signal(getattr(signal, sig_name))
                except psutil.NoSuchProcess:
                    pass
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        for log in self.logs:
            log.close()
        return _alive(every)


def _alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    """The processes still running (a zombie has exited: only its parent's wait is missing)."""
    alive = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p)
        except psutil.NoSuchProcess:
            pass
    return alive


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = LocalDaskCluster(tmp_path_factory.mktemp("dask-cluster"))
    try:
        c.start()
        yield c
    finally:
        leftovers = c.stop()
        assert not leftovers, f"cluster processes left running: {leftovers}"


# --------------------------------------------------------------------------------------------
# bit-identical to the local pool


def _compare_stores(a: ResultsStore, b: ResultsStore) -> int:
    ids = sorted(a.done_ids())
    assert ids and ids == sorted(b.done_ids())
    assert set(a.manifest()["trial_ids"]) == set(ids)
    for tid in ids:
        ra, rb = a.record(tid), b.record(tid)
        for key in ("status", "reason", "steps", "stop_step", "metrics", "metrics_error", "request", "events", "log_file"):
            assert ra.get(key) == rb.get(key), (tid, key)
        assert ra["metrics"], tid
        with np.load(a.log_path(tid)) as za, np.load(b.log_path(tid)) as zb:
            assert sorted(za.files) == sorted(zb.files) and len(za.files) > 5
            for name in za.files:  # every array, the meta (JSON) included, byte for byte
                x, y = za[name], zb[name]
                assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), (tid, name)
    return len(ids)


def test_cluster_runs_are_bit_identical_to_the_local_pool(cluster, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # a relative --out: the workers are given the absolute path
    # through the command line with --cluster ...
    quick = ["--quick", "--no-progress", "--cluster", cluster.address]
    assert main(["campaign", *quick, "--set", "campaign.duration=0.5", "--set", "campaign.trials_per_start=1",
                 "--out", "dask/campaign"]) == 0
    assert main(["wrench", *quick, "--out", "dask/wrench"]) == 0
    assert "cluster tcp://127.0.0.1" in capsys.readouterr().err
    # ... and the same configuration through the local process pool (both experiments in one run)
    cfg = load_config(overrides={"campaign.duration": 0.5, "campaign.trials_per_start": 1}, quick=True)
    run_experiments(cfg, "local", executor=LocalPoolExecutor(2), progress=False)
    n_campaign = _compare_stores(ResultsStore.existing("dask/campaign"), ResultsStore.existing("local/campaign"))
    n_wrench = _compare_stores(ResultsStore.existing("dask/wrench"), ResultsStore.existing("local/wrench"))
    assert (n_campaign, n_wrench) == (9, 3)  # 3 pairs x 3 controllers; 3 wrench trials
    assert not list(Path("dask").rglob(".cluster-probe-*"))  # the start-up probe files are removed


def test_a_full_study_in_test_size_runs_through_the_cluster_as_through_the_local_pool(cluster, tmp_path, capsys):
    """`sweep --full --cluster` in test size: the study's [full] table (here 1 s, 3 pairs instead
    of 75 s, 30 pairs), which runs every pair, through DaskExecutor: every point's store is the
    same as the serial run's, bit for bit (records and logs, diverged trials included)."""
    from dqadmittance.experiments.study import build_definition, existing_study, open_study, point_frames, run_study

    (tmp_path / "tiny.toml").write_text(
        '[study]\nname = "tiny-full"\npairs = "random"\npairs_count = 2\npairs_seed = 3\n'
        '[base]\n"campaign.trials_per_start" = 1\n"campaign.duration" = 0.5\n'
        '[full]\n"campaign.trials_per_start" = 1\n"campaign.duration" = 1.0\n'
        '[[parameter]]\nname = "link_scale"\nkeys = ["sim.testbed.link_scale"]\nvalues = [1.0, 1.25]\n')
    assert main(["sweep", "--config", str(tmp_path / "tiny.toml"), "--full", "--cluster", cluster.address, "--no-report",
                 "--no-progress", "--out", str(tmp_path / "dask")]) == 0
    text = capsys.readouterr().out
    assert "study tiny-full: 3 points, 27 trials" in text and "pairs: every pair of the campaign (3)" in text
    assert "27/27 trials finished, 27 run now" in text
    on_cluster = existing_study(tmp_path / "dask")
    assert on_cluster.definition.full and [p.n_pairs for p in on_cluster.points] == [3, 3, 3]  # every pair
    assert json.loads((tmp_path / "dask" / "timing.json").read_text())["executor"].startswith("DaskExecutor(")
    data = {"study": {"name": "tiny-full", "pairs": "random", "pairs_count": 2, "pairs_seed": 3},
            "base": {"campaign.trials_per_start": 1, "campaign.duration": 0.5},
            "full": {"campaign.trials_per_start": 1, "campaign.duration": 1.0},
            "parameter": [{"name": "link_scale", "keys": ["sim.testbed.link_scale"], "values": [1.0, 1.25]}]}
    defn = build_definition(data, full=True)
    assert defn.to_dict() == on_cluster.definition.to_dict() and defn.pairs == "all"
    # the same study through DaskExecutor from the library, resumed: nothing left to run
    again = run_study(open_study(defn, tmp_path / "dask"), executor=DaskExecutor(cluster.address, verbose=False),
                      progress=False)
    assert again.complete and again.ran() == 0
    local = open_study(defn, tmp_path / "local")
    run_study(local, executor=SerialExecutor(), progress=False)
    statuses = set()
    for p in on_cluster.points:
        a, b = on_cluster.store(p), local.store(p)
        ids = sorted(a.done_ids())
        assert len(ids) == 9 and ids == sorted(b.done_ids())
        for tid in ids:
            ra, rb = a.record(tid), b.record(tid)
            for key in ("status", "reason", "steps", "stop_step", "metrics", "metrics_error", "request", "events"):
                assert ra.get(key) == rb.get(key), (p.name, tid, key)
            statuses.add(ra["status"])
            with np.load(a.log_path(tid)) as za, np.load(b.log_path(tid)) as zb:
                assert sorted(za.files) == sorted(zb.files)
                for name in za.files:
                    assert za[name].tobytes() == zb[name].tobytes(), (p.name, tid, name)
    assert "ok" in statuses
    frames = point_frames(on_cluster)  # what the study report reads: every metric, the long-horizon ones too
    assert set(frames) == {p.id for p in on_cluster.points}
    ok = frames[on_cluster.points[0].id].query("status == 'ok'")
    assert len(ok) and ok["total_d_last_10s"].isna().all() and (ok["total_d"] > 0).all()  # 1 s: no last 10 s


# --------------------------------------------------------------------------------------------
# a worker that dies


class SlowFirstAttempt:
    """Fake trial: logs every attempt (``id pid``); the first attempt of ``slow_id`` says its pid
    in ``started`` and blocks (until its worker is killed); every other attempt is quick."""

    def __init__(self, folder, slow_id, kill_self=False):
        self.folder = str(folder)
        self.slow_id = slow_id
        self.kill_self = kill_self

    def attempts(self) -> list[tuple[str, int]]:
        path = Path(self.folder, "attempts.log")
        lines = path.read_text().split() if path.exists() else []
        return [(lines[i], int(lines[i + 1])) for i in range(0, len(lines), 2)]

    def __call__(self, request):
        with open(Path(self.folder, "attempts.log"), "a") as fh:
            fh.write(f"{request.id} {os.getpid()}\n")
        if request.id == self.slow_id:
            if self.kill_self:  # a trial that kills every worker running it
                os.kill(os.getpid(), signal.SIGKILL)
            if sum(1 for tid, _ in self.attempts() if tid == request.id) == 1:
                Path(self.folder, "started").write_text(str(os.getpid()))
                deadline = time.monotonic() + 120
                while time.monotonic() < deadline:
                    time.sleep(0.05)
                raise RuntimeError("the worker was not killed")
        log = FakeLog(request)
        log.meta["pid"] = os.getpid()
        return log


class PidMetrics:
    """metrics_fn that appends ``id pid`` to ``done.log`` (just before the record is written)."""

    def __init__(self, folder):
        self.folder = str(folder)

    def __call__(self, log):
        with open(Path(self.folder, "done.log"), "a") as fh:
            fh.write(f"{log.meta['spec']['id']} {os.getpid()}\n")
        return {**fake_metrics(log), "pid": float(log.meta["pid"])}


def _small_requests(tmp_path):
    cfg = load_config(overrides={"campaign.trials_per_start": 1, "campaign.duration": 1.0})
    store = open_campaign_store(cfg, tmp_path / "store")
    return cfg, store, campaign_requests(cfg)


def test_a_worker_killed_mid_trial_loses_and_duplicates_nothing(cluster, tmp_path):
    cfg, store, requests = _small_requests(tmp_path)
    slow = requests[0].id
    fake = SlowFirstAttempt(tmp_path, slow)
    killed = []

    def killer():
        deadline = time.monotonic() + START_TIMEOUT
        started = tmp_path / "started"
        while not started.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        if started.exists():
            pid = int(started.read_text())
            assert pid in {p.pid for p in cluster.processes()}  # one of our worker processes
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    try:
        summary = run_trials(requests, store, fake, executor=DaskExecutor(cluster.address, verbose=False),
                             metrics_fn=PidMetrics(tmp_path), progress=False)
    finally:
        thread.join(timeout=START_TIMEOUT)
    assert len(killed) == 1
    ids = [r.id for r in requests]
    # the run counts every trial once, all finished
    assert (summary.total, summary.ran, summary.ok, summary.errors) == (len(ids), len(ids), len(ids), [])
    assert summary.complete
    # the slow trial was attempted twice (the killed attempt + the retry), every other once
    attempts = fake.attempts()
    assert sorted(tid for tid, _ in attempts) == sorted(ids + [slow])
    assert [pid for tid, pid in attempts if tid == slow][0] == killed[0]
    # completed executions: one per trial; the killed attempt completed none and wrote no record
    done = [line.split() for line in (tmp_path / "done.log").read_text().splitlines()]
    assert sorted(tid for tid, _ in done) == sorted(ids)
    assert all(int(pid) != killed[0] for _, pid in done)
    # one record and one log per trial, written by the attempt that completed
    files = sorted(p.name for p in store.trials_dir.iterdir())
    assert files == sorted([f"{i}.json" for i in ids] + [f"{i}.npz" for i in ids])
    for tid, pid in done:
        assert store.record(tid)["metrics"]["pid"] == float(pid)
    cluster.wait_for_workers(2)  # the nanny restarted the killed worker


def test_a_trial_that_keeps_killing_workers_ends_as_an_error_record(cluster, tmp_path):
    cfg, store, requests = _small_requests(tmp_path)
    bad = requests[0]
    fake = SlowFirstAttempt(tmp_path, bad.id, kill_self=True)
    t0 = time.monotonic()
    summary = run_trials([bad], store, fake, executor=DaskExecutor(cluster.address, allowed_failures=1, verbose=False),
                         metrics_fn=fake_metrics, progress=False)
    assert time.monotonic() - t0 < START_TIMEOUT
    assert (summary.ran, summary.ok, len(summary.errors)) == (1, 0, 1)
    assert not summary.complete
    assert summary.errors[0]["id"] == bad.id and "KilledWorker" in summary.errors[0]["reason"]
    # allowed_failures = 1: two workers died running it, then it ended
    assert [tid for tid, _ in fake.attempts()] == [bad.id, bad.id]
    assert len({pid for _, pid in fake.attempts()}) == 2
    # stored as an error (retried by the next run), not as a finished trial
    assert store.done_ids() == set()
    assert [e["id"] for e in store.errors()] == [bad.id] and store.errors()[0]["status"] == "error"
    cluster.wait_for_workers(2)  # (the next DaskExecutor sets the scheduler's bound back to 3)


class SlowTrial:
    """Fake trial that logs its start (``started/<id>``) and takes ``seconds``."""

    def __init__(self, folder, seconds):
        self.folder = str(folder)
        self.seconds = seconds
        Path(folder, "started").mkdir(parents=True, exist_ok=True)

    def started(self) -> set[str]:
        return {p.name for p in Path(self.folder, "started").iterdir()}

    def __call__(self, request):
        Path(self.folder, "started", request.id).touch()
        time.sleep(self.seconds)
        return FakeLog(request)


def test_ctrl_c_lets_the_running_trials_finish_and_cancels_the_rest(cluster, tmp_path, capsys):
    from dqadmittance.experiments.distributed import _executing_keys

    cluster.wait_for_workers(2)  # a worker restarted by an earlier test must be back first, and
    with cluster.client() as c:  # warm (the job's modules imported), so both take a trial at once
        c.run(importlib.import_module, "dqadmittance.experiments.campaign")
    cfg, store, requests = _small_requests(tmp_path)
    fake = SlowTrial(tmp_path, seconds=1.5)
    fired = []
    finished = threading.Event()

    def interrupt():  # Ctrl-C once both workers run a trial (the run lasts >= 9 x 1.5 s / 2 workers)
        deadline = time.monotonic() + START_TIMEOUT
        while len(fake.started()) < 2 and time.monotonic() < deadline and not finished.is_set():
            time.sleep(0.02)
        if finished.is_set():  # the run ended first: never signal a later test
            return
        fired.append(sorted(fake.started()))
        os.kill(os.getpid(), signal.SIGINT)

    # Ctrl-C must raise KeyboardInterrupt here even where the suite was started with SIGINT
    # ignored (a shell's background job inherits SIG_IGN, and Python then keeps it)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    thread = threading.Thread(target=interrupt, daemon=True)
    thread.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_trials(requests, store, fake, executor=DaskExecutor(cluster.address, verbose=False),
                       metrics_fn=fake_metrics, progress=False)
    finally:
        finished.set()
        signal.signal(signal.SIGINT, previous)
    thread.join(timeout=10)
    assert fired and len(fired[0]) == 2, f"two trials never ran at once on the two workers: {sorted(fake.started())}"
    assert "stopping: waiting for" in capsys.readouterr().err
    with cluster.client() as c:  # let any trial that started in the race finish
        deadline = time.monotonic() + 30
        while any(c.run(_executing_keys).values()) and time.monotonic() < deadline:
            time.sleep(0.1)
    started = fake.started()
    # the running trials finished and were stored; the queued ones never started
    assert store.done_ids() == started
    # (a worker that finished its trial in the instant between the query of the running
    # trials and the cancellation may have started one more: at most one per worker)
    assert set(fired[0]) <= started and len(started) <= 4 < len(requests)
    # the next run resumes: it runs only the rest
    summary = run_trials(requests, store, SlowTrial(tmp_path / "again", 0.0), executor=DaskExecutor(cluster.address, verbose=False),
                         metrics_fn=fake_metrics, progress=False)
    assert (summary.already_done, summary.ran, summary.complete) == (len(started), len(requests) - len(started), True)


# --------------------------------------------------------------------------------------------
# the start-up checks and the options (no cluster needed)


def test_probe_tells_a_missing_or_foreign_store(tmp_path):
    root = tmp_path / "store"
    root.mkdir()
    (root / ".probe").write_text("token")
    assert _probe_worker([(str(root), ".probe", "token")])["problems"] == []
    foreign = _probe_worker([(str(root), ".probe", "other")])["problems"]
    assert len(foreign) == 1 and "not the client's directory" in foreign[0]
    missing = _probe_worker([(str(tmp_path / "nowhere"), ".probe", "token")])["problems"]
    assert len(missing) == 1 and "does not exist" in missing[0]
    assert _probe_worker([])["software"] == software_fingerprint()
    with pytest.raises(StoreNotVisibleError, match="same path"):
        run_checked(len, "abc", (str(tmp_path / "nowhere"),))
    assert run_checked(len, "abc", (str(root),)) == 3


class _FakeClient:
    """What _check_workers asks of a client: run(fn, checks) on every worker."""

    def __init__(self, reply):
        self.reply = reply

    def run(self, fn, checks, on_error="raise"):
        return {"tcp://10.0.0.9:4000": {**_probe_worker(checks), **self.reply}}


def test_a_worker_that_cannot_see_the_store_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(time, "sleep", lambda s: None)
    ex = DaskExecutor("tcp://127.0.0.1:1", verbose=False)
    with pytest.raises(StoreNotVisibleError, match=r"10\.0\.0\.9.*does not exist.*same path"):
        ex._check_workers(_FakeClient({"problems": [f"{str(tmp_path)!r} does not exist"]}), [str(tmp_path)])
    assert not list(tmp_path.glob(".cluster-probe-*"))  # the probe file is removed
    other = {**software_fingerprint(), "numpy": "0.0.1"}
    with pytest.raises(ClusterError, match="numpy: here .* worker '0.0.1'"):
        ex._check_workers(_FakeClient({"software": other}), [str(tmp_path)])
    ex._check_workers(_FakeClient({}), [str(tmp_path)])  # same filesystem, same software: fine


def _free_port() -> int:
    import socket

    with socket.socket() as s:  # bound and closed again: nobody listens on it
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    ex = DaskExecutor(f"tcp://127.0.0.1:{_free_port()}", connect_timeout=1.0, verbose=False)
    t0 = time.monotonic()
    with pytest.raises(ClusterError, match=r"cannot reach the Dask scheduler .* within 1 s \(ConnectionRefusedError"):
        list(ex.run(len, ["a"]))
    with pytest.raises(ClusterError, match="within 1 s"):
        ex.check_reachable()
    assert time.monotonic() - t0 < 2 * 1.0 + 3.0  # the connect timeout, twice, not Dask's 30 s


def test_the_reachable_check_and_a_silent_endpoint(cluster):
    DaskExecutor(cluster.address, verbose=False).check_reachable()  # a real scheduler answers
    import socket

    with socket.socket() as server:  # accepts the connection but never answers Dask's handshake
        server.bind(("127.0.0.1", 0))
        server.listen()
        ex = DaskExecutor(f"tcp://127.0.0.1:{server.getsockname()[1]}", connect_timeout=1.0, verbose=False)
        t0 = time.monotonic()
        with pytest.raises(ClusterError, match="within 1 s"):
            ex.check_reachable()
        assert time.monotonic() - t0 < 1.0 + 2.0


@pytest.mark.parametrize("address", [
    "tcp://head:8786", " tcp://head:8786 ", "tcp://127.0.0.1:1", "tcp://10.0.0.9:65535", "tls://head.example.org:8786",
    "ws://head-node:8786", "wss://head_node.local:443", "tcp://[::1]:8786", "tcp://[fe80::1%eth0]:8786",
])
def test_a_scheduler_address_is_accepted(address):
    assert check_address(address) == address.strip()
    assert DaskExecutor(address).address == address.strip()


@pytest.mark.parametrize("address, reason", [
    ("not an address", "no SCHEME://"), ("head:8786", "did you mean tcp://head:8786"),
    ("foo://127.0.0.1:8786", "unknown scheme 'foo://'"), ("inproc://10.0.0.1/1/1", "unknown scheme 'inproc://'"),
    ("ucx://head:8786", "unknown scheme 'ucx://'"), ("tcp://host:notaport", "the port 'notaport' is not an integer"),
    ("tcp://host:+80", "the port '+80' is not an integer"), ("tcp://host:8786/", "the port '8786/' is not an integer"),
    ("tcp://host", "no :PORT"), ("tcp://:8786", "no host"), ("tcp://host:99999", "the port 99999 is not from 1 to 65535"),
    ("tcp://host:0", "the port 0 is not from 1 to 65535"), ("tcp://a b:8786", "the host 'a b' is not a host name"),
    ("tcp://[::1", "ipv6 needs brackets"), ("", "must be a Dask scheduler address"), (None, "must be a Dask scheduler address"),
])
def test_a_malformed_address_is_refused_before_connecting(address, reason):
    with pytest.raises(ClusterError, match=re.escape(reason)) as info:
        check_address(address)
    assert "allowed: SCHEME://HOST:PORT with SCHEME one of tcp, tls, ws, wss" in str(info.value)
    with pytest.raises(ClusterError, match=re.escape(reason)):
        make_executor(cluster=address) if address is not None else DaskExecutor(address)


def test_a_failed_client_start_does_not_hang_at_exit():
    """Dask's own Client, failing with a TypeError (tls:// without certificates), waits 60 s in
    __del__ at exit and prints "Exception ignored"; client_class() closes itself at once."""
    code = (
        "from dqadmittance.experiments.distributed import client_class\n"
        f"try:\n    client_class()('tls://127.0.0.1:{_free_port()}', timeout=2, set_as_default=False)\n"
        "except TypeError as err:\n    print('refused:', err)\n"
    )
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    wall = time.monotonic() - t0
    assert proc.returncode == 0 and "refused: TLS expects" in proc.stdout, proc.stderr
    assert "Exception ignored" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert wall < 10.0, wall


def test_make_executor_and_the_cluster_option():
    ex = make_executor(cluster="tcp://head:8786")
    assert isinstance(ex, DaskExecutor) and ex.address == "tcp://head:8786"
    assert ex.connect_timeout == DEFAULT_CONNECT_TIMEOUT == 5.0
    assert make_executor(cluster="tcp://head:8786", connect_timeout=2).connect_timeout == 2.0
    assert DaskExecutor("tcp://head:8786", connect_timeout=3600).connect_timeout == 3600.0
    assert isinstance(make_executor(1), SerialExecutor) and isinstance(make_executor(2), LocalPoolExecutor)
    with pytest.raises(DQAdmittanceError, match="exclude each other"):
        make_executor(2, cluster="tcp://head:8786")
    with pytest.raises(DQAdmittanceError, match="--cluster-timeout applies to --cluster"):
        make_executor(2, connect_timeout=5)
    ok = "tcp://head:8786"
    for bad in ({"address": ""}, {"address": ok, "allowed_failures": -1}, {"address": ok, "in_flight_per_thread": 0},
                {"address": ok, "worker_timeout": 0}, {"address": ok, "allowed_failures": "3"},
                {"address": ok, "in_flight_per_thread": 1.5}, {"address": ok, "connect_timeout": True},
                {"address": ok, "connect_timeout": 0}, {"address": ok, "connect_timeout": -1},
                {"address": ok, "connect_timeout": float("nan")}, {"address": ok, "connect_timeout": float("inf")},
                {"address": ok, "connect_timeout": "5"}, {"address": ok, "connect_timeout": 3600.5}):
        with pytest.raises(ClusterError):
            DaskExecutor(**bad)
    from dqadmittance.cli import build_parser

    for cmd in ("campaign", "wrench", "reproduce", "contact"):
        args = build_parser().parse_args([cmd, "--cluster", "tcp://head:8786", "--cluster-timeout", "2.5"])
        assert args.cluster == "tcp://head:8786" and args.cluster_timeout == 2.5
        assert build_parser().parse_args([cmd]).cluster_timeout is None  # default: DEFAULT_CONNECT_TIMEOUT
