"""Commands of the experiment layer: ``reproduce``, ``wrench``, ``campaign``, ``report``, ``config``, ``sweep``.

``cli.py`` calls :func:`register` with its sub-parser collection.  Every long command shows a
progress bar (trials done, ETA) on stderr; ``--no-progress`` turns it off.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from ..errors import ConfigError

DEFAULT_OUT = "results"
MAX_JOBS = 1024


def _jobs(text: str) -> int:
    """``--jobs``: an integer from 1 to :data:`MAX_JOBS` (argparse reports anything else)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer from 1 to {MAX_JOBS}, got {text!r}") from None
    if not 1 <= value <= MAX_JOBS:
        raise argparse.ArgumentTypeError(f"expected an integer from 1 to {MAX_JOBS}, got {value}")
    return value


def _cluster_timeout(text: str) -> float:
    """``--cluster-timeout``: seconds above 0, at most MAX_CONNECT_TIMEOUT (argparse reports anything else)."""
    from .distributed import MAX_CONNECT_TIMEOUT

    expected = f"expected a positive number of seconds, at most {MAX_CONNECT_TIMEOUT:g}, got {text!r}"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(expected) from None
    if not 0 < value <= MAX_CONNECT_TIMEOUT:  # (NaN fails too)
        raise argparse.ArgumentTypeError(expected)
    return value


def _executor(args: argparse.Namespace):
    """The executor of ``--jobs`` / ``--cluster`` / ``--cluster-timeout``, made before any work:
    a malformed cluster address is refused at once, and an unreachable scheduler after the
    connect timeout, before the configuration is loaded or the results folder touched."""
    from .executors import make_executor

    executor = make_executor(args.jobs, args.cluster, connect_timeout=args.cluster_timeout)
    if args.cluster is not None:
        executor.check_reachable()
    return executor


def add_robot_options(p: argparse.ArgumentParser) -> None:
    """``--robot NAME|PATH.urdf`` and ``--effector FRAME`` (the configuration's ``robot`` and
    ``robot_effector``)."""
    p.add_argument("--robot", metavar="NAME|PATH.urdf",
                   help="the arm: lwr4 (default, the paper's), panda (1 kHz, preset panda) or a 7-joint URDF file "
                   "(with --effector; preset urdf; a gripper's joints are dropped with a note); it chooses sim.Ts, "
                   "sim.preset and the q0 defaults unless set (a URDF arm's: inside its limits, docs/ROBOTS.md)")
    p.add_argument("--effector", metavar="FRAME", help="the effector link of a --robot URDF")


#: the SI admittance-gain options of every command → their ``[admittance.si]`` keys
SI_OPTIONS = {"mass": "--mass", "stiffness": "--stiffness", "damping": "--damping", "damping_ratio": "--damping-ratio"}


def add_si_gain_options(p: argparse.ArgumentParser) -> None:
    """``--mass``, ``--stiffness``, ``--damping`` | ``--damping-ratio``: the admittance gains in SI
    units, 6 values translation first (the configuration's ``[admittance.si]``, docs/GAINS.md)."""
    si = dict(type=float, nargs=6, default=None, metavar=("X", "Y", "Z", "RX", "RY", "RZ"))
    p.add_argument("--mass", **si, help="admittance mass per axis, SI, translation first [kg x3, kg m^2 x3] "
                   "(instead of --set admittance.M_d; M_d = 4 x mass, docs/GAINS.md; default the paper's 0.375)")
    p.add_argument("--stiffness", **si, help="admittance stiffness per axis, SI, translation first [N/m x3, N m/rad x3] "
                   "(K_d = 4 x stiffness; default the paper's 25)")
    damping = p.add_mutually_exclusive_group()
    damping.add_argument("--damping", **si, help="admittance damping per axis, SI, translation first "
                         "[N s/m x3, N m s/rad x3] (B_d = 4 x damping; default the paper's 75)")
    damping.add_argument("--damping-ratio", **si, help="damping ratio zeta per axis, translation first: "
                         "damping = 2 zeta sqrt(stiffness mass)")


def si_gain_overrides(args: argparse.Namespace) -> dict[str, list[float]]:
    """``--mass``, ``--stiffness``, ``--damping`` | ``--damping-ratio`` (SI, translation first) as
    ``admittance.si.*`` overrides, checked here so that an error names the option."""
    given = {key: getattr(args, key, None) for key in SI_OPTIONS}
    given = {key: value for key, value in given.items() if value is not None}
    if given:
        from ..gains import AdmittanceGains

        AdmittanceGains.from_si(**{k: given.get(k) for k in ("mass", "damping", "stiffness")},
                                damping_ratio=given.get("damping_ratio"), names=SI_OPTIONS)
    return {f"admittance.si.{key}": list(value) for key, value in given.items()}


