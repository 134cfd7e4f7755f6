"""The command line, ``dqadmittance COMMAND`` (also ``python -m dqadmittance COMMAND``).

Every command has ``--help``; :func:`main` runs one and returns its exit status.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import warnings

import numpy as np

from .errors import DQAdmittanceError

MAX_SAMPLES = 1_000_000


def _cmd_model(args: argparse.Namespace) -> int:
    from .errors import InvalidInputError
    from .outputs import output_file
    from .robots import robot
    from .robots.card import (
        CONTROLLER_MODEL_ARMATURE,
        check_plot_format,
        condition_numbers,
        model_card,
        plot_condition_histogram,
    )

    if (args.name is None) == (args.robot_opt is None):
        if args.name is not None and args.name == args.robot_opt:
            pass
        else:
            raise InvalidInputError("model: give the robot once, as NAME or --robot NAME (lwr4, panda, or PATH.urdf --effector FRAME)")
    args.name = args.name or args.robot_opt
    if not 1 <= args.samples <= MAX_SAMPLES:
        raise InvalidInputError(f"--samples must be an integer from 1 to {MAX_SAMPLES}, got {args.samples}")
    if args.seed < 0:
        raise InvalidInputError(f"--seed must be an integer >= 0, got {args.seed}")
    if args.plot:
        output_file(args.plot, "--plot", args.force)  # before the work: its folder exists, no silent overwrite
        check_plot_format(args.plot)
    if args.name.lower().endswith(".urdf"):
        from .robots import from_urdf
        from .robots.card import urdf_model_card

        if not args.effector:
            raise InvalidInputError(f"{args.name!r} is a URDF: give its effector link (--effector FRAME)")
        arm = from_urdf(args.name, args.effector, armature=args.armature)
        stats = condition_numbers(arm, count=args.samples, seed=args.seed)
        print(urdf_model_card(arm, stats, args.name, args.effector))
        if args.plot:
            plot_condition_histogram(stats, args.plot, title=f"{arm.name} cond(M)")
            print(f"histogram written to {args.plot}")
        return 0
    if args.effector is not None:
        raise InvalidInputError(f"--effector is only for a URDF robot; {args.name!r} has its own flange")
    arm = robot(args.name, armature=args.armature)
    stats = condition_numbers(arm, count=args.samples, seed=args.seed)
    reference = None
    if not np.allclose(arm.armature, CONTROLLER_MODEL_ARMATURE):  # also show what the experiments' model sees
        ref_arm = robot(args.name, armature=CONTROLLER_MODEL_ARMATURE)
        reference = (CONTROLLER_MODEL_ARMATURE, condition_numbers(ref_arm, count=args.samples, seed=args.seed))
    print(model_card(arm, stats, reference))
    if args.plot:
        plot_condition_histogram(stats, args.plot)
        print(f"histogram written to {args.plot}")
    return 0


DESCRIPTION = """\
Task-space admittance control on the dual-quaternion logarithm over the inner torque loops
TIDFL, TPID and TAC (adaptive conditioning of the joint-space inertia matrix), on a simulated
KUKA LWR4+, and a one-command reproduction of the paper's experiments and statistics."""

EPILOG = """\
examples:
  dqadmittance reproduce --quick             a smoke run of every experiment (~1 min), report in results/quick/
  dqadmittance reproduce                     the full reproduction (Section 5), report in results/report/
  dqadmittance simulate --controller tac --duration 10 --out sim-out
                                             one trial on the MuJoCo testbed (hold the start pose)
  dqadmittance simulate --target-offset 0.2 0 0 0 0 0 0 --out sim-out
                                             one free-motion trial towards x_d = fkm(q0 + offset)
  dqadmittance report sim-out                the figures of that trial (sim-out/report/report.html)
  dqadmittance model lwr4 --armature 0.1     the model card, cond(M) with the experiments' armature
  dqadmittance config --write my.toml        every setting with its default and meaning
  dqadmittance reproduce --config my.toml    ... then run with it (also: wrench, campaign, simulate)

exit status: 0 done (an experiment's diverged or stopped trials are results, not errors),
1 simulate's trial diverged or stopped, or an experiment's trial raised an error (rerun to
retry it), 2 bad input, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM); per command:
docs/GUIDE.md.  Run `dqadmittance COMMAND --help` for the options of a command."""


