"""Plot a saved trial log: d(t), ‖u‖(t), the measured wrench and cond(M), as one PNG.

``TrialLog.load`` reads the ``.npz`` that ``run_trial(...).save``, ``dqadmittance simulate`` or a
campaign (``<results>/trials/<id>.npz``) wrote; the fields are those of ``docs/INTERFACES.md``:
``t`` [s], ``d`` = ‖vec8(x − x_c)‖ [–], ``tau_cmd`` (u, the commanded torque) [N m],
``wrench_eff`` ([f; m] in the sensor frame) [N, N m], ``diag_cond_M`` (cond of the controller
model's M) and, for TAC, ``diag_cond_MD`` (cond(M + D̄), the conditioned matrix).

    python examples/plot_log.py LOG.npz [--png OUT.png]
    python examples/plot_log.py            # no log given: runs a 2 s TAC trial with the payload first
    python examples/plot_log.py --quick    # the same with a 1 s trial (CI)

Without a log the trial's log is saved as ``results/examples/plot_log/trial-tac.npz`` (below the
current folder) and plotted beside it.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dqadmittance.sim.trial import TrialLog  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("log", nargs="?", help="a TrialLog .npz (default: run a short TAC trial and save it)")
parser.add_argument("--png", help="output picture (default: the log's name with .png)")
parser.add_argument("--quick", action="store_true",
                    help="no LOG: run a 1 s TAC trial (instead of 2 s), save it and plot it (CI)")
args = parser.parse_args()
if args.quick and args.log is not None:
    parser.error("--quick runs its own short trial: give a LOG or --quick, not both")

if args.log is None:
    from dqadmittance.sim.testbed import Payload
    from dqadmittance.sim.trial import TrialSpec, run_trial

    duration = 1.0 if args.quick else 2.0  # s; the payload is taken off at 70 %
    spec = TrialSpec(controller="tac", duration=duration, payload=Payload(mass=0.44, t_on=0.0, t_off=0.7 * duration))
    args.log = str(run_trial(spec).save(Path("results/examples/plot_log/trial-tac.npz")))
    print(f"ran a {duration:g} s TAC trial with the 0.44 kg payload -> {args.log}")

log = TrialLog.load(args.log)
png = Path(args.png) if args.png else Path(args.log).with_suffix(".png")
t = log.t
u_norm = np.linalg.norm(log.tau_cmd, axis=1)

fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
axes[0].semilogy(t, log.d)
axes[0].set_ylim(bottom=max(log.d.max() * 1e-6, np.min(log.d[log.d > 0], initial=log.d.max())))  # d(0) ~ 1e-16
axes[0].set_ylabel("d(t) = ‖vec8(x − x_c)‖ [–]")
axes[1].plot(t, u_norm)
axes[1].set_ylabel("‖u(t)‖ [N m]")
for i, label in enumerate(("f_x", "f_y", "f_z")):
    axes[2].plot(t, log.wrench_eff[:, i], label=f"{label} [N]")
for i, label in enumerate(("m_x", "m_y", "m_z")):
    axes[2].plot(t, log.wrench_eff[:, 3 + i], ls="--", label=f"{label} [N m]")
axes[2].set_ylabel("wrench (sensor frame)")
axes[2].legend(ncol=2, fontsize="small")
axes[3].semilogy(t, log.diag_cond_M, label="cond(M)")
if "diag_cond_MD" in log.fields:
    axes[3].semilogy(t, log.diag_cond_MD, ls="--", label="cond(M + D̄) (TAC)")
axes[3].set_ylabel("condition number [–]")
axes[3].legend(fontsize="small")
axes[3].set_xlabel("time [s]")
for ax in axes:
    ax.grid(True, which="both", alpha=0.3)
fig.suptitle(f"{log.meta.get('controller')} — {log.meta.get('status')}, {len(log)} steps")
fig.tight_layout()
png.parent.mkdir(parents=True, exist_ok=True)
fig.savefig(png, dpi=100)
plt.close(fig)

print(f"{log.meta.get('controller')} ({log.meta.get('status')}), {len(log)} steps, t = {t[0]:g} .. {t[-1]:g} s")
print(f"d: final {log.d[-1]:.4e} max {log.d.max():.4e} [-]")
print(f"|u|: max {u_norm.max():.4f} N m, final {u_norm[-1]:.4f} N m")
print(f"|f|: max {np.linalg.norm(log.wrench_eff[:, :3], axis=1).max():.4f} N")
print(f"cond(M): min {log.diag_cond_M.min():.4f} max {log.diag_cond_M.max():.4f}")
if "diag_cond_MD" in log.fields:
    print(f"cond(M + D): min {log.diag_cond_MD.min():.4f} max {log.diag_cond_MD.max():.4f}")
print(f"wrote {png}")
