"""Atomic writes and provenance of the results store."""

import json

import pytest

from dqadmittance.experiments.store import (
    atomic_write,
    atomic_write_json,
    config_differences,
    git_revision,
    package_versions,
)


def test_atomic_write_replaces_or_leaves_untouched(tmp_path):
    target = tmp_path / "x.json"
    atomic_write_json(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}

    def half_then_fail(tmp):
        tmp.write_text('{"a": 2')
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_fail)
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_atomic_write_keeps_the_suffix_for_npz(tmp_path):
    import numpy as np

    seen = []

    def writer(tmp):
        seen.append(tmp.name)
        np.savez(tmp, a=np.arange(3))

    path = atomic_write(tmp_path / "t.npz", writer)
    assert seen[0].endswith(".npz") and np.load(path)["a"].tolist() == [0, 1, 2]
    assert [p.name for p in tmp_path.iterdir()] == ["t.npz"]


def test_json_nan_is_null(tmp_path):
    atomic_write_json(tmp_path / "n.json", {"v": float("nan"), "w": [float("inf"), 1.0]})
    assert json.loads((tmp_path / "n.json").read_text()) == {"v": None, "w": [None, 1.0]}


def test_config_differences_are_dotted():
    a = {"campaign": {"duration": 75.0, "q0": [[0, 1]]}, "seed": 1}
    b = {"campaign": {"duration": 10.0, "q0": [[0, 1]]}, "seed": 1, "new": {"k": 2}}
    assert config_differences(a, b) == [
        "campaign.duration: stored 75.0, requested 10.0",
        "new.k: stored '<absent>', requested 2",
    ]


