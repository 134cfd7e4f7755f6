"""Results store: one directory per experiment run, resumable and safe to interrupt.

Layout::

    <root>/
      manifest.json        experiment, resolved config, config key compared on reopen, seeds,
                           trial ids, package versions + git revision of every run (``runs``)
      config.toml          the resolved configuration (``--config <root>/config.toml`` re-runs it)
      trials/<id>.npz      one trial log per finished trial (TrialLog.save, via temp + os.replace)
      trials/<id>.json     the trial's record: request, status (see FINISHED_STATUSES), reason,
                           metrics, wall time, the log's size and SHA-256.  Its presence is what
                           "finished" means (once it passes the checks of ResultsStore.check).
      trials/<id>.error.json  a trial that raised an unexpected exception (traceback); it is
                           NOT finished and is retried by the next run
      trials/damaged/      damaged trials moved aside (<id>.<time>.json|.npz|.why.json)
      metrics.parquet      one row per finished trial (``metrics.csv`` as well, for humans)
      .lock                the run lock (flock), held by the one run that writes here

Every file is written to a temporary name in the same directory and moved into place with
``os.replace``, so a crash leaves either the old file, the new file, or a stray ``.tmp-*`` file
that :meth:`ResultsStore.clean_temp` removes — never a truncated result.  The ``.npz`` is moved
into place before the ``.json`` record, so a record never points at a missing log.

Diverged, safety-stopped and sensor-fault trials are results, not failures of the run: they
are recorded with their reason (and their partial log when there is one) and are counted in the
metrics table with ``status = "diverged" | "safety_stop" | "sensor_fault"`` (their metrics may be
NaN).  The analysis counts the first two as controller failures, never the third.

One run at a time.  :meth:`ResultsStore.open` takes an exclusive lock on ``<root>/.lock``
*before* it changes anything (the manifest's ``runs`` list, stale temporary files), holds it
while the run runs and releases it at :meth:`ResultsStore.close` (or at the end of a ``with``
block, or when the process ends, however it ends).  A second run on the same directory is
refused with a :class:`~dqadmittance.errors.ConfigError` and changes no byte in it.  Reading a
store (``report``: :meth:`ResultsStore.existing`) takes no lock.

Damaged results.  A record carries the size and SHA-256 of its log (``log_size``,
``log_sha256``).  :meth:`ResultsStore.scan` checks every record (it parses, its fields have the
right types, its metrics are numbers or null, its log is there with the recorded size and
checksum); a run moves each damaged trial aside with :meth:`ResultsStore.quarantine` (to
``trials/damaged/<id>.<time>.json|.npz`` plus a ``.why.json`` saying what was wrong, kept for
inspection) and runs it again; ``report`` names the damaged trials and reports without them.

File modes.  New files get ``0o666 & ~umask`` (like ``open``); a replaced file keeps its mode.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import platform
import stat
import sys
import tempfile
import time
import weakref
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from ..errors import ConfigError
from . import lifeline

FORMAT_VERSION = 1
MANIFEST = "manifest.json"
TRIALS = "trials"
DAMAGED = "damaged"
LOCK = ".lock"
_TMP_MARK = ".tmp-"

FINISHED_STATUSES = ("ok", "diverged", "safety_stop", "sensor_fault")
"""Statuses of a finished trial (``"error"`` is not one: such a trial is retried)."""

VERSIONED_PACKAGES = (
    "dqadmittance",
    "numpy",
    "scipy",
    "pandas",
    "pyarrow",
    "mujoco",
    "pin",
    "dqrobotics",
    "matplotlib",
    "statsmodels",
    "tqdm",
)


# --------------------------------------------------------------------------------------------
# atomic writes


def _umask() -> int:
    """The process's umask, read without changing it where Linux allows (``/proc``)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        pass
    mask = os.umask(0o022)  # pragma: no cover
    os.umask(mask)  # pragma: no cover
    return mask  # pragma: no cover


