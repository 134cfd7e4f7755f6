"""Studies: campaigns at many points of the configuration space, with common random numbers.

A *study* is a base configuration plus a set of points; every point is a free-motion campaign
(:mod:`.campaign`) whose configuration is the base with the point's overrides.  Shapes:

``one-at-a-time`` (default)
    the base point, plus one point per value of each parameter with every other key at the
    base (a value equal to the base's is the base point itself);
``grid``
    the Cartesian product of every parameter's values.

Explicit ``[[point]]`` entries are added to either shape (e.g. a corner of the space).

Pairs.  By default (``pairs = "all"``) every point runs all of its campaign's pairs.  With
``pairs = "random"`` each point runs a seeded random subset of ``pairs_count`` of them,
drawn without replacement by ``pairs_seed`` (:func:`select_pairs`; the same indices at every
point with as many pairs, so the points keep common random numbers) — never the first draws of
each start, which are no random subset of the campaign.  Both keys are part of the definition
(a changed seed is another study); ``--full`` runs every pair.

A *parameter* is one or more dotted configuration keys set together (``keys``), with a list
of ``values``: each value goes to every key, or, with ``per_key = true``, each value is a list
with one entry per key.  Any validated key of :mod:`.config` may be swept, including the
testbed overrides ``sim.testbed.<field>``; keys that do not affect a campaign (``wrench.*``,
``quick``) are refused.

Study file (TOML)::

    [study]
    name = "robustness"
    description = "..."
    shape = "one-at-a-time"          # or "grid"
    pairs = "random"                 # or "all" (default): which of the campaign's pairs run
    pairs_count = 15                 # pairs = "random": how many, drawn without replacement
    pairs_seed = 1                   # pairs = "random": the seed of that draw

    [base]                           # configuration keys of every point (usual layout)
    campaign.duration = 20.0
    campaign.trials_per_start = 10   # the campaign's 30 pairs; 15 of them run (pairs_count)

    [full]                           # what --full changes (default: 30 pairs, 75 s)
    campaign.duration = 75.0
    campaign.trials_per_start = 10

    [[parameter]]
    name = "friction"
    keys = ["sim.testbed.friction_viscous_fraction", "sim.testbed.friction_coulomb_fraction"]
    values = [0.0, 0.3, 1.0]

    [[point]]                        # a corner: two parameters away from the base at once
    name = "no-friction-heavy-links"
    set = {"sim.testbed.friction_viscous_fraction" = 0.0, "sim.testbed.friction_coulomb_fraction" = 0.0,
           "sim.testbed.link_scale" = 1.25}

Common random numbers.  A campaign's pairs and plant-noise seeds depend only on ``seed`` and
the draw keys (``campaign.q0``, ``trials_per_start``, ``sigma``, ``max_redraws``, ``screen``,
``screen_sigma_min``, and ``admittance.*`` through the kinematic screen); a pair keeps its
label (``s<start>-d<k>``), q_d and noise seed across every point that leaves those keys alone,
so the points differ only by what the study changes.  A point that changes a draw key gets
other pairs; :func:`load_study` says so per point (``Point.pairs_note``) and the manifest
records how many of its pairs equal the base's.

Layout of a study directory ``OUT``::

    OUT/study.json          definition, points (id, overrides, pairs), versions, runs
    OUT/study.toml          the study definition as resolved (re-runnable with --config)
    OUT/points.csv          one row per point
    OUT/points/<point-id>/  one campaign results store per point (resumable, see .store)
    OUT/report/             study.html + CSV tables + figures (dqadmittance.analysis.study_report)

A point id is a readable, filesystem-safe name plus a short hash of the point's overrides
(``friction-0.3-1a2b3c4d``).  Reopening ``OUT`` with another definition is refused with the
list of what changed; each point's store also refuses a changed configuration.

Every point's trials go through one executor and one progress bar
(:func:`.campaign.run_batches`); the most expensive points are queued first.
"""

from __future__ import annotations

import hashlib
import itertools
import dataclasses
import json
import re
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..errors import ConfigError
from .campaign import CAMPAIGN_SECTIONS, Pair, RunSummary, campaign_pairs, campaign_requests, open_campaign_store, run_batches
from .config import ExperimentConfig, _toml_value, load_config, parse_assignment, read_toml
from .executors import Executor, make_executor
from .store import ResultsStore, atomic_write, atomic_write_json, atomic_write_text, config_differences, git_revision, package_versions
from .trials import TrialRequest, simulate

STUDY_FORMAT = 1
STUDY_MANIFEST = "study.json"
POINTS_DIR = "points"
REPORT_DIR = "report"
SHAPES = ("one-at-a-time", "grid")

#: what ``--full`` sets when the study file has no ``[full]`` table: the paper's campaign size
FULL_DEFAULT: dict[str, Any] = {"campaign.trials_per_start": 10, "campaign.duration": 75.0}

#: keys whose change changes a campaign's pairs (q_d draws, noise seeds)
DRAW_KEYS = ("seed", "campaign.q0", "campaign.trials_per_start", "campaign.sigma", "campaign.max_redraws",
             "campaign.screen", "campaign.screen_sigma_min")