def test_provenance(tmp_path):
    v = package_versions()
    assert v["numpy"] and v["python"].startswith("3.")
    assert git_revision(tmp_path) is None
    repo = tmp_path / "r"
    (repo / ".git" / "refs" / "heads").mkdir(parents=True)
    (repo / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (repo / ".git" / "refs" / "heads" / "main").write_text("abc123\n")
    (repo / "src").mkdir()
    assert git_revision(repo / "src") == "abc123"
    (repo / ".git" / "refs" / "heads" / "main").unlink()
    (repo / ".git" / "packed-refs").write_text("# pack\ndef456 refs/heads/main\n")
    assert git_revision(repo / "src") == "def456"


def test_public_names_resolve_and_import_is_light():
    import subprocess
    import sys

    import dqadmittance.experiments as ex

    for name in ex.__all__:
        assert getattr(ex, name) is not None
    code = "import sys, dqadmittance.experiments; print('mujoco' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


# ----------------------------------------------------------------------------- the run lock


def _open(root, **over):
    from dqadmittance.experiments.store import ResultsStore

    args = {"experiment": "campaign", "config": {"seed": 1}, "config_key": {"seed": 1}, "trial_ids": ["a", "b"]}
    args.update(over)
    return ResultsStore.open(root, **args)


def test_open_holds_the_lock_until_closed(tmp_path):
    import pickle

    from dqadmittance.errors import ConfigError
    from dqadmittance.experiments.store import ResultsStore

    store = _open(tmp_path / "s")
    assert store.locked
    with pytest.raises(ConfigError, match="in use by another run"):
        _open(tmp_path / "s")
    with pytest.raises(ConfigError, match="in use by another run"):
        with ResultsStore(tmp_path / "s").lock():
            pass
    with store.lock():  # the holder may lock again; the lock stays held after the block
        pass
    assert store.locked
    copy = pickle.loads(pickle.dumps(store))  # what a worker gets: no lock
    assert copy.root == store.root and not copy.locked
    store.close()
    assert not store.locked
    with _open(tmp_path / "s") as again:
        assert again.locked and len(again.manifest()["runs"]) == 2
    assert not again.locked
    with ResultsStore(tmp_path / "s").lock() as temp:  # a plain store: locked for the block only
        assert temp.locked
    assert not temp.locked


def test_a_lost_store_object_releases_the_lock(tmp_path):
    import gc

    _open(tmp_path / "s")  # dropped at once
    gc.collect()
    _open(tmp_path / "s").close()


def test_manifest_that_is_not_an_object_is_our_error(tmp_path):
    from dqadmittance.errors import ConfigError

    _open(tmp_path / "s").close()
    (tmp_path / "s" / "manifest.json").write_text("[1]")
    with pytest.raises(ConfigError, match="not a results manifest"):
        _open(tmp_path / "s")


# ----------------------------------------------------------------------------- damaged trials


class _Log:
    def __init__(self, n=2000):
        import numpy as np

        self.a = np.arange(n, dtype=float)

    def save(self, path):
        import numpy as np

        np.savez(path, a=self.a)


def _finished(tmp_path, **record):
    from dqadmittance.experiments.store import file_digest

    store = _open(tmp_path / "s")
    rec = store.write_trial("a", _Log(), {"id": "a", "status": "ok", "metrics": {"m": 1.5, "n": None}, **record})
    assert rec["log_size"] == store.log_path("a").stat().st_size and rec["log_sha256"] == file_digest(store.log_path("a"))
    store.write_trial("b", None, {"id": "b", "status": "diverged", "metrics": {}})
    return store


def test_sound_records_pass_the_checks(tmp_path):
    import hashlib

    store = _finished(tmp_path)
    assert store.check("a")[1] is None and store.check("b") == (store.record("b"), None)
    records, damaged = store.scan()
    assert [r["id"] for r in records] == ["a", "b"] and damaged == []
    assert store.record("a")["log_sha256"] == hashlib.sha256(store.log_path("a").read_bytes()).hexdigest()


def _rewrite(store, tid, fn):
    rec = json.loads(store.record_path(tid).read_text())
    store.record_path(tid).write_text(json.dumps(fn(rec)))


@pytest.mark.parametrize(
    "damage, problem",
    [
        (lambda s: s.record_path("a").write_text('{"id": "a", "sta'), "not valid JSON"),
        (lambda s: s.record_path("a").write_text("  \n"), "record is empty"),
        (lambda s: s.record_path("a").write_bytes(b"\xff\xfe{"), "not valid JSON"),
        (lambda s: s.record_path("a").write_text('"ok"'), "JSON str, not an object"),
        (lambda s: _rewrite(s, "a", lambda r: {**r, "metrics": {"m": "1.5"}}), "metric 'm' is not a number"),
        (lambda s: _rewrite(s, "a", lambda r: {**r, "metrics": {"m": True}}), "metric 'm' is not a number"),
        (lambda s: _rewrite(s, "a", lambda r: {**r, "metrics": [1]}), "'metrics' is missing or not a dict"),
        (lambda s: _rewrite(s, "a", lambda r: {**r, "status": "error"}), "not a finished status"),
        (lambda s: _rewrite(s, "a", lambda r: {**r, "id": "b"}), "record is for trial 'b'"),
        (lambda s: _rewrite(s, "a", lambda r: {**r, "log_file": "../x.npz"}), "expected a.npz"),
        (lambda s: _rewrite(s, "a", lambda r: {**r, "events": {"saturated_steps": "x"}}), "'events'"),
        (lambda s: s.log_path("a").unlink(), "log a.npz is missing"),
        (lambda s: s.log_path("a").write_bytes(s.log_path("a").read_bytes()[:100]), "truncated"),
        (lambda s: s.log_path("a").write_bytes(s.log_path("a").read_bytes()[:-1] + b"\x01"), "SHA-256"),
    ],
)
def test_each_damage_is_found_and_named(tmp_path, damage, problem):
    store = _finished(tmp_path)
    damage(store)
    rec, found = store.check("a")
    assert rec is None and problem in found
    records, damaged = store.scan()
    assert [r["id"] for r in records] == ["b"] and [d.trial_id for d in damaged] == ["a"]
    assert str(damaged[0]).startswith("a: ")
    assert list(store.metrics_frame(records).id) == ["b"]
    # the default table (cheap checks: no checksum) never raises a raw JSON / pyarrow error either
    assert list(store.metrics_frame().id) == (["a", "b"] if problem == "SHA-256" else ["b"])


def test_record_without_checksum_gets_the_zip_crc_check(tmp_path):
    store = _finished(tmp_path)  # a record of an older version: no checksums, in a store of format 1
    _rewrite(store, "a", lambda r: {k: v for k, v in r.items() if k not in ("log_sha256", "log_size", "record_sha256")})
    store.manifest_path.write_text(json.dumps({**store.manifest(), "format": 1}))
    assert store.check("a")[1] is None
    data = bytearray(store.log_path("a").read_bytes())
    data[200] ^= 0xFF  # inside the array's bytes: same size, wrong CRC
    store.log_path("a").write_bytes(bytes(data))
    assert "CRC" in store.check("a")[1] or "readable archive" in store.check("a")[1]
    assert store.check("a", logs=False)[1] is None  # the cheap check does not read the log


def test_quarantine_moves_the_trial_aside_with_the_reason(tmp_path):
    store = _finished(tmp_path)
    store.log_path("a").write_bytes(b"PK\x03\x04 half")
    (damage,) = store.scan()[1]
    moved = store.quarantine(damage)
    assert sorted(p.suffix for p in moved) == [".json", ".npz"] and all(p.parent == store.damaged_dir for p in moved)
    assert not store.is_done("a") and store.done_ids() == {"b"} and store.pending(["a", "b"]) == ["a"]
    (info,) = store.quarantined()
    assert info["id"] == "a" and "truncated" in info["problem"] and len(info["files"]) == 2
    assert moved[0].read_bytes().startswith(b"PK") or moved[1].read_bytes().startswith(b"PK")


def test_unreadable_error_record_is_reported_not_raised(tmp_path):
    store = _finished(tmp_path)
    store.write_error("c", {"id": "c", "status": "error", "reason": "boom"})
    store.error_path("d").write_text('{"id": "d", "rea')
    errs = {e["id"]: e["reason"] for e in store.errors()}
    assert errs["c"] == "boom" and "unreadable" in errs["d"]


def test_verifying_a_store_is_cheap(tmp_path):
    """Checksums of every log: 40 logs of 2.5 MB (100 MB) well under a second here."""
    import time

    import numpy as np

    store = _open(tmp_path / "s", trial_ids=[f"t{i}" for i in range(40)])
    log = _Log(0)
    log.a = np.random.default_rng(0).normal(size=312_500)  # 2.5 MB
    for i in range(40):
        store.write_trial(f"t{i}", log, {"id": f"t{i}", "status": "ok", "metrics": {"m": 1.0}})
    t0 = time.perf_counter()
    records, damaged = store.scan()
    wall = time.perf_counter() - t0
    assert len(records) == 40 and not damaged
    assert wall < 5.0, wall  # ≈ 0.1 s on an idle core (SHA-256 at ~1 GB/s)


def test_a_store_whose_creation_was_interrupted_can_be_opened(tmp_path):
    """Killed after config.toml but before manifest.json: not "foreign", it is created anew."""
    root = tmp_path / "s"
    (root / "trials").mkdir(parents=True)
    (root / "config.toml").write_text("seed = 1\n")
    (root / ".lock").touch()
    (root / ".manifest.tmp-x.json").write_text("{")
    with _open(root) as store:
        assert store.manifest()["trial_ids"] == ["a", "b"] and not (root / ".manifest.tmp-x.json").exists()