def _target_mode(path: Path) -> int:
    """The mode ``path`` keeps when it is replaced, or ``0o666 & ~umask`` for a new file."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        return 0o666 & ~_umask()


def atomic_write(path: str | Path, writer: Callable[[Path], Any]) -> Path:
    """Write ``path`` atomically: ``writer(tmp)`` writes a temporary file in the same directory
    (with the same suffix, so writers such as ``numpy.savez`` keep the name), which is then
    fsync'ed and moved onto ``path`` with :func:`os.replace`.  On any exception (including
    KeyboardInterrupt) the temporary file is removed and ``path`` is left untouched.

    The file gets the mode of the file it replaces, or ``0o666 & ~umask`` when it is new.  In a
    worker whose main process has died (:mod:`.lifeline`) the process exits instead of
    moving the file into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}{_TMP_MARK}", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        writer(tmp)
        os.chmod(tmp, _target_mode(path))
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        lifeline.check()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Atomically write a UTF-8 text file."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """Atomically write JSON (NaN/inf written as null)."""
    return atomic_write_text(path, json.dumps(_json_safe(data), indent=2, sort_keys=False) + "\n")


def _json_safe(value: Any) -> Any:
    import numpy as np

    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


# --------------------------------------------------------------------------------------------
# provenance


def package_versions() -> dict[str, str]:
    """Installed versions of the packages that produce a result, plus Python and the platform."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_revision(start: str | Path | None = None) -> str | None:
    """The commit of the source checkout (read from ``.git`` without running git), or None."""
    here = Path(start) if start is not None else Path(__file__).resolve().parent
    for folder in (here, *here.parents):
        dot_git = folder / ".git"
        if not dot_git.exists():
            continue
        try:
            if dot_git.is_file():  # worktree / submodule: "gitdir: <path>"
                text = dot_git.read_text().strip()
                if not text.startswith("gitdir:"):
                    return None
                dot_git = (folder / text.split(":", 1)[1].strip()).resolve()
            head = (dot_git / "HEAD").read_text().strip()
            if not head.startswith("ref:"):
                return head or None
            ref = head.split(":", 1)[1].strip()
            common = dot_git
            if (dot_git / "commondir").exists():
                common = (dot_git / (dot_git / "commondir").read_text().strip()).resolve()
            for base in (dot_git, common):
                ref_file = base / ref
                if ref_file.exists():
                    return ref_file.read_text().strip() or None
                packed = base / "packed-refs"
                if packed.exists():
                    for line in packed.read_text().splitlines():
                        parts = line.split()
                        if len(parts) == 2 and parts[1] == ref:
                            return parts[0]
            return None
        except OSError:
            return None
    return None


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, Mapping):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix.rstrip("."): data}


def config_differences(stored: Mapping[str, Any], requested: Mapping[str, Any]) -> list[str]:
    """Dotted keys whose values differ, as ``"key: stored X, requested Y"`` lines."""
    a, b = _flatten(stored), _flatten(requested)
    lines = []
    for key in sorted(set(a) | set(b)):
        if a.get(key, "<absent>") != b.get(key, "<absent>"):
            lines.append(f"{key}: stored {a.get(key, '<absent>')!r}, requested {b.get(key, '<absent>')!r}")
    return lines


