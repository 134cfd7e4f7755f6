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
``log_sha256``) and the SHA-256 of its own content (``record_sha256``: :func:`record_digest`).
:meth:`ResultsStore.scan` checks every record (it parses, its fields have the right types, its
metrics are numbers or null, its content hash matches, its log is there with the recorded size
and checksum, and — where the log is stored at full rate — its metrics are those its log gives:
:meth:`ResultsStore.recheck_metrics`); a run moves each damaged trial aside with
:meth:`ResultsStore.quarantine` (to ``trials/damaged/<id>.<time>.json|.npz`` plus a
``.why.json`` saying what was wrong, kept for inspection) and runs it again; ``report`` names
the damaged trials and reports without them.

Edited records.  ``record_sha256`` is the SHA-256 (hex) of the record's canonical JSON —
``json.dumps(record, sort_keys=True, separators=(",", ":"), allow_nan=False)`` (ASCII: the
default ``ensure_ascii``), UTF-8 bytes — of every field but ``record_sha256`` itself, so it
covers the metrics, status, reason, derived values, event counts, the log's checksum and any
field added later, without knowing them.  A record whose hash does not match (a metric, a
status edited by hand in a still-valid JSON file) is damaged like a corrupted log: moved aside
and run again.  The hash is an integrity check, not a signature: whoever knows this scheme can
edit a record and write a matching hash.  The metrics of such a record are still caught where
its log is stored at full rate (the wrench and contact logs by default, every log with
``--full-logs``): the metrics are recomputed from the log and compared
(:meth:`ResultsStore.recheck_metrics`).  A decimated log (the campaign's and sweeps' compact
logs keep every 10th step) cannot give the metrics, so there only the hash protects them, and
a forged log (with its checksum rewritten too) is beyond both checks.

Older records.  A store made before record hashes (manifest ``format`` 1) holds records
without ``record_sha256``: they are accepted (their metrics rechecked from their full-rate logs
where possible), also after the store is reopened by this version, whose new records carry the
hash.  In a store made by this version (``format`` 2) every record carries one, so a record
without it is damaged (its hash was removed, or it was written by hand).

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

FORMAT_VERSION = 2
"""Version of the store (the manifest's ``format``): 1, records without a content hash; 2,
every record carries ``record_sha256`` (:func:`record_digest`)."""
RECORD_HASH = "record_sha256"
"""The record field holding the record's content hash (:func:`record_digest`)."""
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