def robot_overrides(args: argparse.Namespace) -> dict:
    """The configuration keys of ``--robot`` / ``--effector`` (none when not given)."""
    out: dict = {}
    if getattr(args, "robot", None) is not None:
        out["robot"] = args.robot
    if getattr(args, "effector", None) is not None:
        out["robot_effector"] = args.effector
    return out


def _add_config_options(p: argparse.ArgumentParser, *, trials: bool, duration: str | None) -> None:
    add_robot_options(p)
    add_si_gain_options(p)
    p.add_argument("--config", metavar="FILE", help="TOML configuration (defaults: the paper's values; "
                   "dqadmittance config --write FILE writes every key with its meaning)")
    p.add_argument("--quick", action="store_true", help="a few short trials (CI / smoke test); the statistics mean nothing")
    if trials:
        p.add_argument("--trials-per-start", type=int, metavar="N", help="desired configurations per q0 (paper: 10, i.e. 30 pairs)")
    if duration:
        p.add_argument("--duration", type=float, metavar="T", help=duration)
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override one configuration key, e.g. --set campaign.sigma=0.3 (repeatable; wins over everything)",
    )
    p.add_argument("--pdf", action="store_true", help="figures also as PDF beside the PNG (output.pdf = true)")
    p.add_argument("--full-logs", action="store_true",
                   help="store every trial log in full: float64, every step (output.logs = 'full'; default: compact logs)")


def _add_run_options(p: argparse.ArgumentParser, default_out: str) -> None:
    from .distributed import DEFAULT_CONNECT_TIMEOUT, MAX_CONNECT_TIMEOUT  # (Dask is imported only to connect)

    p.add_argument(
        "--out", metavar="DIR",
        help=f"results directory (default {default_out}; with --quick results/quick/...); an existing one is resumed",
    )
    p.set_defaults(default_out=default_out)
    p.add_argument("--jobs", "-j", type=_jobs, metavar="J", help=f"parallel trials, 1 to {MAX_JOBS} (default: every usable core; 1 = in this process)")
    p.add_argument(
        "--cluster", metavar="ADDRESS",
        help="run the trials on a Dask cluster: SCHEME://HOST:PORT with SCHEME tcp, tls, ws or wss, e.g. "
        "tcp://HOST:8786 (--out must be on a filesystem every worker mounts under the same path; see docs/DISTRIBUTED.md)",
    )
    p.add_argument(
        "--cluster-timeout", type=_cluster_timeout, metavar="S",
        help=f"with --cluster: seconds to reach the scheduler before giving up (default {DEFAULT_CONNECT_TIMEOUT:g}, at most {MAX_CONNECT_TIMEOUT:g})",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help=argparse.SUPPRESS)  # simulate's older name
    p.add_argument("--force", action="store_true", help="write into an --out folder that holds other files (not results)")


def _out(args: argparse.Namespace) -> Path:
    """The results folder, created (parents too) and checked writable: a file, a path below a
    file or an unwritable place is refused here, before any work."""
    from ..outputs import output_dir

    if args.out:
        out, option = Path(args.out), "--out"
    elif not args.quick:
        out, option = Path(args.default_out), "the default results folder"
    else:
        parts = Path(args.default_out).parts  # results → results/quick, results/wrench → results/quick/wrench
        out, option = Path(parts[0], "quick", *parts[1:]), "the default results folder"
    if out.is_dir() and not getattr(args, "force", False) and not _holds_results(out) and any(out.iterdir()):
        raise ConfigError(
            f"{option} {str(out)!r} is a folder with other files and no dqadmittance results (manifest.json); "
            "pass --force to write there anyway, or choose a new or empty folder"
        )
    return output_dir(out, option)


def _holds_results(path: Path) -> bool:
    """True if ``path`` is a results store or a reproduction folder (a manifest.json we wrote)."""
    return any((p / "manifest.json").is_file() for p in (path, path / "wrench", path / "campaign"))


