"""The example scripts and the notebook tutorial run and print what they promise (short horizons).

Every example is run as ``python examples/X.py`` (its CI option) and its printed numbers are
checked against the logs it saved or against an independent computation in the test.
"""

import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dqadmittance.sim.testbed import Payload
from dqadmittance.sim.trial import Q_PAPER, TrialLog, TrialSpec, run_trial

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
NAMES = ("tidfl", "tpid", "tac")
G = 9.81  # m/s^2, the testbed's gravity
NUM = r"([-+0-9.e]+)"


def _env(**changes) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.setdefault("MUJOCO_GL", "osmesa")
    env.setdefault("MPLBACKEND", "Agg")
    for key, value in changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


def _run(script: str, *argv: str, cwd=None, env=None) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *argv],
        capture_output=True, text=True, timeout=300, cwd=cwd, env=env or _env(),
    )
    assert done.returncode == 0, f"{script} exited {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done.stdout


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternion rows [w x y z]."""
    w1, v1 = a[:, :1], a[:, 1:]
    w2, v2 = b[:, :1], b[:, 1:]
    return np.hstack([w1 * w2 - (v1 * v2).sum(1, keepdims=True), w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def _translation(rows: np.ndarray) -> np.ndarray:
    """p = 2 D P* of unit dual quaternions (vec8 rows), by hand (not dqrobotics, which the example uses)."""
    conj = rows[:, :4] * np.array([1.0, -1.0, -1.0, -1.0])
    return 2.0 * _quat_mul(rows[:, 4:], conj)[:, 1:]


def _ideal_plant_rows(out: str) -> dict[str, tuple[float, float]]:
    rows = {}
    for name in NAMES:
        m = re.search(rf"{name}: d\(T\) = {NUM}   \|x - x_d\| = {NUM}\n", out)
        assert m, out
        rows[name] = (float(m.group(1)), float(m.group(2)))
    return rows


def test_ideal_plant_example_quick_prints_what_control_loop_computes():
    """``--quick`` (2 s): the hand-written loop's printed errors are those of dqa.ControlLoop
    stepping the same plant, admittance and gains (the loop the library ships)."""
    import dqadmittance as dqa

    out = _run("ideal_plant_closed_loop.py", "--quick")
    assert out.startswith("expected after 30 s: d(T) = |vec8(x - x_c)| < 1e-4 and |vec8(x - x_d)| < 1e-3; this run: T = 2 s\n")
    rows = _ideal_plant_rows(out)
    robot = dqa.robot("lwr4", armature=0.1)
    q0 = np.array(Q_PAPER)
    x_d = robot.fkm(q0 + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4]))
    for name in NAMES:
        plant = dqa.IdealPlant(robot, Ts=0.005)
        outer = dqa.Admittance(M_d=1.5, B_d=300.0, K_d=100.0, Ts=plant.Ts)
        inner = dqa.make_controller(name, Ts=plant.Ts, K_Pq=25.0, K_Dq=10.0, K_Iq=10.0, null_space_damping=1.0)
        loop = dqa.ControlLoop(plant, outer, inner)
        loop.reset(q0, x_d)
        for _ in range(400):
            step = loop.step()
        # printed with 3 significant digits
        assert rows[name] == pytest.approx((step.d, dqa.pose_distance(step.terms.x, x_d)), rel=5e-3), name
        assert 1e-4 < rows[name][0] < 1e-2 and 0.05 < rows[name][1] < 0.2  # 2 s: still converging


def test_ideal_plant_example_default_meets_the_bounds_it_states():
    out = _run("ideal_plant_closed_loop.py")
    assert out.startswith("expected after 30 s: d(T) = |vec8(x - x_c)| < 1e-4 and |vec8(x - x_d)| < 1e-3; this run: T = 30 s\n")
    for name, (d, e) in _ideal_plant_rows(out).items():
        assert 0 < d < 1e-4 and 0 < e < 1e-3, name


def test_mujoco_trial_example_prints_what_its_logs_hold(tmp_path):
    out = _run("mujoco_trial.py", "--quick", "--out", str(tmp_path))
    assert "payload 0.44 kg on the tool from t = 0 s to 1.4 s; trial 2 s" in out
    for name in NAMES:
        m = re.search(
            rf"{name}: status (\w+), d final {NUM} max {NUM} \[-\], displacement from x_d final {NUM} mm max {NUM} mm -> (\S+)",
            out,
        )
        assert m, out
        status, d_end, d_max, s_end, s_max, path = m.groups()
        log = TrialLog.load(path)
        assert Path(path) == tmp_path / f"trial-{name}.npz"
        assert status == log.meta["status"] == "ok"
        assert len(log) == 400 and log.meta["controller"] == name
        assert float(d_end) == pytest.approx(log.d[-1], rel=1e-3)
        assert float(d_max) == pytest.approx(log.d.max(), rel=1e-3)
        shift = 1000.0 * np.linalg.norm(_translation(log.x) - _translation(log.x_d[:1]), axis=1)
        assert float(s_end) == pytest.approx(shift[-1], abs=0.006)
        assert float(s_max) == pytest.approx(shift.max(), abs=0.006)
        # the payload's weight is what the sensor reads while it is on (well after the attach transient)
        t = log.t
        f = np.linalg.norm(log.wrench_eff[:, :3], axis=1)
        # (TPID: 4.57 N, 6 % over, the payload's inertial force as the arm sinks; the calibrated
        # sensor no longer leaves the 0.05 N x offset that cancelled 0.07 N of it)
        assert np.median(f[(t > 0.5) & (t < 1.3)]) == pytest.approx(0.44 * G, rel=0.07)
        assert np.median(f[t > 1.7]) < 0.1 * 0.44 * G  # taken off at 1.4 s


def test_plot_log_example_plots_a_saved_log(tmp_path):
    spec = TrialSpec(controller="tac", duration=1.0, payload=Payload(mass=0.44, t_on=0.0))
    log = run_trial(spec)
    path = log.save(tmp_path / "trial.npz")
    png = tmp_path / "plot" / "trial.png"
    out = _run("plot_log.py", str(path), "--png", str(png))
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", data[16:24]) == (800, 1000)  # figsize (8, 10) at 100 dpi
    assert f"wrote {png}" in out
    assert "tac (ok), 200 steps, t = 0 .. 0.995 s" in out
    u = np.linalg.norm(log.tau_cmd, axis=1)
    checks = {
        rf"d: final {NUM} max {NUM} \[-\]": (log.d[-1], log.d.max()),
        rf"\|u\|: max {NUM} N m, final {NUM} N m": (u.max(), u[-1]),
        rf"\|f\|: max {NUM} N": (np.linalg.norm(log.wrench_eff[:, :3], axis=1).max(),),
        rf"cond\(M\): min {NUM} max {NUM}": (log.diag_cond_M.min(), log.diag_cond_M.max()),
        rf"cond\(M \+ D\): min {NUM} max {NUM}": (log.diag_cond_MD.min(), log.diag_cond_MD.max()),
    }
    for pattern, expected in checks.items():
        m = re.search(pattern, out)
        assert m, (pattern, out)
        assert [float(v) for v in m.groups()] == pytest.approx(expected, rel=1e-4)
    # TAC conditions the inertia matrix: cond(M + D̄) below cond(M) after the start
    assert log.diag_cond_MD[-1] < log.diag_cond_M[-1]


def test_plot_log_example_quick_runs_a_short_trial_and_plots_it(tmp_path):
    """``--quick`` (no log): a 1 s TAC trial, saved below the current folder, plotted beside it;
    the printed numbers are those of the saved log."""
    out = _run("plot_log.py", "--quick", cwd=tmp_path)
    npz = tmp_path / "results" / "examples" / "plot_log" / "trial-tac.npz"
    png = npz.with_suffix(".png")
    assert out.startswith(f"ran a 1 s TAC trial with the 0.44 kg payload -> {npz.relative_to(tmp_path)}\n")
    assert out.endswith(f"wrote {png.relative_to(tmp_path)}\n")
    log = TrialLog.load(npz)
    assert log.meta["status"] == "ok" and log.meta["controller"] == "tac" and len(log) == 200
    assert "tac (ok), 200 steps, t = 0 .. 0.995 s" in out
    m = re.search(rf"d: final {NUM} max {NUM} \[-\]", out)
    assert m and [float(v) for v in m.groups()] == pytest.approx((log.d[-1], log.d.max()), rel=1e-4)
    m = re.search(rf"\|f\|: max {NUM} N", out)  # the payload's weight, 0.44 kg x g, read by the sensor
    assert m and float(m.group(1)) == pytest.approx(np.linalg.norm(log.wrench_eff[:, :3], axis=1).max(), rel=1e-4)
    assert float(m.group(1)) == pytest.approx(0.44 * G, rel=0.05)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", data[16:24]) == (800, 1000)


def test_plot_log_example_refuses_a_log_with_quick(tmp_path):
    done = subprocess.run([sys.executable, str(EXAMPLES / "plot_log.py"), "--quick", str(tmp_path / "x.npz")],
                          capture_output=True, text=True, timeout=120, env=_env())
    assert done.returncode == 2 and "give a LOG or --quick, not both" in done.stderr


def test_every_example_has_a_quick_form_run_here():
    """Every example but quickstart.py (the README's snippet verbatim, 10 s of simulated time
    that runs in about a second; tests/test_readme.py runs it) takes ``--quick``, and this
    module runs it with ``--quick``."""
    source = Path(__file__).read_text(encoding="utf-8")
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert "quickstart.py" in scripts and len(scripts) >= 6
    for name in scripts:
        if name == "quickstart.py":
            continue
        assert 'add_argument("--quick"' in (EXAMPLES / name).read_text(encoding="utf-8"), name
        assert f'_run("{name}", "--quick"' in source, f"{name} --quick is not run by this module"


def test_custom_controller_example_runs_its_law_in_the_loop():
    out = _run("custom_controller.py", "--quick")
    rows = {}
    for name in ("tidfl", "joint-pd-gravity"):
        m = re.search(rf"{name}: status (\w+), d final {NUM} max {NUM} mean {NUM} \[-\], max \|u\| {NUM} N m", out)
        assert m, out
        rows[name] = m.groups()
        assert rows[name][0] == "ok"
    # the TIDFL line is that trial (rerun here)
    q_d = np.array(Q_PAPER) + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4])
    log = run_trial(TrialSpec(controller="tidfl", q_d=q_d, duration=2.0, payload=Payload(mass=0.44, t_on=0.0), seed=0))
    assert float(rows["tidfl"][1]) == pytest.approx(log.d[-1], rel=1e-3)
    assert float(rows["tidfl"][3]) == pytest.approx(log.d.mean(), rel=1e-3)
    # the custom law is a different law (not TIDFL relabelled), and the docstring's claim holds
    pd_mean, tidfl_mean = float(rows["joint-pd-gravity"][3]), float(rows["tidfl"][3])
    assert abs(pd_mean - tidfl_mean) > 0.1 * tidfl_mean
    assert pd_mean < tidfl_mean


@pytest.mark.parametrize(
    "display, message",
    [
        (None, "no live view: no display: neither DISPLAY nor WAYLAND_DISPLAY is set (headless); running the 1 s trial without it"),
        (":7391", "no live view: no window can be opened on display ':7391': "),
    ],
)
def test_live_view_example_headless_says_so_and_runs_the_trial(display, message):
    out = _run("live_view.py", "--quick", env=_env(DISPLAY=display, WAYLAND_DISPLAY=None))
    assert message in out
    m = re.search(rf"tac: status ok, 200 steps, d final {NUM} max {NUM} \[-\]", out)
    assert m, out
    assert 0 < float(m.group(1)) <= float(m.group(2)) < 0.1


# --------------------------------------------------------------------------------------------
# the notebook tutorial

NOTEBOOK = ROOT / "notebooks" / "tutorial.ipynb"


def _kernel(tmp_path, monkeypatch) -> str:
    """A kernel spec in a temporary folder running this interpreter (nothing registered globally)."""
    import json

    name = "dqadmittance-tutorial-test"
    spec_dir = tmp_path / "jupyter" / "kernels" / name
    spec_dir.mkdir(parents=True)
    env = {k: v for k, v in _env().items() if k in ("PYTHONPATH", "MUJOCO_GL")}
    (spec_dir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "dqadmittance test", "language": "python", "env": env,
    }))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path / "runtime"))
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / "ipython"))
    return name


def _text(cell) -> str:
    return "".join(o.get("text", "") + o.get("data", {}).get("text/plain", "") for o in cell.get("outputs", []))


def test_committed_notebook_has_its_outputs():
    """The notebook is stored executed: every code cell has its outputs, in order, none an
    error, and they say what a fresh run says (the same checks)."""
    import nbformat

    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert len(code) >= 13 and len(nb.cells) - len(code) >= 13  # code and explanations
    for i, cell in enumerate(code, start=1):
        assert cell.outputs and cell.execution_count == i, (i, cell.source[:60])
        assert not cell.metadata.get("execution")  # no timings: a rerun changes only what it computes
    assert nb.metadata.kernelspec["name"] == "python3"  # not the temporary kernel it ran in
    _check_tutorial_outputs(code)


def test_notebook_tutorial_runs_without_errors(tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(NOTEBOOK, as_version=4)
    for cell in nb.cells:  # run from a clean slate, not on the stored outputs
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    client = NotebookClient(
        nb, kernel_name=_kernel(tmp_path, monkeypatch), timeout=120, allow_errors=False,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()  # CellExecutionError on the first cell that raises
    _check_tutorial_outputs([c for c in nb.cells if c.cell_type == "code"])


def _check_tutorial_outputs(code) -> None:
    """What the tutorial's code cells printed and drew, against the library's logs or an
    independent computation."""
    assert all(o.get("output_type") != "error" for c in code for o in c.outputs)
    text = "\n".join(_text(c) for c in code)
    # the model card
    assert "Robot model card: lwr4 (KUKA LWR4+), 7 revolute joints" in text
    # one trial per controller, each finished
    for name in NAMES:
        assert re.search(rf"{name}: status ok, 400 steps, d final {NUM}, max {NUM} \[-\]", text), text
    # the logged cond(M) is that of the controller's model (recomputed there with NumPy)
    m = re.search(rf"cond\(M\(q\(0\)\)\) = {NUM} \(logged diag_cond_M\[0\] = {NUM}\)", text)
    assert m and float(m.group(1)) == pytest.approx(float(m.group(2)), rel=1e-6)
    # the sensor reads the payload's weight
    m = re.search(rf"measured \|f\| while the payload is on: {NUM} N \(m g = 4.32 N\)", text)
    assert m and float(m.group(1)) == pytest.approx(0.44 * G, rel=0.05)
    # the three plots were drawn (error and conditioning, K_d, the push)
    assert sum("image/png" in o.get("data", {}) for c in code for o in c.outputs) == 3
    m = re.search(rf"TAC: cond\(M\) {NUM} -> cond\(M \+ D\) {NUM} at the end", text)
    assert m and float(m.group(2)) < float(m.group(1))
    # K_d: the reference's shift follows the closed-form step response, 4 m g / K_d static
    for K_d, static in ((100, 172.66), (400, 43.16)):
        m = re.search(rf"K_d = +{K_d}: shift of x_c at 3 s +{NUM} mm, closed form +{NUM} mm, static 4 m g / K_d = +{NUM} mm", text)
        assert m, text
        shift, closed, printed_static = map(float, m.groups())
        assert printed_static == pytest.approx(static, abs=0.01)
        assert shift == pytest.approx(closed, rel=0.03)
    # the campaign directory
    assert "9 trials: 9 ok, 0 diverged, 0 errors" in text
    assert "files: .lock, config.toml, manifest.json, metrics.csv, metrics.parquet, pairs.csv, trials" in text
    assert "full rate: False" in text  # the store keeps a decimated log (the default [output])
    m = re.search(rf"record max_d {NUM} >= max d of the stored rows {NUM}", text)
    # the stored rows are a subset of the full-rate ones, rounded to float32
    assert m and float(m.group(2)) <= float(m.group(1)) * (1 + 2**-23)
    assert float(m.group(2)) == pytest.approx(float(m.group(1)), rel=1e-3)
    _check_loop_section(text)
    _check_si_push_urdf_sections(text)


def _check_loop_section(text: str) -> None:
    """ControlLoop on the ideal plant: with no wrench the admittance's state y = vec6 log(x_c* x_d)
    is the closed-form free response y(0) (s2 e^(s1 t) - s1 e^(s2 t)) / (s2 - s1) (computed here,
    y(0) from dqrobotics' log of the model's poses); the arm tracks x_c and nears x_d."""
    from dqrobotics import log as dq_log
    from dqrobotics import vec6

    import dqadmittance as dqa

    rows = re.findall(rf"t = {NUM} s: \|y\| = {NUM}, closed form {NUM} \(largest difference {NUM}\); d = {NUM}, "
                      rf"\|x - x_d\| = {NUM}, \|tau\| = {NUM} N m", text)
    assert [float(r[0]) for r in rows] == [0.0, 0.5, 1.0, 1.5, 1.995], text
    robot = dqa.lwr4(armature=0.1)
    q0 = np.array(Q_PAPER)
    x_0, x_d = robot.fkm(q0), robot.fkm(q0 + 0.2)
    y0 = np.linalg.norm(vec6(dq_log(x_0.conj() * x_d)))
    s1, s2 = np.roots([1.5, 300.0, 100.0])
    distance = []
    for t, y, closed, diff, d, dist, _tau in ((float(v) for v in r) for r in rows):
        h = (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)
        assert y == pytest.approx(y0 * h, abs=1e-6) and closed == pytest.approx(y0 * h, abs=1e-6), t  # printed to 1e-6
        assert diff < 1e-12 and d < 1e-2, t
        distance.append(dist)
    assert distance[0] == pytest.approx(dqa.pose_distance(x_0, x_d), abs=1e-4)
    assert distance == sorted(distance, reverse=True) and distance[-1] < 0.6 * distance[0]


def _check_si_push_urdf_sections(text: str) -> None:
    """SI gains: the DQ-log diagonals are 4 x the SI values (rotation first) and the SI table
    states them back with zeta and omega0 (computed here); a push: x_c yields by f / k, on the
    ideal plant exactly along the closed form, on MuJoCo within the F/T sensor's bias and noise
    of it and, in transit, of the response to the sensor's filtered push (scipy); the URDF arm
    equals the built-in model and yields the same."""
    import scipy.signal

    from dqadmittance.sim.testbed import get_preset

    k_t, m_t, k_r, m_r = 200.0, 2.0, 20.0, 0.2  # the notebook's soft gains (SI), zeta = 1
    b_t, b_r = 2 * np.sqrt(k_t * m_t), 2 * np.sqrt(k_r * m_r)
    want = {"M_d": [m_r] * 3 + [m_t] * 3, "B_d": [b_r] * 3 + [b_t] * 3, "K_d": [k_r] * 3 + [k_t] * 3}
    for name, si in want.items():
        m = re.search(rf"{name} diagonal \(DQ-log, \[rotation; translation\]\): \[([^\]]*)\]", text)
        assert m, text
        assert np.array(m.group(1).split(), dtype=float) == pytest.approx(4 * np.array(si), abs=1e-6), name
    for axis, (mass, damp, stiff, unit) in {"z": (m_t, b_t, k_t, ("kg", "N s/m", "N/m")),
                                            "rz": (m_r, b_r, k_r, ("kg m\\^2", "N m s/rad", "N m/rad"))}.items():
        row = rf"\n{axis} +{mass:g} {unit[0]} +{damp:g} {unit[1]} +{stiff:g} {unit[2]} +1 +{np.sqrt(stiff / mass):g}\n"
        assert re.search(row, text), (row, text)
    # the push: 10 N down, f / k = -50 mm
    f = -10.0
    static = 1000 * f / k_t
    got = {}
    for plant in ("ideal", "mujoco"):
        m = re.search(rf"{plant}: status ok; at 2.495 s x_c has yielded {NUM} mm \(f/k = {NUM} mm\), "
                      rf"largest \|x_c - closed form\| {NUM} mm; the arm {NUM} mm", text)
        assert m, text
        got[plant] = [float(v) for v in m.groups()]
        assert got[plant][1] == pytest.approx(static, abs=1e-3)
        assert abs(got[plant][3]) > abs(got[plant][0])  # the arm went further than x_c (printed)
    assert got["ideal"][0] == pytest.approx(static, abs=1e-3) and got["ideal"][2] < 1e-9
    lwr4 = get_preset("lwr4")
    # the MuJoCo testbed's sensor: a force bias and white noise (filtered) [N] → x_c off by up to (bias + 3 sigma) / k
    slack = 1000 * (np.linalg.norm(lwr4.ft_bias[:3]) + 3 * lwr4.ft_force_noise) / k_t  # 1.4 mm
    assert got["mujoco"][0] == pytest.approx(static, abs=slack)
    # in transit, x_c follows the response to the push through the sensor's first-order filter
    t = np.arange(0.0, 2.25, 1e-4)
    filtered = scipy.signal.lti([1.0], np.polymul([m_t, b_t, k_t], [1 / (2 * np.pi * lwr4.ft_filter_hz), 1.0]))
    _, y_filtered, _ = scipy.signal.lsim(filtered, np.full_like(t, f), t)
    w0 = np.sqrt(k_t / m_t)
    lag = 1000 * np.abs(y_filtered - f / k_t * (1 - (1 + w0 * t) * np.exp(-w0 * t))).max()  # 5.5 mm
    assert got["mujoco"][2] == pytest.approx(lag, abs=slack)
    # the URDF arm
    assert "lwr4.urdf: 7 revolute joints (joint1, joint2, joint3, joint4, joint5, joint6, joint7), effector link 'flange'" in text
    m = re.search(rf"largest difference from the built-in model over 20 random q: x_vec {NUM}, J {NUM}, M {NUM}, g {NUM}\n", text)
    assert m and max(float(v) for v in m.groups()) < 1e-12, text
    urdf = get_preset("urdf")
    assert urdf.ft_filter_hz == 0 and not any(urdf.ft_bias) and urdf.ft_force_noise == 0  # its sensor reads the push exactly
    m = re.search(rf"URDF arm: status ok, 2500 steps of 1 ms; x_c has yielded {NUM} mm \(f/k = {NUM} mm\)", text)
    assert m and float(m.group(1)) == pytest.approx(static, abs=1e-3) and float(m.group(2)) == pytest.approx(static, abs=1e-3)


def _urdf_link_masses(path: Path) -> list[float]:
    """Per revolute joint of a URDF, the mass [kg] of its child link and of every link hung on it by
    a fixed or prismatic joint (a gripper's fingers held fixed), read from the XML by hand."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    mass = {link.get("name"): float(m.get("value")) if (m := link.find("inertial/mass")) is not None else 0.0
            for link in root.findall("link")}
    joints = [(j.get("type"), j.find("parent").get("link"), j.find("child").get("link")) for j in root.findall("joint")]

    def rigid(link: str) -> float:
        return mass[link] + sum(rigid(c) for kind, p, c in joints if p == link and kind in ("fixed", "prismatic"))

    return [rigid(c) for kind, _, c in joints if kind == "revolute"]