_SWEEPABLE_SECTIONS = (*CAMPAIGN_SECTIONS, "robot", "robot_effector")  # the robot: a base key (each point's store names it)
_HASH_LEN = 8

# CPU seconds per simulated second of one trial, c0 + c1 / Ts, metrics included (measured with
# time.process_time on 20 s campaign trials of the LWR4+ testbed, 1 ms physics step, the compiled
# core loop: 0.012 s/s at Ts = 5 ms, 0.018 at 2 ms, 0.029 at 1 ms; docs/STUDIES.md), plus
# _COST_TRIAL_S per trial for the rest (the worker's dispatch, the compact log and the record
# written): the robustness study's 945 trials of 20 s took 442 CPU s (3 min 41 s on 2 cores),
# 0.23 s per trial above the trials' own 0.24 s
_COST_C0 = 0.008
_COST_C1 = 2.1e-5
_COST_TRIAL_S = 0.23


# --------------------------------------------------------------------------------------------
# definition


@dataclass(frozen=True)
class Parameter:
    """One swept parameter: ``keys`` set together to each of ``values``.

    ``values[i]`` is a tuple with one value per key (canonical: as the configuration stores
    it).  ``label`` names the axis of the study report's plots.
    """

    name: str
    keys: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]
    label: str
    per_key: bool = False

    def overrides(self, i: int) -> dict[str, Any]:
        return dict(zip(self.keys, self.values[i]))

    def value_text(self, value: tuple[Any, ...]) -> str:
        return _value_text(value[0] if not self.per_key and len(set(map(_freeze, value))) == 1 else list(value))

    def to_dict(self) -> dict[str, Any]:
        vals = [list(v) if self.per_key else v[0] for v in self.values]
        return {"keys": list(self.keys), "values": _plain(vals), "per_key": self.per_key, "label": self.label}


@dataclass(frozen=True)
class StudyDefinition:
    """What a study is (compared when a study directory is reopened)."""

    name: str
    description: str = ""
    shape: str = "one-at-a-time"
    base: Mapping[str, Any] = field(default_factory=dict)
    parameters: tuple[Parameter, ...] = ()
    points: tuple[tuple[str, Mapping[str, Any], str], ...] = ()  # (name, overrides, description)
    full: bool = False
    notes: tuple[str, ...] = ()
    pairs: str = "all"  # "all" or "random" (module docstring)
    pairs_count: int | None = None
    pairs_seed: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able; equal for equal studies (compared on reopen)."""
        out = {
            "name": self.name,
            "description": self.description,
            "shape": self.shape,
            "full": self.full,
            "base": _plain(dict(sorted(self.base.items()))),
            "parameters": {p.name: p.to_dict() for p in self.parameters},
            "points": {n: {"set": _plain(dict(sorted(o.items()))), "description": d} for n, o, d in self.points},
        }
        if self.pairs != "all":  # (a study of all pairs keeps the definition it had before the key existed)
            out["pairs"] = {"selection": self.pairs, "count": self.pairs_count, "seed": self.pairs_seed}
        return out

    def pairs_text(self, n_all: int | None = None) -> str:
        """How the points' pairs are chosen, in words."""
        if self.pairs == "all":
            return "every pair of the campaign" + (f" ({n_all})" if n_all is not None else "")
        of = f" of the campaign's {n_all}" if n_all is not None else ""
        return (f"a seeded random subset: {self.pairs_count}{of} pairs drawn without replacement "
                f"(pairs_seed = {self.pairs_seed}), the same at every point")

    def to_toml(self) -> str:
        """A study file that :func:`load_study_file` reads back to this definition (``--full``
        already applied to ``[base]``)."""
        out = ["# dqadmittance study (resolved); run with: dqadmittance sweep --config FILE", "", "[study]",
               f"name = {_toml_value(self.name)}", f"description = {_toml_value(self.description)}",
               f"shape = {_toml_value(self.shape)}"]
        if self.notes:
            out.append(f"notes = {_toml_value(list(self.notes))}")
        if self.pairs != "all":
            out += [f"pairs = {_toml_value(self.pairs)}", f"pairs_count = {self.pairs_count}", f"pairs_seed = {self.pairs_seed}"]
        out += ["", "[base]"] + [f"{_toml_key(k)} = {_toml_value(_plain(v))}" for k, v in sorted(self.base.items())]
        for p in self.parameters:
            d = p.to_dict()
            out += ["", "[[parameter]]", f"name = {_toml_value(p.name)}", f"label = {_toml_value(p.label)}",
                    f"keys = {_toml_value(d['keys'])}", f"values = {_toml_value(d['values'])}"]
            if p.per_key:
                out.append("per_key = true")
        for name, over, desc in self.points:
            out += ["", "[[point]]", f"name = {_toml_value(name)}", f"description = {_toml_value(desc)}", "[point.set]"]
            out += [f"{_toml_key(k)} = {_toml_value(_plain(v))}" for k, v in sorted(over.items())]
        return "\n".join(out) + "\n"