def _config_from_args(args: argparse.Namespace, duration_key: str | None):
    from .config import load_config, parse_assignment

    overrides: dict = robot_overrides(args)
    if getattr(args, "trials_per_start", None) is not None:
        overrides["campaign.trials_per_start"] = args.trials_per_start
    if duration_key and getattr(args, "duration", None) is not None:
        overrides[duration_key] = args.duration
    if getattr(args, "pdf", False):
        overrides["output.pdf"] = True
    if getattr(args, "full_logs", False):
        overrides["output.logs"] = "full"
    for text in args.set:
        key, value = parse_assignment(text)
        overrides[key] = value
    overrides.update(si_gain_overrides(args))
    return load_config(args.config, overrides, quick=args.quick)


@contextlib.contextmanager
def _resume_hint(out: Path):
    """On Ctrl-C, say that the finished trials are kept and how to resume."""
    try:
        yield
    except KeyboardInterrupt:
        print(
            f"interrupted: every finished trial is stored in {out}; run the same command again to resume",
            file=sys.stderr,
        )
        raise


def _print_summary(name: str, summary) -> None:
    print(f"{name}: {summary.line()}")
    for err in summary.errors[:5]:
        print(f"  FAILED {err['id']}: {err['reason']}")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .pipeline import reproduce

    executor = _executor(args) if args.cluster is not None or args.cluster_timeout is not None else None
    cfg = _config_from_args(args, "campaign.duration")
    out = _out(args)
    print(f"reproducing Section 5 into {out.resolve()} "
          f"({len(cfg.wrench.controllers)} wrench trials, "
          f"{len(cfg.campaign.q0) * cfg.campaign.trials_per_start * len(cfg.campaign.controllers)} campaign trials)")
    with _resume_hint(out):
        result = reproduce(cfg, out, jobs=args.jobs, executor=executor, progress=not args.no_progress)
    for name, summary in result.summaries.items():
        _print_summary(name, summary)
    print(f"done in {result.wall_s:.1f} s")
    print(f"report: {result.report.resolve()}")
    if not result.complete:
        print("some trials failed: run the same command again to retry them", file=sys.stderr)
        return 1
    return 0


def _cmd_experiment(args: argparse.Namespace, which: str) -> int:
    from .campaign import run_campaign
    from .pipeline import check_plant_for_wrench
    from .wrench import run_wrench

    executor = _executor(args)
    cfg = _config_from_args(args, f"{which}.duration")
    out = _out(args)
    with _resume_hint(out):
        if which == "wrench":
            check_plant_for_wrench(cfg)
            store, summary = run_wrench(cfg, out, executor=executor, progress=not args.no_progress)
        else:
            store, summary = run_campaign(cfg, out, executor=executor, progress=not args.no_progress)
    _print_summary(which, summary)
    print(f"results: {store.root.resolve()}  (analyse with: dqadmittance report {store.root})")
    return 0 if summary.complete else 1


def _cmd_contact(args: argparse.Namespace) -> int:
    from ..analysis.contact import write_contact_report
    from .contact import check_plant_for_contact, run_contact

    executor = _executor(args)
    cfg = _config_from_args(args, "contact.duration")
    check_plant_for_contact(cfg)
    out = _out(args)
    with _resume_hint(out):
        store, summary = run_contact(cfg, out, executor=executor, progress=not args.no_progress)
    _print_summary("contact", summary)
    from ..outputs import mark_report_dir

    report = write_contact_report(store.root, store.root / "report")
    mark_report_dir(store.root / "report")
    print(f"results: {store.root.resolve()}")
    print(f"report: {report.resolve()}")
    return 0 if summary.complete else 1


def _is_contact_store(path: Path) -> bool:
    import json

    try:
        return json.loads((path / "manifest.json").read_text()).get("experiment") == "contact"
    except (OSError, ValueError, AttributeError):
        return False