def test_your_arm_example_quick_prints_what_the_arm_and_its_logs_give(tmp_path):
    """``examples/your_arm.py --quick`` on the FR3 with its hand: the dropped finger joints, the link
    masses read from the URDF's XML, cond(M(q0)) from Pinocchio's own model with the fingers locked,
    the gains that a trial's ``"auto"`` resolves to, the admittance's yield f/k of the SI stiffness,
    and every push/move number recomputed from the saved logs (positions p = 2 D P* by hand)."""
    import warnings

    import pinocchio as pin

    from dqadmittance.inner_gains import AUTO, resolve_auto
    from dqadmittance.sim import robot_choice

    urdf = ROOT / "tests" / "robots" / "data" / "fr3.urdf"
    out = _run("your_arm.py", "--quick", "--out", str(tmp_path))
    assert out.count("note: joints off the chain") == 1, out
    assert "1. fr3: 7 joints from the base to 'fr3_hand_tcp'; dropped (held fixed): fr3_finger_joint1, fr3_finger_joint2\n" in out
    masses = [float(v) for v in re.search(r"link masses \[kg\]: ([-+0-9. ]+) \(total", out).group(1).split()]
    assert masses == pytest.approx(_urdf_link_masses(urdf), abs=6e-4)
    assert len(masses) == 7 and masses[6] == pytest.approx(0.6271 + 0.6544 + 2 * 0.0291, abs=1e-3)  # link 7 + hand + fingers
    q0 = np.array([float(v) for v in re.search(r"q0 \(hold pose\) \[rad\]: ([-+0-9. ]+)\n", out).group(1).split()])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hold = np.array(robot_choice.hold_q0(str(urdf), "fr3_hand_tcp"))
    assert q0 == pytest.approx(hold, abs=6e-4)
    full = pin.buildModelFromUrdf(str(urdf))
    reduced = pin.buildReducedModel(full, [full.getJointId(f"fr3_finger_joint{i}") for i in (1, 2)], pin.neutral(full))
    M = pin.crba(reduced, reduced.createData(), hold)
    M = np.triu(M) + np.triu(M, 1).T
    m = re.search(rf"cond\(M\(q0\)\): link side {NUM}, controller's model \(armature 0.01 kg m\^2\) {NUM}\n", out)
    assert m, out
    assert float(m.group(1)) == pytest.approx(np.linalg.cond(M), rel=1e-3)
    assert float(m.group(2)) == pytest.approx(np.linalg.cond(M + 0.01 * np.eye(7)), rel=1e-3)  # 10 % of 0.1 kg m^2

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the URDF's note on the dropped fingers
        auto = resolve_auto({"K_Pq": AUTO, "K_Dq": AUTO, "K_Iq": AUTO}, controller="tac", robot=str(urdf),
                            effector="fr3_hand_tcp", Ts=0.001, q0=tuple(hold), testbed="urdf")
    K_P = [float(v) for v in re.search(r"K_Pq = ([-+0-9.e ]+)\n", out).group(1).split()]
    assert K_P == pytest.approx(auto["K_Pq"], rel=1e-3)
    assert re.search(r"checks: stable passed, sampling passed, torque passed, admittance (passed|FAILED)\n", out), out

    push = TrialLog.load(tmp_path / "trial-push.npz")
    move = TrialLog.load(tmp_path / "trial-move.npz")
    for log in (push, move):
        assert log.meta["status"] == "ok" and log.meta["controller"] == "tac" and len(log) == 2000
        assert log.meta["spec"]["controller_options"]["K_Pq"] == pytest.approx(auto["K_Pq"], rel=1e-12)
    m = re.search(rf"4\. push 10 N along x for 1 s \(ok\): x_c yields {NUM} mm \(f/k = 20.00 mm\), x yields {NUM} mm; "
                  rf"\|x - x_c\| max {NUM} mm, {NUM} mm at the push's end, {NUM} mm 0.5 s after; saturated {NUM} % -> (\S+)\n", out)
    assert m, out
    yc, yx, top, end, after, sat = (float(v) for v in m.groups()[:6])
    assert Path(m.group(7)) == tmp_path / "trial-push.npz"
    assert yc == pytest.approx(1e3 * 10.0 / 500.0, rel=0.02)  # f/k of the SI stiffness, 1 s after the step
    px, pc = 1e3 * _translation(push.x), 1e3 * _translation(push.x_c)
    k0, k1 = 500, 1499  # the push: 0.5 s to 1.5 s at 1 ms
    assert yc == pytest.approx((pc[k1 - 99:k1 + 1, 0] - pc[k0, 0]).mean(), abs=0.006)
    assert yx == pytest.approx((px[k1 - 99:k1 + 1, 0] - px[k0, 0]).mean(), abs=0.006)
    gap = np.linalg.norm(px - pc, axis=1)
    assert (top, end, after) == pytest.approx((gap.max(), gap[k1], gap[-1]), abs=0.006)
    tau_max = np.array([87.0] * 4 + [12.0] * 3)  # the FR3 URDF's <limit effort>
    assert sat == pytest.approx(100 * (np.abs(push.tau_cmd) > tau_max).any(axis=1).mean(), abs=0.06)
    m = re.search(rf"5\. min-jerk move of 0.3 rad per joint in 1 s \(ok\): \|p - p_d\| max {NUM} mm, {NUM} mm at the end; "
                  rf"saturated {NUM} % -> (\S+)\n", out)
    assert m, out
    err = 1e3 * np.linalg.norm(_translation(move.x) - _translation(move.x_d), axis=1)
    assert (float(m.group(1)), float(m.group(2))) == pytest.approx((err.max(), err[-1]), abs=0.006)
    assert float(m.group(3)) == pytest.approx(100 * (np.abs(move.tau_cmd) > tau_max).any(axis=1).mean(), abs=0.06)
    # the move's goal: every joint 0.3 rad from q0, away from its nearer limit (the URDF's <limit>)
    lo = np.array([-2.9007, -1.8361, -2.9007, -3.077, -2.8763, 0.4398, -3.0508])
    hi = np.array([2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508])
    goal = hold + np.where(hi - hold >= hold - lo, 0.3, -0.3)
    assert move.meta["spec"]["trajectory"]["goal"]["q"] == pytest.approx(goal.tolist(), abs=1e-12)