def _toml_key(key: str) -> str:
    return json.dumps(key)  # a quoted key: the dotted name stays one key


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _freeze(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, Mapping):
        return tuple(sorted((k, _freeze(v)) for k, v in value.items()))
    return value


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return ",".join(_value_text(v) for v in value)
    return str(value)


def flatten_keys(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables (and quoted dotted keys) → ``{"dotted.key": value}``."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        if not isinstance(k, str) or not k:
            raise ConfigError(f"bad key {k!r} in {prefix.rstrip('.') or 'the study'}")
        if isinstance(v, Mapping):
            out.update(flatten_keys(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _check_key(key: str, where: str) -> None:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", key):
        raise ConfigError(f"{where}: {key!r} is not a dotted configuration key such as campaign.duration")
    section = key.split(".", 1)[0]
    if section not in _SWEEPABLE_SECTIONS:
        raise ConfigError(
            f"{where}: {key} cannot be swept: a campaign's results do not depend on it; "
            f"allowed: keys of {', '.join(_SWEEPABLE_SECTIONS)} (see `dqadmittance config`)"
        )


def _resolved_value(cfg: ExperimentConfig, key: str) -> Any:
    """The value ``key`` has in ``cfg`` (testbed fields from the resolved testbed)."""
    if key.startswith("sim.testbed."):
        name = key[len("sim.testbed."):]
        if name in cfg.sim.testbed:
            return _plain(cfg.sim.testbed[name])
        return _plain(getattr(cfg.sim.testbed_config(), name))
    node: Any = cfg.to_dict()
    for part in key.split("."):
        node = node[part]
    return node


def _config(base: Mapping[str, Any], over: Mapping[str, Any], where: str) -> ExperimentConfig:
    try:
        return load_config(overrides={**base, **over})
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None


def _parameter(entry: Mapping[str, Any], index: int, base: Mapping[str, Any]) -> Parameter:
    where = f"study parameter {index + 1}"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{where} must be a table with name, keys, values")
    unknown = sorted(set(entry) - {"name", "keys", "values", "per_key", "label", "key"})
    if unknown:
        raise ConfigError(f"{where}: unknown entry {unknown[0]!r}; allowed: name, keys (or key), values, per_key, label")
    keys = entry.get("keys", [entry["key"]] if "key" in entry else None)
    if isinstance(keys, str):
        keys = [keys]
    if not keys or not isinstance(keys, list) or not all(isinstance(k, str) for k in keys) or len(set(keys)) != len(keys):
        raise ConfigError(f"{where}: keys must be a non-empty list of distinct dotted configuration keys")
    name = entry.get("name", "+".join(k.rsplit(".", 1)[-1] for k in keys))
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: name must be a non-empty string")
    where = f"study parameter {name!r}"
    for k in keys:
        _check_key(k, where)
    values = entry.get("values")
    if not isinstance(values, list) or not values:
        raise ConfigError(f"{where}: values must be a non-empty list")
    per_key = entry.get("per_key", False)
    if not isinstance(per_key, bool):
        raise ConfigError(f"{where}: per_key must be true or false")
    label = entry.get("label", name)
    if not isinstance(label, str):
        raise ConfigError(f"{where}: label must be a string")
    canon: list[tuple[Any, ...]] = []
    for v in values:
        if per_key:
            if not isinstance(v, list) or len(v) != len(keys):
                raise ConfigError(f"{where}: with per_key = true each value must be a list of {len(keys)} entries "
                                  f"(one per key), got {v!r}")
            raw = dict(zip(keys, v))
        else:
            raw = {k: v for k in keys}
        cfg = _config(base, raw, f"{where}, value {_value_text(v)}")
        canon.append(tuple(_resolved_value(cfg, k) for k in keys))
    if len({_freeze(c) for c in canon}) != len(canon):
        raise ConfigError(f"{where}: values repeat ({[_value_text(v) for v in values]})")
    return Parameter(name=name, keys=tuple(keys), values=tuple(canon), label=label, per_key=per_key)


def build_definition(
    data: Mapping[str, Any],
    *,
    full: bool = False,
    base_overrides: Mapping[str, Any] | None = None,
    name: str | None = None,
) -> StudyDefinition:
    """Validate a study table (as read from a study TOML) into a :class:`StudyDefinition`.

    Args:
        data: ``{"study": {...}, "base": {...}, "full": {...}, "parameter": [...], "point": [...]}``.
        full: apply ``[full]`` (default :data:`FULL_DEFAULT`) to the base: the paper-sized study.
        base_overrides: dotted keys that win over ``[base]`` (``--set``).

    Raises:
        ConfigError: an unknown entry or key, a bad value (the message names the parameter,
            the value and the configuration key), repeated values, points or names.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("a study must be a table")
    unknown = sorted(set(data) - {"study", "base", "full", "parameter", "point"})
    if unknown:
        raise ConfigError(f"unknown study table [{unknown[0]}]; allowed: [study], [base], [full], [[parameter]], [[point]]")
    head = data.get("study", {})
    if not isinstance(head, Mapping):
        raise ConfigError("[study] must be a table")
    bad = sorted(set(head) - {"name", "description", "shape", "notes", *_PAIRS_KEYS})
    if bad:
        raise ConfigError(f"unknown key study.{bad[0]}; allowed: name, description, shape, notes, {', '.join(_PAIRS_KEYS)}")
    study_name = name or head.get("name") or "study"
    if not isinstance(study_name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", study_name):
        raise ConfigError(f"study.name = {study_name!r}: allowed: letters, digits, '.', '_', '-'")
    shape = head.get("shape", "one-at-a-time")
    if shape not in SHAPES:
        raise ConfigError(f"study.shape = {shape!r} is not allowed; allowed: {', '.join(map(repr, SHAPES))}")
    description = head.get("description", "")
    notes = head.get("notes", [])
    if not isinstance(description, str) or not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise ConfigError("study.description must be a string and study.notes a list of strings")
    pairs, pairs_count, pairs_seed = _pairs_selection(head)
    if full:  # the paper-sized study runs every pair
        pairs, pairs_count, pairs_seed = "all", None, None

    base = flatten_keys(data.get("base", {}) or {})
    for k in base:
        _check_key(k, "[base]")
    if full:
        full_over = flatten_keys(data.get("full", {}) or {}) or dict(FULL_DEFAULT)
        for k in full_over:
            _check_key(k, "[full]")
        base.update(full_over)
    if base_overrides:
        for k in base_overrides:
            _check_key(k, "--set")
        base.update(base_overrides)
    base_cfg = _config(base, {}, "study base configuration")
    base = {k: _resolved_value(base_cfg, k) for k in base}

    entries = data.get("parameter", [])
    if not isinstance(entries, list):
        raise ConfigError("[[parameter]] must be an array of tables")
    params = tuple(_parameter(e, i, base) for i, e in enumerate(entries))
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise ConfigError(f"study parameters repeat a name: {names}")
    swept = [k for p in params for k in p.keys]
    if len(set(swept)) != len(swept):
        dup = sorted({k for k in swept if swept.count(k) > 1})
        raise ConfigError(f"key {dup[0]} is swept by more than one parameter; put the keys in one parameter (keys = [...])")

    points = []
    entries = data.get("point", [])
    if not isinstance(entries, list):
        raise ConfigError("[[point]] must be an array of tables")
    for i, e in enumerate(entries):
        if not isinstance(e, Mapping) or not isinstance(e.get("name"), str) or not e.get("name"):
            raise ConfigError(f"study point {i + 1} must be a table with a name and a set table")
        bad = sorted(set(e) - {"name", "set", "description"})
        if bad:
            raise ConfigError(f"study point {e['name']!r}: unknown entry {bad[0]!r}; allowed: name, description, set")
        over = flatten_keys(e.get("set", {}) or {})
        if not over:
            raise ConfigError(f"study point {e['name']!r}: set is empty (the base point is always in the study)")
        for k in over:
            _check_key(k, f"study point {e['name']!r}")
        cfg = _config(base, over, f"study point {e['name']!r}")
        points.append((e["name"], {k: _resolved_value(cfg, k) for k in sorted(over)}, str(e.get("description", ""))))
    pnames = [p[0] for p in points]
    if len(set(pnames)) != len(pnames) or "base" in pnames:
        raise ConfigError(f"study point names must be distinct and not 'base': {pnames}")
    if not params and not points:
        raise ConfigError("a study needs at least one [[parameter]] or [[point]] (or --grid KEY=V1,V2,...)")
    return StudyDefinition(name=study_name, description=description, shape=shape, base=base, parameters=params,
                           points=tuple(points), full=full, notes=tuple(notes), pairs=pairs, pairs_count=pairs_count,
                           pairs_seed=pairs_seed)


_PAIRS_KEYS = ("pairs", "pairs_count", "pairs_seed")
PAIR_SELECTIONS = ("all", "random")


def _is_int(v: Any, lo: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= lo


def _pairs_selection(head: Mapping[str, Any]) -> tuple[str, int | None, int | None]:
    """``[study] pairs / pairs_count / pairs_seed`` validated (module docstring)."""
    mode = head.get("pairs", "all")
    if mode not in PAIR_SELECTIONS:
        raise ConfigError(f"study.pairs = {mode!r} is not allowed; allowed: 'all' (every pair of the campaign) or "
                          "'random' (a seeded random subset: with pairs_count and pairs_seed)")
    count, seed = head.get("pairs_count"), head.get("pairs_seed")
    if mode == "all":
        given = [k for k in ("pairs_count", "pairs_seed") if k in head]
        if given:
            raise ConfigError(f"study.{given[0]} applies to pairs = 'random' only (study.pairs is 'all')")
        return "all", None, None
    if not _is_int(count, 2):
        raise ConfigError(f"study.pairs_count = {count!r}: with pairs = 'random' give the number of pairs, an integer >= 2")
    if not _is_int(seed, 0):
        raise ConfigError(f"study.pairs_seed = {seed!r}: with pairs = 'random' give the seed of the draw, an integer >= 0 "
                          "(fixed before any result is seen)")
    return "random", int(count), int(seed)


def select_pairs(pairs: Sequence[Pair], count: int, seed: int) -> list[Pair]:
    """``count`` of ``pairs`` drawn without replacement by ``seed`` (in campaign order): a pair's
    chance to be chosen does not depend on its start or its draw number.  The indices depend
    only on ``seed``, ``count`` and ``len(pairs)``.

    Raises:
        ConfigError: ``count`` exceeds the number of pairs.
    """
    import numpy as np

    if count > len(pairs):
        raise ConfigError(f"study.pairs_count = {count} but the campaign has only {len(pairs)} pairs "
                          "(raise campaign.trials_per_start or lower pairs_count)")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _PAIRS_SEED_TAG]))
    chosen = sorted(int(i) for i in rng.choice(len(pairs), size=count, replace=False))
    return [pairs[i] for i in chosen]


_PAIRS_SEED_TAG = 0x5E1EC7  # keeps this stream apart from the campaign's (seed, tag, ...) streams


# --------------------------------------------------------------------------------------------
# --grid parsing


def _split_top(text: str) -> list[str]:
    """Split on commas outside brackets and quotes."""
    parts, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur).strip())
    return parts


def parse_grid(text: str) -> dict[str, Any]:
    """``"KEY=V1,V2,..."`` (or ``"KEY1+KEY2=V1,V2"``: keys set together) → a parameter entry.

    Each value is read as TOML (numbers, booleans, lists, quoted strings), otherwise taken as
    a bare string (``controller_armature=0,0.05,plant``).

    Raises:
        ConfigError: no ``=``, no values, an empty value, or a key that is not dotted.
    """
    if "=" not in text:
        raise ConfigError(f"--grid {text!r}: expected KEY=V1,V2,... e.g. --grid sim.testbed.link_scale=1.0,1.2")
    lhs, rhs = (s.strip() for s in text.split("=", 1))
    keys = [k.strip() for k in lhs.split("+")]
    for k in keys:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", k):
            raise ConfigError(f"--grid {text!r}: {k!r} is not a dotted key such as campaign.sigma")
    raw = _split_top(rhs)
    if not rhs or any(not r for r in raw):
        raise ConfigError(f"--grid {text!r}: expected a comma-separated list of values after '='")
    values = [parse_assignment(f"v={r}")[1] for r in raw]
    name = "+".join(k.rsplit(".", 1)[-1] for k in keys)
    return {"name": name, "keys": keys, "values": values}


def grid_definition(
    grids: Sequence[str],
    *,
    one_at_a_time: bool = False,
    base_overrides: Mapping[str, Any] | None = None,
    full: bool = False,
    name: str = "grid",
) -> StudyDefinition:
    """A study from ``--grid`` options: the Cartesian product (or one-at-a-time around the
    base) of the parameters."""
    data = {
        "study": {"name": name, "shape": "one-at-a-time" if one_at_a_time else "grid",
                  "description": "from the command line: " + " ".join(f"--grid {g}" for g in grids)},
        "parameter": [parse_grid(g) for g in grids],
    }
    return build_definition(data, full=full, base_overrides=base_overrides)


def shipped_studies() -> list[str]:
    """Names of the studies shipped with the package (``--study NAME``)."""
    folder = resources.files("dqadmittance.experiments") / "studies"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def shipped_study_path(name: str) -> Path:
    known = shipped_studies()
    if name not in known:
        raise ConfigError(f"unknown study {name!r}; shipped studies: {', '.join(known) or 'none'}")
    return Path(str(resources.files("dqadmittance.experiments") / "studies" / f"{name}.toml"))


def load_study_file(path: str | Path, *, full: bool = False, base_overrides: Mapping[str, Any] | None = None) -> StudyDefinition:
    """Read and validate a study TOML file (errors name the file)."""
    try:
        return build_definition(read_toml(path), full=full, base_overrides=base_overrides)
    except ConfigError as err:
        raise ConfigError(f"study {str(path)!r}: {err}") from None


# --------------------------------------------------------------------------------------------
# points


def safe_name(text: str) -> str:
    """A filesystem-safe version of ``text`` (letters, digits, ``.``, ``_``, ``-``, ``=``)."""
    s = re.sub(r"[^A-Za-z0-9._=-]+", "_", text).strip("._-")
    return s[:80] or "point"


def overrides_hash(overrides: Mapping[str, Any]) -> str:
    """Short hash of a point's overrides (canonical JSON)."""
    text = json.dumps(_plain(dict(sorted(overrides.items()))), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:_HASH_LEN]


@dataclass
class Point:
    """One point of a study: a campaign at ``base + overrides``.

    Attributes:
        id: directory name under ``OUT/points/`` (readable name + hash of the overrides).
        name: readable name (``base``, ``friction=0.3``, ``no-friction-heavy-links``).
        overrides: the point's own keys (canonical values), on top of the study's base.
        role: ``"base"``, ``"one-at-a-time"``, ``"grid"`` or ``"point"`` (an explicit point).
        coords: ``{parameter name: value tuple}`` for the parameters this point lies on.
        cfg: the resolved configuration.
        pairs: the campaign's pairs; ``pairs_shared``: how many equal the base's (label,
            q_d, noise seed); ``pairs_note``: why not all, when not.
        aliases: names of explicit ``[[point]]`` entries whose configuration is this point's
            (run once, reported under every name).
    """

    id: str
    name: str
    overrides: dict[str, Any]
    role: str
    coords: dict[str, tuple[Any, ...]]
    cfg: ExperimentConfig
    description: str = ""
    pairs: list[Pair] = field(default_factory=list)
    pairs_shared: int = 0
    pairs_note: str = ""
    aliases: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        """The name with its aliases (``controller_armature=0 (= paper-like)``)."""
        return self.name + (f" (= {', '.join(self.aliases)})" if self.aliases else "")

    @property
    def n_pairs(self) -> int:
        return len(self.pairs)

    def requests(self) -> list[TrialRequest]:
        return campaign_requests(self.cfg, self.pairs)

    def cost_s(self) -> float:
        """Estimated CPU seconds of the point's trials."""
        c = self.cfg
        per_trial = _COST_TRIAL_S + c.campaign.duration * (_COST_C0 + _COST_C1 / c.sim.Ts)
        return per_trial * len(self.pairs) * len(c.campaign.controllers)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "name": self.name,
            "aliases": list(self.aliases),
            "role": self.role,
            "description": self.description,
            "overrides": _plain(self.overrides),
            "coords": {k: _plain(list(v)) for k, v in self.coords.items()},
            "n_pairs": self.n_pairs,
            "trials": self.n_pairs * len(self.cfg.campaign.controllers),
            "duration": self.cfg.campaign.duration,
            "Ts": self.cfg.sim.Ts,
            "pairs_shared_with_base": self.pairs_shared,
            "pairs_note": self.pairs_note,
            "pairs": [p.label for p in self.pairs],
        }


def _pair_key(p: Pair) -> tuple:
    return (p.label, p.q0, p.q_d, p.noise_seed)


def _point_pairs(defn: StudyDefinition, cfg: ExperimentConfig, where: str) -> list[Pair]:
    pairs = campaign_pairs(cfg)
    if defn.pairs == "all":
        return pairs
    try:
        return select_pairs(pairs, defn.pairs_count, defn.pairs_seed)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None


def study_points(defn: StudyDefinition) -> list[Point]:
    """The points of ``defn`` in study order (base first), each validated, with its pairs."""
    base_cfg = _config(defn.base, {}, "study base configuration")
    raw: list[tuple[str, dict[str, Any], str, dict[str, tuple], str]] = []
    base_values = {p.name: tuple(_resolved_value(base_cfg, k) for k in p.keys) for p in defn.parameters}
    if defn.shape == "one-at-a-time":
        raw.append(("base", {}, "base", dict(base_values), "the base configuration"))
        for p in defn.parameters:
            for i, value in enumerate(p.values):
                if _freeze(value) == _freeze(base_values[p.name]):
                    continue  # the base point
                coords = dict(base_values)
                coords[p.name] = value
                raw.append((f"{p.name}={p.value_text(value)}", p.overrides(i), "one-at-a-time", coords, ""))
    else:
        for combo in itertools.product(*[range(len(p.values)) for p in defn.parameters]):
            over: dict[str, Any] = {}
            coords = {}
            parts = []
            for p, i in zip(defn.parameters, combo):
                over.update(p.overrides(i))
                coords[p.name] = p.values[i]
                parts.append(f"{p.name}={p.value_text(p.values[i])}")
            raw.append(("_".join(parts), over, "grid", coords, ""))
    for name, over, desc in defn.points:
        raw.append((name, dict(over), "point", {}, desc))

    points: list[Point] = []
    seen: dict[str, Point] = {}
    base_pairs = {p.label: _pair_key(p) for p in _point_pairs(defn, base_cfg, "the study base")}
    for name, over, role, coords, desc in raw:
        cfg = _config(defn.base, over, f"study point {name!r}")
        full = json.dumps(cfg.section(*CAMPAIGN_SECTIONS), sort_keys=True)
        if full in seen:
            if role != "point":  # pragma: no cover - parameter values are distinct and the base is skipped
                raise ConfigError(f"study points {seen[full].name!r} and {name!r} have the same configuration")
            # an explicit point equal to another (e.g. a corner the defaults already are): one run, two names
            seen[full].aliases.append(name)
            if desc:
                seen[full].description = "; ".join(s for s in (seen[full].description, f"{name}: {desc}") if s)
            continue
        pid = f"{safe_name(name)}-{overrides_hash(over)}"
        pairs = _point_pairs(defn, cfg, f"study point {name!r}")
        shared = sum(1 for p in pairs if base_pairs.get(p.label) == _pair_key(p))
        note = ""
        if shared < len(pairs) or len(pairs) != len(base_pairs):
            changed = sorted(k for k in over if k in DRAW_KEYS or (k.startswith("admittance.") and cfg.campaign.screen))
            why = f" ({', '.join(changed)} changes the draws)" if changed else ""
            note = f"{shared} of its {len(pairs)} pairs are the base's (base: {len(base_pairs)} pairs){why}"
        points.append(Point(id=pid, name=name, overrides=over, role=role, coords=coords, cfg=cfg, description=desc,
                            pairs=pairs, pairs_shared=shared, pairs_note=note))
        seen[full] = points[-1]
    ids = [p.id for p in points]
    if len(set(ids)) != len(ids):  # pragma: no cover - distinct configurations have distinct overrides
        raise ConfigError(f"study point ids repeat: {ids}")
    return points


# --------------------------------------------------------------------------------------------
# the study directory


@dataclass
class Study:
    """A study ready to run in ``out`` (see :func:`open_study`)."""

    definition: StudyDefinition
    points: list[Point]
    out: Path

    @property
    def base_config(self) -> ExperimentConfig:
        return _config(self.definition.base, {}, "study base configuration")

    def point_dir(self, point: Point) -> Path:
        return self.out / POINTS_DIR / point.id

    def store(self, point: Point) -> ResultsStore:
        return ResultsStore(self.point_dir(point))

    def total_trials(self) -> int:
        return sum(p.n_pairs * len(p.cfg.campaign.controllers) for p in self.points)

    def cost_s(self) -> float:
        return sum(p.cost_s() for p in self.points)

    def notes(self) -> list[str]:
        """Pairs notes: which points do not share every pair with the base."""
        out = []
        for p in self.points:
            if p.pairs_note:
                out.append(f"Point {p.name}: {p.pairs_note}; its pairs are not the base's, so its effects are not "
                           "paired with the base's (still paired across controllers within the point).")
        return out


def open_study(defn: StudyDefinition, out: str | Path) -> Study:
    """Create or reopen the study directory ``out`` (refused if it holds another study).

    Raises:
        ConfigError: ``out`` holds a study with another definition (the message lists every
            difference), or is a non-empty directory that is not a study.
    """
    out = Path(out)
    points = study_points(defn)
    definition = json.loads(json.dumps(defn.to_dict()))
    run = {"started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "versions": package_versions(), "git_revision": git_revision()}
    manifest_path = out / STUDY_MANIFEST
    if manifest_path.exists():
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as err:
            raise ConfigError(f"cannot read {str(manifest_path)!r}: {err}") from err
        diffs = config_differences(manifest.get("definition", {}), definition)
        if diffs:
            shown = "\n  ".join(diffs[:12]) + ("\n  ..." if len(diffs) > 12 else "")
            raise ConfigError(
                f"study directory {str(out)!r} holds another study; what changed:\n  {shown}\n"
                f"Use a new --out directory, or resume the stored study with --config {str(out / 'study.toml')!r}."
            )
        manifest.setdefault("runs", []).append(run)
    else:
        if out.exists() and any(out.iterdir()):
            raise ConfigError(f"{str(out)!r} is a non-empty directory without {STUDY_MANIFEST}: not a study directory; "
                              "use a new or empty --out directory")
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "study.toml", defn.to_toml())
        manifest = {"format": STUDY_FORMAT, "kind": "study", "created": run["started"], "definition": definition, "runs": [run]}
    manifest["points"] = [p.to_dict() for p in points]
    manifest["notes"] = list(defn.notes)
    manifest["pairs_notes"] = [p.pairs_note and f"{p.name}: {p.pairs_note}" for p in points if p.pairs_note]
    atomic_write_json(manifest_path, manifest)
    study = Study(definition=defn, points=points, out=out)
    _write_points_csv(study)
    return study


def _write_points_csv(study: Study) -> None:
    import pandas as pd

    rows = []
    for p in study.points:
        d = p.to_dict()
        rows.append({"id": p.id, "name": p.name, "aliases": ", ".join(p.aliases), "role": p.role, "n_pairs": p.n_pairs, "trials": d["trials"],
                     "duration": d["duration"], "Ts": d["Ts"], "pairs_shared_with_base": p.pairs_shared,
                     "pairs_note": p.pairs_note, "overrides": json.dumps(d["overrides"], sort_keys=True)})
    df = pd.DataFrame(rows)
    atomic_write(study.out / "points.csv", lambda tmp: df.to_csv(tmp, index=False))


def existing_study(out: str | Path) -> Study:
    """Reopen a study directory for its report (its stored definition)."""
    out = Path(out)
    path = out / STUDY_MANIFEST
    if not path.exists():
        raise ConfigError(f"{str(out)!r} is not a study directory (no {STUDY_MANIFEST})")
    toml_path = out / "study.toml"
    defn = load_study_file(toml_path)
    stored = json.loads(path.read_text(encoding="utf-8"))
    full = bool(stored.get("definition", {}).get("full"))
    defn = dataclasses.replace(defn, full=full)
    return Study(definition=defn, points=study_points(defn), out=out)


# --------------------------------------------------------------------------------------------
# running


def study_metrics(log: Any) -> dict[str, float]:
    """Metrics function of a study's trials: the six metrics of the paper plus the added ones
    (:func:`dqadmittance.analysis.metrics.campaign_metrics`: TAC's conditioning, event counts,
    late control signal), which the conditioning claims need.  A trial too short for the added
    metrics (< 1 s after the start-up transient) gets none: its record says why."""
    from ..analysis import metrics as m

    if hasattr(m, "campaign_metrics"):
        return m.campaign_metrics(log)
    return m.trial_metrics(log).as_dict()  # pragma: no cover - an analysis layer without the added metrics


@dataclass
class StudyRun:
    """What :func:`run_study` did: one :class:`RunSummary` per point id."""

    study: Study
    summaries: dict[str, RunSummary]
    wall_s: float
    report: Path | None = None

    @property
    def complete(self) -> bool:
        return all(s.complete for s in self.summaries.values())

    def ran(self) -> int:
        return sum(s.ran for s in self.summaries.values())


def run_study(
    study: Study,
    *,
    trial_fn: Callable[[TrialRequest], Any] = simulate,
    executor: Executor | None = None,
    metrics_fn: Callable[[Any], dict] | None = study_metrics,
    progress: bool = True,
) -> StudyRun:
    """Run (or resume) every point's campaign of ``study``: one store per point, all trials
    through one executor and one progress bar, the most expensive points first.  Finished
    trials are never rerun; an interruption keeps every finished trial."""
    executor = make_executor(None) if executor is None else executor
    stores = []
    for p in study.points:
        stores.append(open_campaign_store(p.cfg, study.point_dir(p), p.pairs))
    order = sorted(range(len(study.points)), key=lambda i: -study.points[i].cost_s())
    t0 = time.perf_counter()
    summaries = run_batches(
        [(stores[i], study.points[i].requests()) for i in order],
        trial_fn,
        executor=executor,
        metrics_fn=metrics_fn,
        progress=progress,
        desc=f"study {study.definition.name}",
        # the study's [output] (the base's; compact logs by default: a sweep of thousands of trials stays small)
        log_format=(lambda r, out=study.points[0].cfg.output: out.log_format(r.experiment)) if study.points else None,
    )
    wall = time.perf_counter() - t0
    by_id = {study.points[i].id: s for i, s in zip(order, summaries)}
    timing = {"trials_wall_s": wall, "trials_run": sum(s.ran for s in summaries), "executor": repr(executor),
              "jobs": getattr(executor, "jobs", None), "estimated_cpu_s": study.cost_s(),
              "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    atomic_write_json(study.out / "timing.json", timing)
    return StudyRun(study=study, summaries={p.id: by_id[p.id] for p in study.points}, wall_s=wall)


def point_frames(study: Study) -> dict[str, Any]:
    """``{point id: metrics DataFrame}`` of every point with finished trials (from the stores),
    the trials with injected sensor faults labelled (``fault_injected``: left out of the claims
    and failure counts, :func:`dqadmittance.analysis.claims.label_fault_injected`)."""
    from ..analysis.claims import label_fault_injected

    out = {}
    for p in study.points:
        store = study.store(p)
        if store.manifest_path.exists():
            records = store.records()
            df = store.metrics_frame(records)
            if len(df):
                out[p.id] = label_fault_injected(df, records)
    return out


def describe(study: Study) -> str:
    """A few lines: points, trials, the estimate of CPU time."""
    lines = [f"study {study.definition.name}: {len(study.points)} points, {study.total_trials()} trials "
             f"(~{study.cost_s() / 60:.0f} CPU minutes estimated) into {study.out}"]
    if study.points:
        lines.append(f"  pairs: {study.definition.pairs_text(len(campaign_pairs(study.points[0].cfg)))}")
    for p in study.points:
        lines.append(f"  {p.id}{' (= ' + ', '.join(p.aliases) + ')' if p.aliases else ''}: {p.n_pairs} pairs x {len(p.cfg.campaign.controllers)} controllers, "
                     f"T = {p.cfg.campaign.duration:g} s, Ts = {p.cfg.sim.Ts * 1e3:g} ms"
                     + (f"  [{p.pairs_note}]" if p.pairs_note else ""))
    return "\n".join(lines)


__all__ = [
    "DRAW_KEYS",
    "FULL_DEFAULT",
    "Parameter",
    "Point",
    "Study",
    "StudyDefinition",
    "StudyRun",
    "build_definition",
    "describe",
    "existing_study",
    "flatten_keys",
    "grid_definition",
    "load_study_file",
    "open_study",
    "overrides_hash",
    "parse_grid",
    "point_frames",
    "run_study",
    "safe_name",
    "select_pairs",
    "shipped_studies",
    "shipped_study_path",
    "study_metrics",
    "study_points",
    "write_study_report",
]


def write_study_report(study: Study, out_dir: str | Path | None = None, **kwargs: Any) -> Path:
    """The study report (``OUT/report/study.html``): see :mod:`dqadmittance.analysis.study_report`."""
    from ..analysis.study_report import write_study_report as _write

    return _write(study, Path(out_dir) if out_dir is not None else study.out / REPORT_DIR, **kwargs)