def _cmd_report(args: argparse.Namespace) -> int:
    from .pipeline import REPORT_DIR, analyse

    from ..outputs import check_report_dir, mark_report_dir

    results = Path(args.dir)
    if not results.exists():
        raise ConfigError(f"results directory {str(results)!r} does not exist")
    if not results.is_dir():
        raise ConfigError(f"results directory {str(results)!r} is a file; allowed: a reproduce/wrench/campaign --out folder")
    # a report folder we wrote (marker) or the default DIR/report of a results folder may be
    # refreshed; any other folder with files only with --force (user files are not replaced)
    from ..analysis.trial_report import trial_logs_in, write_trial_report

    single = not _holds_results(results) and bool(trial_logs_in(results))  # a `simulate --out` folder
    target = Path(args.out) if args.out else results / REPORT_DIR
    target = check_report_dir(target, args.force, ours=not args.out)
    if _is_contact_store(results):  # the contact experiment has its own report page
        from ..analysis.contact import write_contact_report

        from ..analysis.figures import figure_formats

        with figure_formats(bool(args.pdf)):
            path = write_contact_report(results, target)
        mark_report_dir(target)
        print(f"report: {path.resolve()}")
        return 0
    try:
        path = write_trial_report(results, target) if single else analyse(results, target, pdf=True if args.pdf else None)
    except ConfigError as err:
        if single or _holds_results(results):
            raise
        raise ConfigError(f"{err}; or a simulate --out folder (trial-*.npz) for a single-trial report") from None
    mark_report_dir(target)
    print(f"report: {path.resolve()}")
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    cfg = _config_from_args(args, None)
    text = cfg.to_toml()
    if args.write:
        from ..outputs import output_file
        from .store import atomic_write_text

        output_file(args.write, "--write", args.force)  # an existing (maybe hand-edited) file only with --force
        atomic_write_text(args.write, text)
        print(f"configuration written to {args.write}")
    else:
        sys.stdout.write(text)
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .config import parse_assignment
    from .study import Study, describe, grid_definition, load_study_file, open_study, run_study, shipped_study_path, study_points

    sources = [bool(args.config), bool(args.study), bool(args.grid)]
    if sum(sources) != 1:
        raise ConfigError("sweep: give exactly one of --config STUDY.toml, --study NAME or --grid KEY=V1,V2,...")
    if args.one_at_a_time and not args.grid:
        raise ConfigError("sweep: --one-at-a-time applies to --grid (a study file sets [study] shape)")
    overrides = {**robot_overrides(args), **dict(parse_assignment(text) for text in args.set), **si_gain_overrides(args)}
    if args.grid:
        defn = grid_definition(args.grid, one_at_a_time=args.one_at_a_time, base_overrides=overrides, full=args.full)
    else:
        path = args.config or shipped_study_path(args.study)
        defn = load_study_file(path, full=args.full, base_overrides=overrides)
    out = Path(args.out) if args.out else Path(DEFAULT_OUT, "study", defn.name + ("-full" if args.full else ""))
    if args.dry_run:  # nothing written
        study = Study(definition=defn, points=study_points(defn), out=out)
        print(describe(study))
        for note in study.notes():
            print(f"note: {note}")
        return 0
    executor = _executor(args)  # a bad --cluster address or an unreachable scheduler: refused before the folder is touched
    study = open_study(defn, out)
    print(describe(study))
    for note in study.notes():
        print(f"note: {note}")
    with _resume_hint(out):
        result = run_study(study, executor=executor, progress=not args.no_progress)
    for p in study.points:
        s = result.summaries[p.id]
        if s.errors or s.diverged or not s.complete:
            _print_summary(f"  {p.id}", s)
    print(f"study: {sum(s.finished for s in result.summaries.values())}/{study.total_trials()} trials finished, "
          f"{result.ran()} run now in {result.wall_s:.1f} s")
    if not args.no_report:
        from .study import write_study_report

        path = write_study_report(study)
        print(f"study report: {path.resolve()}")
    if not result.complete:
        print("some trials failed: run the same command again to retry them", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    """Add ``reproduce``, ``wrench``, ``campaign``, ``report``, ``config`` and ``sweep`` to ``subparsers``."""
    p = subparsers.add_parser(
        "reproduce",
        help="run every experiment of Section 5 (wrench + 30-pair campaign), the statistics, figures and the report",
        description="Runs the wrench experiment and the free-motion campaign (resuming an interrupted run in the "
        "same --out), then Tables 1-4, Figs. 5-10 and an HTML report; prints where the report is.",
        epilog="examples: dqadmittance reproduce --quick   |   dqadmittance reproduce --out results -j 4   |   "
        "dqadmittance reproduce --config my.toml --set campaign.sigma=0.3",
    )
    _add_config_options(p, trials=True, duration="campaign trial length T [s] (paper: 75)")
    _add_run_options(p, DEFAULT_OUT)
    p.set_defaults(func=_cmd_reproduce)

    p = subparsers.add_parser("wrench", help="run the experiment with an external wrench (Section 5.2)")
    _add_config_options(p, trials=False, duration="trial length [s] (default 50; the payload goes at 35 s)")
    _add_run_options(p, f"{DEFAULT_OUT}/wrench")
    p.set_defaults(func=lambda a: _cmd_experiment(a, "wrench"))

    p = subparsers.add_parser("campaign", help="run the free-motion campaign (Section 5.3), resumable")
    _add_config_options(p, trials=True, duration="trial length T [s] (paper: 75)")
    _add_run_options(p, f"{DEFAULT_OUT}/campaign")
    p.set_defaults(func=lambda a: _cmd_experiment(a, "campaign"))

    p = subparsers.add_parser(
        "contact", help="run the contact experiment (not in the paper): the effector presses against a stiff surface",
        description="For each inner loop and each surface stiffness (contact.stiffnesses), the tool starts in front "
        "of a fixed surface and x_d lies contact.depth beyond it; the admittance sets the steady force "
        "(depth / (1/K_t + 1/K), K_t = K_d/4). Resumable in the same --out; writes metrics.csv and a report.",
        epilog="examples: dqadmittance contact --quick   |   dqadmittance contact --set contact.stiffnesses=[1e3,1e5] -j 3",
    )
    _add_config_options(p, trials=False, duration="trial length [s] (default 10)")
    _add_run_options(p, f"{DEFAULT_OUT}/contact")
    p.set_defaults(func=_cmd_contact)

    p = subparsers.add_parser("report", help="tables, figures and the HTML report from a results directory (or a simulate output)")
    p.add_argument("dir", metavar="DIR", help="a reproduce --out directory, one wrench/campaign results directory, "
                   "or a simulate --out directory (a single-trial report: its figures and meta data)")
    p.add_argument("--out", metavar="DIR", help="where to write the report (default DIR/report); a folder with "
                   "files that an earlier report did not write needs --force")
    p.add_argument("--force", action="store_true", help="write into an --out folder that holds other files (same-named ones are replaced)")
    p.add_argument("--pdf", action="store_true", help="figures also as PDF beside the PNG (default: as the run's output.pdf)")
    p.set_defaults(func=_cmd_report)

    p = subparsers.add_parser("config", help="print the resolved experiment configuration as TOML")
    _add_config_options(p, trials=True, duration=None)
    p.add_argument("--write", metavar="FILE", help="write it to FILE instead of printing it (an existing FILE needs --force)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --write FILE")
    p.set_defaults(func=_cmd_config)

    p = subparsers.add_parser(
        "sweep",
        help="a robustness study: campaigns at many configuration points (common random numbers), study report",
        description="Runs a campaign at every point of a study (a one-at-a-time sweep around a base or a grid over "
        "configuration keys; every point uses the same pairs and noise seeds unless it changes the draws), resumable "
        "in the same --out, then the study report (per claim of the paper: effect and CI against each parameter).",
    )
    p.add_argument("--config", metavar="FILE", help="study TOML file (see dqadmittance.experiments.study)")
    p.add_argument("--study", metavar="NAME", help="a study shipped with the package (robustness, dls, friction_link; docs/STUDIES.md)")
    add_robot_options(p)
    add_si_gain_options(p)
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="sweep KEY over the values (repeatable: the Cartesian product; KEY1+KEY2=... sets keys together)")
    p.add_argument("--one-at-a-time", action="store_true", help="with --grid: vary one parameter at a time around the base")
    p.add_argument("--full", action="store_true", help="the paper-sized study: every pair (30) per point, 75 s trials (a cluster's work: --cluster)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one configuration key of every point (the study's base), e.g. --set campaign.duration=10")
    p.add_argument("--dry-run", action="store_true", help="print the points and the estimated cost; run nothing")
    p.add_argument("--no-report", action="store_true", help="run the trials only")
    p.add_argument("--out", metavar="DIR", help=f"study directory (default {DEFAULT_OUT}/study/NAME); an existing one is resumed")
    p.add_argument("--jobs", "-j", type=int, metavar="J", help="parallel trials (default: every usable core; 1 = in this process)")
    from .distributed import DEFAULT_CONNECT_TIMEOUT, MAX_CONNECT_TIMEOUT

    p.add_argument("--cluster", metavar="ADDRESS",
                   help="run the trials on a Dask cluster: SCHEME://HOST:PORT, e.g. tcp://HOST:8786 (--out on a filesystem "
                   "every worker mounts under the same path; docs/DISTRIBUTED.md)")
    p.add_argument("--cluster-timeout", type=_cluster_timeout, metavar="S",
                   help=f"with --cluster: seconds to reach the scheduler (default {DEFAULT_CONNECT_TIMEOUT:g}, at most {MAX_CONNECT_TIMEOUT:g})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)


__all__ = ["register"]