def _version() -> str:
    from . import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dqadmittance", description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "model", help="print a robot's model card (parameters, sources, cond(M))",
        description="Print the model card of a robot: kinematic and inertial parameters with their sources, "
        "limits, and cond(M) over random configurations, link side and with the controller model's armature.",
        epilog="example: dqadmittance model lwr4 --armature 0.1 --plot cond.png",
    )
    p.add_argument("name", nargs="?", default=None, help="robot name (lwr4, panda) or a URDF file (with --effector)")
    p.add_argument("--robot", dest="robot_opt", metavar="NAME|PATH.urdf", help="the same as NAME (as on the other commands)")
    p.add_argument("--effector", metavar="FRAME", help="the effector link of a URDF robot")
    p.add_argument(
        "--armature", type=float, default=0.0,
        help="reflected rotor inertia per joint [kg m^2] of the model (default 0: link side only; "
        "the experiments' controller model uses 0.1)",
    )
    p.add_argument("--samples", type=int, default=2000, help="random configurations for cond(M) (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random configurations (integer >= 0; default 0)")
    p.add_argument("--plot", metavar="FILE", help="write a histogram of cond(M) (PNG)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    p.set_defaults(func=_cmd_model)
    _register_more(sub)
    return parser


def _register_more(sub) -> None:
    """Commands of the later layers (simulate, wrench, campaign, reproduce, report)."""
    import importlib

    for module in ("dqadmittance.sim.commands", "dqadmittance.experiments.commands"):
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:  # a real missing dependency inside the module: say so
                raise
            continue
        mod.register(sub)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread where Ctrl-C raises KeyboardInterrupt, so that both
    stop a run the same graceful way (the running trials finish and are stored)."""


EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While the block runs (in the main thread), SIGTERM raises :class:`Terminated`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


#: the warnings a command has printed: each is said once (a library that resets the warning
#: filters when it is imported, as SciPy does, would let Python repeat it)
_SHOWN: set[str] = set()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning on the command line: ``dqadmittance: warning: …`` (no file, line or source),
    once per command."""
    text = f"dqadmittance: warning: {message}"
    if text in _SHOWN:
        return
    _SHOWN.add(text)
    print(text, file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Run one command.  Exit status (docs/GUIDE.md, "Exit status"): 0 done (an experiment's
    diverged or stopped trials are results), 1 ``simulate``'s trial diverged or stopped, or an
    experiment's trial raised an error (rerun to retry it), 2 our error (bad input, a results
    directory in use or made with another configuration), 130 interrupted by Ctrl-C, 143
    stopped by SIGTERM.  SIGTERM is handled like Ctrl-C: no
    new trial starts, the running ones finish and are stored (a second signal abandons them)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "reproduce":  # draws Fig. 4 snapshots: pick offscreen GL before MuJoCo loads
        from .sim.render import use_offscreen_gl

        use_offscreen_gl()
    try:
        _SHOWN.clear()
        with sigterm_as_interrupt(), warnings.catch_warnings():
            warnings.showwarning = _show_warning  # one line per warning, as the errors
            return int(args.func(args) or 0)
    except DQAdmittanceError as err:
        print(f"dqadmittance: error: {err}", file=sys.stderr)
        return 2
    except Terminated:
        print("dqadmittance: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except OSError as err:  # last resort: the specific cases are checked where they arise
        where = f" ({err.filename})" if getattr(err, "filename", None) else ""
        print(f"dqadmittance: error: {err.strerror or err}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dqadmittance: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    np.set_printoptions(suppress=True)
    sys.exit(main())
