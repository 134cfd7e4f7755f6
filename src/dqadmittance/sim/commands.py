"""``dqadmittance simulate``: one trial on the simulated testbed, with a progress bar.

    dqadmittance simulate --controller tac --duration 10 --payload 0.44 --attach 1 --detach 6 \\
        --out DIR [--preset lwr4] [--seed N] [--plant mujoco|ideal] [--no-snapshot]

writes ``DIR/trial-<controller>-seed<N>.npz`` (the :class:`~.trial.TrialLog`) and a PNG snapshot
of the final configuration, and prints a one-line summary (final d, max d, saturated steps).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..errors import DivergenceError
    from .testbed import Payload, get_preset
    from .trial import TrialSpec, run_trial

    payload = None
    if args.payload is not None and args.payload > 0:
        payload = Payload(mass=args.payload, size=args.payload_size, t_on=args.attach, t_off=args.detach)
    testbed = get_preset(args.preset)
    spec = TrialSpec(controller=args.controller, duration=args.duration, payload=payload, testbed=testbed, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"trial-{args.controller}-seed{args.seed}"
    status = 0
    try:
        log = run_trial(spec, plant=args.plant, progress=not args.quiet)
    except DivergenceError as err:
        log = err.log
        status = 1
        print(f"dqadmittance: trial diverged at step {err.step}: {err.reason}", file=sys.stderr)
    path = log.save(out / f"{stem}.npz")
    png = None
    if not args.no_snapshot and args.plant == "mujoco" and len(log):
        from .render import RenderError, snapshot_log

        try:
            png = snapshot_log(log, out / f"{stem}.png")
        except RenderError as err:
            print(f"dqadmittance: note: no snapshot: {err}", file=sys.stderr)
    d = log.d
    summary = (
        f"{args.controller} {log.meta['status']}: {len(log)} steps ({len(log) * spec.Ts:g} s), "
        f"final d {d[-1]:.4g}, max d {d.max():.4g}, saturated steps {log.meta['saturated_steps']} "
        f"-> {path}" + (f", {png}" if png else "")
    )
    print(summary)
    return status


def register(subparsers) -> None:
    """Add ``simulate`` to the CLI."""
    from .testbed import PRESETS
    from .trial import CONTROLLER_NAMES, PLANTS

    p = subparsers.add_parser("simulate", help="run one trial on the simulated LWR4+ testbed")
    p.add_argument("--controller", choices=CONTROLLER_NAMES, default="tac", help="inner loop (default tac)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument("--payload", type=float, default=None, metavar="KG", help="payload mass [kg] (paper 0.44; default none)")
    p.add_argument("--payload-size", type=float, default=0.06, metavar="M", help="payload cube edge [m] (default 0.06)")
    p.add_argument("--attach", type=float, default=1.0, metavar="S", help="payload attach time [s] (default 1)")
    p.add_argument("--detach", type=float, default=None, metavar="S", help="payload detach time [s] (default never)")
    p.add_argument("--preset", choices=sorted(PRESETS), default="lwr4", help="testbed preset (default lwr4)")
    p.add_argument("--plant", choices=PLANTS, default="mujoco", help="plant (default mujoco)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (log .npz + snapshot .png)")
    p.add_argument("--no-snapshot", action="store_true", help="skip the PNG snapshot")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)


__all__ = ["register"]