# --------------------------------------------------------------------------------------------
# the store


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file, hex (≈ 1 GB/s with the CPU's SHA extensions)."""
    with open(path, "rb") as fh:
        if hasattr(hashlib, "file_digest"):
            return hashlib.file_digest(fh, "sha256").hexdigest()
        h = hashlib.sha256()  # pragma: no cover - Python < 3.11
        for block in iter(lambda: fh.read(1 << 20), b""):  # pragma: no cover
            h.update(block)
        return h.hexdigest()  # pragma: no cover


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class Damage:
    """A finished trial whose files are damaged: ``problem`` says what is wrong."""

    trial_id: str
    problem: str

    def __str__(self) -> str:
        return f"{self.trial_id}: {self.problem}"


class ResultsStore:
    """A results directory (see the module docstring for the layout).

    Use :meth:`open` to create one or to reopen one made with the same configuration; the
    object it returns holds the directory's run lock until :meth:`close` (it is also a context
    manager).  :meth:`existing` opens one for reading only (no lock).  The object is small and
    picklable (the lock is not pickled), so worker processes can write their own trials.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self._lock_fh = None
        self._lock_finalizer = None

    def __getstate__(self) -> dict[str, Any]:
        return {"root": self.root}

    def __setstate__(self, state: Mapping[str, Any]) -> None:
        self.__init__(state["root"])

    # -- paths -------------------------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        return self.root / MANIFEST

    @property
    def trials_dir(self) -> Path:
        return self.root / TRIALS

    @property
    def damaged_dir(self) -> Path:
        return self.trials_dir / DAMAGED

    def log_path(self, trial_id: str) -> Path:
        return self.trials_dir / f"{trial_id}.npz"

    def record_path(self, trial_id: str) -> Path:
        return self.trials_dir / f"{trial_id}.json"

    def error_path(self, trial_id: str) -> Path:
        return self.trials_dir / f"{trial_id}.error.json"

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.root)!r})"

    # -- the run lock ------------------------------------------------------------------------
    @property
    def locked(self) -> bool:
        """Whether this object holds the directory's run lock."""
        return self._lock_fh is not None

    def acquire(self) -> "ResultsStore":
        """Take the directory's exclusive run lock (creates the directory and ``.lock`` if
        needed); nothing else is touched.  Idempotent for this object.

        Raises:
            ConfigError: another run (another process, or another store object) holds it.
        """
        if self._lock_fh is not None:
            return self
        self.root.mkdir(parents=True, exist_ok=True)
        fh = open(self.root / LOCK, "a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            fh.close()
            raise ConfigError(
                f"results directory {str(self.root)!r} is in use by another run; wait for it or use another --out"
            ) from err
        self._lock_fh = fh
        self._lock_finalizer = weakref.finalize(self, fh.close)
        return self

    def close(self) -> None:
        """Release the run lock (if held).  The object stays usable for reading."""
        fh, self._lock_fh = self._lock_fh, None
        if self._lock_finalizer is not None:
            self._lock_finalizer.detach()
            self._lock_finalizer = None
        if fh is not None:
            fh.close()

    def __enter__(self) -> "ResultsStore":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @contextlib.contextmanager
    def lock(self):
        """Hold the run lock for a block (for a store made with ``ResultsStore(root)``); a lock
        this object already holds (from :meth:`open`) stays held after the block."""
        held = self.locked
        self.acquire()
        try:
            yield self
        finally:
            if not held:
                self.close()

    # -- creation / reopening ----------------------------------------------------------------
    @classmethod
    def open(
        cls,
        root: str | Path,
        *,
        experiment: str,
        config: Mapping[str, Any],
        config_key: Mapping[str, Any],
        trial_ids: Iterable[str],
        seeds: Mapping[str, Any] | None = None,
        config_toml: str | None = None,
        run_info: Mapping[str, Any] | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> "ResultsStore":
        """Create the store at ``root`` or reopen it, holding its run lock (release it with
        :meth:`close` or a ``with`` block).

        The checks come first, then the lock, then the checks again under the lock, and only
        then is anything written (a ``runs`` entry in the manifest, stale temporary files
        removed): a refused open changes no byte in the directory.

        Args:
            experiment: ``"wrench"`` or ``"campaign"`` (must match a reopened store).
            config: the full resolved configuration (``ExperimentConfig.to_dict()``).
            config_key: the part of the configuration that determines the results; a
                reopened store whose stored key differs is refused.
            trial_ids: every trial of the experiment.
            seeds: the seeds used (root seed, noise seed per trial).
            config_toml: TOML text written to ``config.toml``.
            run_info: appended to the manifest's ``runs`` list (versions/git are added).
            extra: more manifest entries written at creation (e.g. the campaign's pairs).

        Raises:
            ConfigError: the directory is in use by another run, holds results of another
                configuration or another experiment, or is a non-empty directory that is not
                a results store.
        """
        store = cls(root)
        key = json.loads(json.dumps(_json_safe(config_key)))
        store._check_reopen(experiment, key)  # read only: refuse before touching anything
        store.acquire()
        try:
            manifest = store._check_reopen(experiment, key)  # again: another run may have made it
            run = {
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "versions": package_versions(),
                "git_revision": git_revision(),
                **(dict(run_info) if run_info else {}),
            }
            if manifest is not None:
                manifest.setdefault("runs", []).append(run)
                atomic_write_json(store.manifest_path, manifest)
                store.clean_temp()
                return store
            store.clean_temp()  # left by a creation that was interrupted
            store.trials_dir.mkdir(parents=True, exist_ok=True)
            if config_toml is not None:
                atomic_write_text(store.root / "config.toml", config_toml)
            manifest = {
                "format": FORMAT_VERSION,
                "experiment": experiment,
                "created": run["started"],
                "config": _json_safe(config),
                "config_key": key,
                "seeds": _json_safe(seeds or {}),
                "trial_ids": list(trial_ids),
                **_json_safe(dict(extra or {})),
                "runs": [run],
            }
            atomic_write_json(store.manifest_path, manifest)
            return store
        except BaseException:
            store.close()
            raise

    def _check_reopen(self, experiment: str, key: Mapping[str, Any]) -> dict[str, Any] | None:
        """The stored manifest if the directory may be reopened for ``experiment`` with config
        key ``key``, None if it is new or empty; raises ConfigError otherwise.  Reads only."""
        if self.manifest_path.exists():
            manifest = self.manifest()
            if manifest.get("experiment") != experiment:
                raise ConfigError(
                    f"results directory {str(self.root)!r} holds a {manifest.get('experiment')!r} experiment, "
                    f"not {experiment!r}; use another --out directory"
                )
            diffs = config_differences(manifest.get("config_key", {}), key)
            if diffs:
                shown = "\n  ".join(diffs[:12]) + ("\n  ..." if len(diffs) > 12 else "")
                raise ConfigError(
                    f"results directory {str(self.root)!r} was made with a different configuration:\n  {shown}\n"
                    f"Use a new --out directory, or resume with the stored one "
                    f"(--config {str(self.root / 'config.toml')!r})."
                )
            return manifest
        if self.root.is_dir() and not self._only_our_leftovers():
            raise ConfigError(
                f"{str(self.root)!r} is a non-empty directory without {MANIFEST}: not a results store; "
                "use a new or empty --out directory"
            )
        return None

    def _only_our_leftovers(self) -> bool:
        """The directory (without a manifest) holds nothing but what :meth:`open` writes before
        the manifest — the lock, an empty ``trials/``, ``config.toml``, temporary files — as
        after a crash or a kill during its creation (or while another run creates it)."""
        for p in self.root.iterdir():
            if p.name in (LOCK, "config.toml") or (p.name.startswith(".") and _TMP_MARK in p.name):
                continue
            if p.name == TRIALS and p.is_dir() and not any(not q.name.startswith(".") for q in p.iterdir()):
                continue
            return False
        return True

    @classmethod
    def existing(cls, root: str | Path) -> "ResultsStore":
        """Open a store that must already exist, for reading (``report``; takes no lock)."""
        store = cls(root)
        if not store.manifest_path.exists():
            raise ConfigError(f"{str(store.root)!r} is not a results directory (no {MANIFEST})")
        return store

    def manifest(self) -> dict[str, Any]:
        try:
            manifest = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ConfigError(f"cannot read {str(self.manifest_path)!r}: {err}") from err
        if not isinstance(manifest, dict):
            raise ConfigError(f"{str(self.manifest_path)!r} is not a results manifest (a JSON {type(manifest).__name__})")
        return manifest

    def clean_temp(self) -> list[Path]:
        """Remove temporary files left by an interrupted write; returns what was removed.
        Only call it while holding the lock (another run's temporary files are live)."""
        removed = []
        for folder in (self.root, self.trials_dir):
            if folder.is_dir():
                for p in folder.iterdir():
                    if p.name.startswith(".") and _TMP_MARK in p.name:
                        p.unlink(missing_ok=True)
                        removed.append(p)
        return removed

    # -- trials ------------------------------------------------------------------------------
    def is_done(self, trial_id: str) -> bool:
        """Whether the trial finished (its record exists; see :meth:`scan` for its soundness)."""
        return self.record_path(trial_id).exists()

    def done_ids(self) -> set[str]:
        if not self.trials_dir.is_dir():
            return set()
        return {
            p.name[: -len(".json")]
            for p in self.trials_dir.iterdir()
            if p.name.endswith(".json") and not p.name.endswith(".error.json") and not p.name.startswith(".")
        }

    def write_trial(self, trial_id: str, log: Any, record: Mapping[str, Any], *,
                    log_format: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Store a finished trial: the log (if any) then its record (with the log's size and
        SHA-256), each atomically.  ``log_format``: keyword options of the log's ``save``
        (:meth:`dqadmittance.sim.trial.TrialLog.save`: precision, every, compress), kept in
        the record's ``log_format``; ``None``: the log's own defaults.  Whatever is computed
        from the log (metrics) must be in ``record`` already: a compact log drops steps."""
        record = dict(record)
        # options only for a log that takes them (a TrialLog; the tests' fakes save(path) only)
        fmt = dict(log_format) if log_format and hasattr(log, "stored_arrays") else None
        if log is not None:
            written: dict[str, Any] = {}

            def save(tmp: Path) -> None:
                if fmt:
                    log.save(tmp, **fmt)
                else:
                    log.save(tmp)
                written["size"] = tmp.stat().st_size
                written["sha256"] = file_digest(tmp)

            atomic_write(self.log_path(trial_id), save)
            record["log_file"] = self.log_path(trial_id).name
            if fmt:
                record["log_format"] = fmt
            record["log_size"] = written["size"]
            record["log_sha256"] = written["sha256"]
        else:
            record["log_file"] = None
        record.setdefault("finished", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        atomic_write_json(self.record_path(trial_id), record)
        self.error_path(trial_id).unlink(missing_ok=True)
        return record

    def write_error(self, trial_id: str, record: Mapping[str, Any]) -> None:
        """Record a trial that raised (not finished: it is retried by the next run)."""
        atomic_write_json(self.error_path(trial_id), dict(record))

    def record(self, trial_id: str) -> dict[str, Any]:
        """The stored record (unchecked: see :meth:`check` for one that may be damaged)."""
        return json.loads(self.record_path(trial_id).read_text(encoding="utf-8"))

    def check(self, trial_id: str, *, logs: bool = True) -> tuple[dict[str, Any] | None, str | None]:
        """Check a finished trial's files: ``(record, None)`` when sound, ``(None, problem)``
        when damaged.  The record must parse, be this trial's, have a finished status, numeric
        (or null) metrics and event counts; its log must exist with the recorded size and —
        with ``logs`` — the recorded SHA-256 (a record without a checksum, from an older
        version, gets the zip archive's own CRC check instead)."""
        path = self.record_path(trial_id)
        try:
            data = path.read_bytes()
        except OSError as err:
            return None, f"record unreadable ({type(err).__name__}: {err})"
        if not data.strip():
            return None, "record is empty"
        try:
            rec = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            return None, f"record is not valid JSON, truncated? ({err})"
        problem = _record_problem(trial_id, rec)
        if problem:
            return None, problem
        if rec["log_file"] is None:
            return rec, None
        log = self.trials_dir / rec["log_file"]
        try:
            size = log.stat().st_size
        except FileNotFoundError:
            return None, f"log {rec['log_file']} is missing"
        if "log_size" in rec and size != rec["log_size"]:
            return None, f"log {rec['log_file']} has {size} bytes, {rec['log_size']} were written (truncated?)"
        if logs:
            if "log_sha256" in rec:
                if file_digest(log) != rec["log_sha256"]:
                    return None, f"log {rec['log_file']} does not match its recorded SHA-256 (corrupted)"
            else:
                problem = _zip_problem(log)
                if problem:
                    return None, f"log {rec['log_file']} {problem}"
        return rec, None

    def scan(self, *, logs: bool = True) -> tuple[list[dict[str, Any]], list[Damage]]:
        """Check every finished trial (:meth:`check`): the sound records in the manifest's
        trial order, and the damaged trials.  Reads only."""
        records, damaged = [], []
        for tid in self._ordered(self.done_ids()):
            rec, problem = self.check(tid, logs=logs)
            if problem is None:
                records.append(rec)
            else:
                damaged.append(Damage(tid, problem))
        return records, damaged

    def quarantine(self, damage: Damage) -> list[Path]:
        """Move a damaged trial's record and log to ``trials/damaged/<id>.<time>.*`` with a
        ``.why.json`` saying what was wrong (the trial is then not finished, and is run again).
        Call it only while holding the lock.  Returns the moved files' new paths."""
        self.damaged_dir.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S") + f"-{time.time_ns() % 1_000_000_000:09d}"
        base = self.damaged_dir / f"{damage.trial_id}.{stamp}"
        moved = []
        for src, suffix in ((self.log_path(damage.trial_id), ".npz"), (self.record_path(damage.trial_id), ".json")):
            if src.exists():
                dst = base.with_name(base.name + suffix)
                os.replace(src, dst)
                moved.append(dst)
        atomic_write_json(
            base.with_name(base.name + ".why.json"),
            {"id": damage.trial_id, "problem": damage.problem, "found": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
             "files": [p.name for p in moved]},
        )
        return moved

    def quarantined(self) -> list[dict[str, Any]]:
        """What :meth:`quarantine` moved aside so far (``.why.json`` contents, oldest first)."""
        if not self.damaged_dir.is_dir():
            return []
        out = []
        for p in sorted(self.damaged_dir.glob("*.why.json")):
            try:
                info = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError):
                info = {"id": p.name.split(".", 1)[0], "problem": "(unreadable note)"}
            if isinstance(info, dict):
                out.append(info)
        return out

    def _ordered(self, ids: Iterable[str]) -> list[str]:
        try:
            trial_ids = self.manifest().get("trial_ids", [])
        except ConfigError:
            trial_ids = []
        order = {tid: i for i, tid in enumerate(trial_ids if isinstance(trial_ids, list) else [])}
        return sorted(ids, key=lambda t: (order.get(t, len(order)), t))

    def records(self) -> list[dict[str, Any]]:
        """Records of every finished trial that passes the cheap checks (:meth:`check` without
        the log checksum), in the manifest's trial order; :meth:`scan` also says which are
        damaged and checks the logs' checksums."""
        return self.scan(logs=False)[0]

    def errors(self) -> list[dict[str, Any]]:
        """Records of the trials that raised (an unreadable one is reported as such)."""
        if not self.trials_dir.is_dir():
            return []
        out = []
        for p in sorted(self.trials_dir.glob("*.error.json")):
            try:
                rec = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
                rec = None
                reason = f"its error record {p.name} is unreadable ({err})"
            if not isinstance(rec, dict):
                rec = {"id": p.name[: -len(".error.json")], "status": "error",
                       "reason": reason if rec is None else f"its error record {p.name} is not a record"}
            out.append(rec)
        return out

    def pending(self, trial_ids: Iterable[str]) -> list[str]:
        done = self.done_ids()
        return [t for t in trial_ids if t not in done]

    def load_log(self, trial_id: str, loader: Callable[[Path], Any] | None = None) -> Any:
        """Load a stored log with ``loader`` (default ``dqadmittance.sim.trial.TrialLog.load``)."""
        path = self.log_path(trial_id)
        if loader is None:
            from ..sim.trial import TrialLog  # imported late: the simulation layer is optional here

            loader = TrialLog.load
        return loader(path)

    # -- metrics table -----------------------------------------------------------------------
    def metrics_frame(self, records: Iterable[Mapping[str, Any]] | None = None):
        """DataFrame, one row per finished trial: id, controller, pair, start, status, reason,
        wall_s, one column per metric (NaN where a trial has none) and one ``events_<name>``
        column per event count of the trial (``record["events"]``; NaN where a record has none).
        ``records`` default: :meth:`records` (damaged trials left out)."""
        import pandas as pd

        rows = []
        for rec in self.records() if records is None else records:
            row = {
                "id": rec["id"],
                "experiment": rec.get("experiment"),
                "controller": rec.get("controller"),
                "pair": rec.get("pair"),
                "start": rec.get("start"),
                "status": rec.get("status"),
                "reason": rec.get("reason") or "",
                "wall_s": rec.get("wall_s"),
            }
            for k, v in (rec.get("metrics") or {}).items():
                row[k] = float("nan") if v is None else v
            for k, v in (rec.get("events") or {}).items():
                row[f"events_{k}"] = float("nan") if v is None else v
            rows.append(row)
        df = pd.DataFrame(rows)
        if len(df) and "pair" in df and df["pair"].notna().all():
            df["pair"] = df["pair"].astype(int)
        return df

    def write_metrics(self, records: Iterable[Mapping[str, Any]] | None = None):
        """Write ``metrics.parquet`` and ``metrics.csv`` (atomically); returns the DataFrame."""
        df = self.metrics_frame(records)
        try:
            atomic_write(self.root / "metrics.parquet", lambda tmp: df.to_parquet(tmp, index=False))
        except ImportError:  # pragma: no cover - pyarrow is a dependency
            pass
        atomic_write(self.root / "metrics.csv", lambda tmp: df.to_csv(tmp, index=False))
        return df


_RECORD_TYPES = {"id": str, "status": str, "metrics": dict}


def _record_problem(trial_id: str, rec: Any) -> str | None:
    """What is wrong with a parsed record's schema, or None."""
    if not isinstance(rec, dict):
        return f"record is a JSON {type(rec).__name__}, not an object"
    for key, kind in _RECORD_TYPES.items():
        if not isinstance(rec.get(key), kind):
            return f"record field {key!r} is missing or not a {kind.__name__}"
    if rec["id"] != trial_id:
        return f"record is for trial {rec['id']!r}"
    if rec["status"] not in FINISHED_STATUSES:
        return f"record status {rec['status']!r} is not a finished status"
    for name, value in rec["metrics"].items():
        if value is not None and not (_is_number(value) and not math.isinf(value)):
            return f"metric {name!r} is not a number ({value!r})"
    events = rec.get("events")
    if events is not None:
        if not isinstance(events, dict) or not all(_is_number(v) for v in events.values()):
            return "record field 'events' is not a table of counts"
    if rec.get("wall_s") is not None and not _is_number(rec["wall_s"]):
        return "record field 'wall_s' is not a number"
    if "log_file" not in rec:
        return "record field 'log_file' is missing"
    if rec["log_file"] is not None and rec["log_file"] != f"{trial_id}.npz":
        return f"record names log {rec['log_file']!r}, expected {trial_id}.npz"
    if rec["log_file"] is not None:
        if "log_size" in rec and not (_is_number(rec["log_size"]) and rec["log_size"] >= 0):
            return "record field 'log_size' is not a size"
        if "log_sha256" in rec and not (isinstance(rec["log_sha256"], str) and len(rec["log_sha256"]) == 64):
            return "record field 'log_sha256' is not a SHA-256"
        if "log_format" in rec and not isinstance(rec["log_format"], dict):
            return "record field 'log_format' is not a table"
    derived = rec.get("derived")
    if derived is not None and not (isinstance(derived, dict) and all(v is None or (_is_number(v) and math.isfinite(v))
                                                                      for v in derived.values())):
        return "record field 'derived' is not a table of numbers"
    return None


def _zip_problem(path: Path) -> str | None:
    """Whether a ``.npz`` (a zip archive) is whole: every member's CRC (None if sound)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
    except (OSError, zipfile.BadZipFile, EOFError, ValueError) as err:
        return f"is not a readable archive ({type(err).__name__}: {err})"
    return f"member {bad} fails its CRC check" if bad else None


__all__ = [
    "Damage",
    "FINISHED_STATUSES",
    "ResultsStore",
    "atomic_write",
    "atomic_write_json",
    "atomic_write_text",
    "config_differences",
    "file_digest",
    "git_revision",
    "package_versions",
]