def record_digest(record: Mapping[str, Any]) -> str:
    """The content hash of a trial record: SHA-256 (hex) of the UTF-8 bytes of
    ``json.dumps(rec, sort_keys=True, separators=(",", ":"), allow_nan=False)``, where ``rec``
    is the record as JSON reads it back (NaN/inf as null, tuples as lists) without its
    ``record_sha256`` field.  Every other field is covered, whatever it is."""
    body = {k: v for k, v in _json_safe(record).items() if k != RECORD_HASH}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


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
        from the log (metrics) must be in ``record`` already: a compact log drops steps.  The
        record is written with its content hash (``record_sha256``: :func:`record_digest`)."""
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
        record.pop(RECORD_HASH, None)
        stored = json.loads(json.dumps(_json_safe(record)))  # the record as it reads back
        record[RECORD_HASH] = stored[RECORD_HASH] = record_digest(stored)
        atomic_write_json(self.record_path(trial_id), stored)
        self.error_path(trial_id).unlink(missing_ok=True)
        return record

    def write_error(self, trial_id: str, record: Mapping[str, Any]) -> None:
        """Record a trial that raised (not finished: it is retried by the next run)."""
        atomic_write_json(self.error_path(trial_id), dict(record))

    def record(self, trial_id: str) -> dict[str, Any]:
        """The stored record (unchecked: see :meth:`check` for one that may be damaged)."""
        return json.loads(self.record_path(trial_id).read_text(encoding="utf-8"))

    def hashes_required(self) -> bool:
        """Whether every record of this store must carry its content hash: a store made by a
        version that writes it (manifest ``format`` >= 2).  The records of an older store
        (``format`` 1, or a manifest that cannot be read) are accepted without it."""
        try:
            fmt = self.manifest().get("format", 1)
        except ConfigError:
            return False
        return isinstance(fmt, int) and not isinstance(fmt, bool) and fmt >= 2

    def check(self, trial_id: str, *, logs: bool = True,
              _hashes_required: bool | None = None) -> tuple[dict[str, Any] | None, str | None]:
        """Check a finished trial's files: ``(record, None)`` when sound, ``(None, problem)``
        when damaged.  The record must parse, be this trial's, have a finished status, numeric
        (or null) metrics and event counts, and match its content hash (``record_sha256``;
        required in a store of format 2, see :meth:`hashes_required`; a record of an older
        store without one is accepted); its log must exist with the recorded size and — with
        ``logs`` — the recorded SHA-256 (a record without a checksum, from an older version,
        gets the zip archive's own CRC check instead), and the record's metrics must be those
        recomputed from its log where the log is stored at full rate
        (:meth:`recheck_metrics`; a decimated log cannot give them: only the hash protects
        its metrics)."""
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
        if RECORD_HASH in rec:
            if record_digest(rec) != rec[RECORD_HASH]:
                return None, "record edited: its content hash does not match (record_sha256)"
        elif self.hashes_required() if _hashes_required is None else _hashes_required:
            return None, ("record edited: it has no content hash (record_sha256), which every record of this store "
                          "carries")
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
            problem = self.recheck_metrics(trial_id, rec)
            if problem:
                return None, problem
        return rec, None

    def recheck_metrics(self, trial_id: str, rec: Mapping[str, Any]) -> str | None:
        """Recompute a record's metrics from its stored log and compare (None: they agree, or
        cannot be recomputed; else what differs).

        Recomputed only where that is sound: the log is stored at full rate (every step:
        the wrench and contact logs by default, every log with ``--full-logs``, the float64
        logs of format 1) and the record's metrics are, by their names, those of a metrics
        function of this package (:func:`_known_metrics`: the paper's and the added metrics,
        ``analysis_metrics``; the contact metrics, ``contact_metrics_of_log``).  Metrics of a
        decimated log (the campaign's compact logs keep every 10th step; the metrics
        functions refuse it), of a log without metrics (a diverged trial) or of another
        metrics function are not recomputed: only the record's hash protects them.

        Tolerances.  A float64 log holds the very samples the metrics were computed from:
        the same code on the same numbers gives the same result, up to the summation order of
        another build of NumPy (≲ n·2⁻⁵³ ≈ 2e-12 relative for the n ≈ 15 000 steps of a
        trial), so ``|a − b| <= 1e-9·max(|a|, |b|) + 1e-12``.  A float32 log holds each
        float64 sample rounded to nearest, a relative change of at most u = 2⁻²⁴ ≈ 6e-8 (the
        times and poses stay float64).  The metrics compared on it are monotone, positively
        homogeneous aggregates of non-negative magnitudes — the maximum, the time mean and
        sqrt(∫x² dt) of d and of ‖u‖ (each ‖u‖ within u of its own value), maxima of a force
        or a penetration — which therefore move by at most u relative; the median of a ratio
        of two rounded samples moves by at most 2u.  Allowed: ``1e-6 ≈ 17u`` relative (8× the
        worst case, far below the 3-4 digits a table shows) plus 1e-30 absolute (samples
        in float32's subnormal range).  Counts read from the log's meta (event counts, the
        surface's stiffness) must be equal; the fraction of steps with cond(M + D̄) <
        cond(M) must lie between the fractions with ``<`` and with ``<=`` in the rounded
        samples (rounding to nearest is monotone: only equal rounded samples are in doubt).
        Metrics that hinge on a threshold crossing or on a difference of near-equal numbers
        (contact: first touch, time of the peak, bounces, settling, overshoot, ripple, steady
        error) are compared only on a float64 log.  ``derived`` values (the gravity share) are
        not recomputed (they need the arm's model): the hash protects them.

        A version that changes how a metric is defined finds the full-rate records written
        before it in disagreement with their logs: they are redone like edited ones (their
        metrics are not this version's).  Cost: a few ms per full-rate log (≈ 8 ms for a 50 s
        float32 wrench log, ≈ 12 ms for a 75 s float64 one), the format only (≈ 0.5 ms) for
        a decimated log; a record and log found to agree are not recomputed again by the same
        process."""
        metrics = rec.get("metrics")
        if not metrics or rec.get("log_file") is None:
            return None
        path = self.trials_dir / rec["log_file"]
        try:
            st = path.stat()
        except OSError as err:
            return f"log {rec['log_file']} cannot be read ({type(err).__name__}: {err})"
        # a record (all of it: metrics, log checksum) and a log file seen to agree before, in this
        # process, agree again: the report scans a store several times
        seen = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino, record_digest(rec))
        if seen in _AGREED:
            return None
        problem = self._recheck(path, rec, metrics)
        if problem is None:
            if len(_AGREED) > 100_000:
                _AGREED.clear()
            _AGREED.add(seen)
        return problem

    def _recheck(self, path: Path, rec: Mapping[str, Any], metrics: Mapping[str, Any]) -> str | None:
        try:
            with _StoredLog(path) as log:
                if not log.full_rate:  # only the format is read: the log is not loaded
                    return None
                known = _known_metrics(frozenset(metrics))
                if known is None:
                    return None
                fn, rules = known
                precision = log.storage.get("precision", "float64")
                try:
                    again = {k: float(v) for k, v in dict(fn(log)).items()}
                except _UnreadableLog:
                    raise
                except Exception as err:  # noqa: BLE001 - the record has metrics its log cannot give
                    return f"record edited: its metrics cannot be recomputed from its log ({type(err).__name__}: {err})"
                for name, stored in metrics.items():
                    rule = "float64" if precision == "float64" else rules.get(name)
                    if rule is None:
                        continue
                    problem = _metric_differs(rule, name, stored, again.get(name, math.nan), log)
                    if problem:
                        return f"record edited: {problem} (recomputed from its {precision} log {rec['log_file']})"
        except _UnreadableLog as err:
            return f"log {rec['log_file']} cannot be read ({err})"
        return None

    def scan(self, *, logs: bool = True) -> tuple[list[dict[str, Any]], list[Damage]]:
        """Check every finished trial (:meth:`check`): the sound records in the manifest's
        trial order, and the damaged trials.  Reads only."""
        records, damaged = [], []
        required = self.hashes_required()
        for tid in self._ordered(self.done_ids()):
            rec, problem = self.check(tid, logs=logs, _hashes_required=required)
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
        column per event count of the trial (``record["events"]``; NaN where a record has none);
        a ``fault_injected`` column (bool) only where some trial had faults injected by the bench.
        ``outcome`` and ``limits`` (:mod:`dqadmittance.sim.outcome`: ``"ok"`` / ``"limits_violated"``
        / the stop, and each exceeded limit as ``"name: value > limit"``) where the records have them.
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
            if rec.get("fault_injected"):
                row["fault_injected"] = True
            if rec.get("outcome") is not None:  # sim.outcome's verdict; records made before it have none
                row["outcome"] = rec["outcome"]
                row["limits"] = "; ".join(f"{k}: {v}" for k, v in (rec.get("limits") or {}).items())
            rows.append(row)
        df = pd.DataFrame(rows)
        if "fault_injected" in df:  # only where the bench injected faults: other tables unchanged
            df["fault_injected"] = df["fault_injected"].fillna(False).astype(bool)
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
    if RECORD_HASH in rec and not (isinstance(rec[RECORD_HASH], str) and len(rec[RECORD_HASH]) == 64):
        return f"record field {RECORD_HASH!r} is not a SHA-256"
    derived = rec.get("derived")
    if derived is not None and not (isinstance(derived, dict) and all(v is None or (_is_number(v) and math.isfinite(v))
                                                                      for v in derived.values())):
        return "record field 'derived' is not a table of numbers"
    return None


class _UnreadableLog(Exception):
    pass


#: (log path, size, mtime, inode, record digest) of the records whose metrics agreed with their
#: logs in this process (ResultsStore.recheck_metrics)
_AGREED: set[tuple[Any, ...]] = set()


class _StoredLog:
    """A stored trial log read lazily, for :meth:`ResultsStore.recheck_metrics`: its format
    first (a decimated log is never loaded), then only the arrays the metrics function reads
    (5 of ~20 for the campaign metrics).  What the metrics functions use of a
    :class:`~dqadmittance.sim.trial.TrialLog` (arrays as attributes and items, ``meta``,
    ``storage``, ``len``), read as :meth:`TrialLog.load <dqadmittance.sim.trial.TrialLog.load>`
    reads them.  A context manager (the archive stays open inside)."""

    def __init__(self, path: Path):
        import zipfile
        import zlib

        import numpy as np

        from ..sim.trial import _FORMAT_KEY, _META_KEY

        self._errors = (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error)
        self._cache: dict[str, Any] = {}
        try:
            self._z = np.load(path, allow_pickle=False)
        except self._errors as err:
            raise _UnreadableLog(f"{type(err).__name__}: {err}") from None
        try:
            names = set(self._z.files)
            self._names = names - {_FORMAT_KEY, _META_KEY}
            fmt = json.loads(str(self._z[_FORMAT_KEY])) if _FORMAT_KEY in names else None
            self._meta_key = _META_KEY if _META_KEY in names else None
            if fmt is None:  # format 1: every step, float64
                fmt = {"format": 1, "precision": "float64", "every": 1}
            if not isinstance(fmt, dict):
                raise ValueError("its format is not a format description")
        except BaseException as err:
            self._z.close()
            if isinstance(err, self._errors):
                raise _UnreadableLog(f"{type(err).__name__}: {err}") from None
            raise
        self.storage = fmt
        self._meta: dict[str, Any] | None = None

    def __enter__(self) -> "_StoredLog":
        return self

    def __exit__(self, *exc: Any) -> None:
        self._z.close()

    @property
    def full_rate(self) -> bool:
        every = self.storage.get("every", 1)
        return isinstance(every, int) and every == 1

    @property
    def meta(self) -> dict[str, Any]:
        if self._meta is None:
            try:
                self._meta = json.loads(str(self._z[self._meta_key])) if self._meta_key else {}
            except self._errors as err:
                raise _UnreadableLog(f"{type(err).__name__}: {err}") from None
        return self._meta

    @property
    def arrays(self) -> "_StoredLog":
        return self

    def get(self, name: str, default: Any = None) -> Any:
        return self[name] if name in self._names else default

    def __contains__(self, name: object) -> bool:
        return name in self._names

    def __getitem__(self, name: str) -> Any:
        if name not in self._names:
            raise KeyError(name)
        if name not in self._cache:
            try:
                self._cache[name] = self._z[name]
            except self._errors as err:
                raise _UnreadableLog(f"{type(err).__name__}: {err}") from None
        return self._cache[name]

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name not in self.__dict__.get("_names", ()):
            raise AttributeError(name)
        return self[name]

    def __len__(self) -> int:
        return int(self["t"].shape[0])


#: allowed differences between a stored metric and the one recomputed from its log (the
#: derivation: ResultsStore.recheck_metrics)
_RTOL64, _ATOL64 = 1e-9, 1e-12
_RTOL32, _ATOL32 = 1e-6, 1e-30


def _known_metrics(names: frozenset[str]) -> tuple[Callable[[Any], Mapping[str, Any]], dict[str, str]] | None:
    """``(metrics function, {metric: rule on a float32 log})`` of the package's metrics
    function whose metric names are exactly ``names``, or None.  Rules: ``"rel"`` (within
    ``_RTOL32``), ``"exact"`` (read from the meta), ``"fraction_lt"`` (the TAC conditioning
    fraction); a metric without a rule is compared on float64 logs only."""
    from ..analysis.metrics import ADDED_METRICS, LONG_HORIZON_METRICS, METRIC_NAMES

    campaign = {**{k: "rel" for k in METRIC_NAMES}, "max_u_late": "rel", "total_u_late": "rel",
                "saturated_steps": "exact", "overspeed_steps": "exact", "joint_limit_steps": "exact",
                "cond_frac_improved": "fraction_lt", "cond_ratio_median": "rel", "md_indefinite_steps": "exact",
                **{k: "rel" for k in LONG_HORIZON_METRICS}}  # sqrt(∫d²), time means and maxima of d
    # (records written before the long-horizon metrics or md_indefinite_steps were added have all the others)
    full = frozenset(METRIC_NAMES + ADDED_METRICS)
    later = frozenset((*LONG_HORIZON_METRICS, "md_indefinite_steps"))
    if names <= full and full - later <= names:
        from .campaign import analysis_metrics

        return analysis_metrics, campaign
    if names == _CONTACT_METRICS:
        from .contact import contact_metrics_of_log

        return contact_metrics_of_log, {"stiffness": "exact", "damping": "exact", "predicted_force": "exact",
                                        "peak_force": "rel", "steady_force": "rel", "peak_penetration": "rel",
                                        "ft_peak_force": "rel"}
    return None


#: the names of the contact experiment's metrics (``contact_metrics_of_log``)
_CONTACT_METRICS = frozenset((
    "reached_contact", "first_touch", "peak_force", "t_peak", "steady_force", "steady_ripple", "overshoot", "bounces",
    "lost_contact_at_end", "settle_time", "settle_after_touch", "stiffness", "damping", "predicted_force",
    "steady_error", "peak_penetration", "ft_peak_force",
))


def _metric_differs(rule: str, name: str, stored: Any, again: float, log: Any) -> str | None:
    """Whether a stored metric (a number or null: NaN) disagrees with the recomputed one."""
    a = math.nan if stored is None else float(stored)
    if math.isnan(a) or not math.isfinite(again):  # a record holds NaN and ±inf as null (JSON)
        return None if math.isnan(a) and not math.isfinite(again) else f"metric {name!r} is {stored!r}, its log gives {again!r}"
    if rule == "fraction_lt":
        import numpy as np

        from ..analysis.metrics import cond_improved, get_array, md_indefinite

        cmd = get_array(log, "diag_cond_MD").reshape(-1)
        cm = get_array(log, "diag_cond_M").reshape(-1)
        # a float32 log may round cond(M + D̄) and cond(M) to equal: either side of ``<``
        lo, hi = float(np.mean(cond_improved(cmd, cm))), float(np.mean((cmd <= cm) & ~md_indefinite(cmd)))
        if lo - _ATOL64 <= a <= hi + _ATOL64:
            return None
        return f"metric {name!r} is {stored!r}, its log gives {lo!r} to {hi!r}"
    if rule == "exact":
        tol = 0.0
    elif rule == "rel":
        tol = _RTOL32 * max(abs(a), abs(again)) + _ATOL32
    else:  # "float64"
        tol = _RTOL64 * max(abs(a), abs(again)) + _ATOL64
    if abs(a - again) <= tol:
        return None
    return f"metric {name!r} is {stored!r}, its log gives {again!r} (allowed difference {tol:.2g})"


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
    "record_digest",
]
