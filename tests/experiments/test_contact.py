"""The contact experiment: the surface's MuJoCo mapping, the F/T reading in contact, the
metrics, the experiment (short trials), its CLI and resume."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pandas as pd
import pytest
import scipy.ndimage
import scipy.signal

from dqadmittance.analysis.contact import contact_metrics, sensor_force_range
from dqadmittance.errors import ConfigError, InvalidInputError
from dqadmittance.experiments.config import load_config
from dqadmittance.experiments.contact import (
    contact_metrics_of_log,
    contact_requests,
    contact_trial,
    predicted_force,
    surface_for,
    translational_stiffness,
)
from dqadmittance.sim.contact import SURFACE_GEOM, TIP_GEOM, Surface, surface_fragments
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.testbed import get_preset
from tests.html_checks import assert_every_table_scrolls

Q0 = (0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0)


def _slider(surface: Surface, mass: float, timestep: float = 1e-3):
    """A 1-DOF body (mass ``mass``) sliding along the surface normal (world z) onto the surface."""
    tip, box, pair = surface_fragments(surface, 0.0)
    tip = tip.replace(f'pos="0 0 {surface.tip_radius:.17g}"', 'pos="0 0 0"')
    xml = f"""<mujoco><option timestep="{timestep}" cone="elliptic" gravity="0 0 0"/><worldbody>{box}
      <body name="b" pos="0 0 {surface.tip_radius:.17g}"><joint name="z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{mass}" diaginertia="1 1 1"/>{tip}</body></worldbody>
      <contact>{pair}</contact><actuator><motor joint="z"/></actuator></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    a_hat = float(m.body_invweight0[m.body("b").id, 0])
    assert a_hat == pytest.approx(1.0 / mass)
    m.pair_solref[0] = surface.solref(a_hat)
    return m, d, a_hat


@pytest.mark.parametrize("K", [1e3, 1e4, 1e5])
@pytest.mark.parametrize("d_imp", [0.01, 0.5, 0.9])
def test_static_penetration_is_force_over_stiffness(K, d_imp):
    """The solref mapping: a known force F pressing the body gives the penetration F / K and
    MuJoCo's own contact force F, whatever the impedance d."""
    s = Surface(point=(0, 0, 0), normal=(0, 0, 1), stiffness=K, damping=50.0, impedance=d_imp)
    m, d, a_hat = _slider(s, mass=2.0)
    m.dof_damping[0] = 40.0  # settle fast (joint damping: no force at rest)
    F = 10.0
    d.ctrl[0] = -F
    mujoco.mj_step(m, d, nstep=20000)
    mujoco.mj_forward(m, d)
    assert d.ncon == 1
    f6 = np.zeros(6)
    mujoco.mj_contactForce(m, d, 0, f6)
    assert f6[0] == pytest.approx(F, rel=1e-9)
    assert -d.contact[0].dist == pytest.approx(F / K, rel=1e-6)
    # the regulariser is the documented one: R = (1 − d)/d · Â
    assert d.efc_R[0] == pytest.approx((1 - d_imp) / d_imp * a_hat, rel=1e-12)


def test_contact_damping_and_added_mass_give_the_predicted_oscillation():
    """Released at the surface under a constant push, the body oscillates about F/K with
    ω = √(K/(m + m_a)) and damping ratio ζ = B / (2√(K (m + m_a))): the damping mapping and the
    added mass m_a = d/((1 − d) Â), from the log decrement and the zero crossings."""
    K, B, m_body = 1e4, 20.0, 2.0
    s = Surface(point=(0, 0, 0), normal=(0, 0, 1), stiffness=K, damping=B, impedance=0.01)
    m, d, a_hat = _slider(s, mass=m_body, timestep=1e-4)
    d.ctrl[0] = -10.0
    pen = []
    for _ in range(6000):
        mujoco.mj_step(m, d)
        pen.append(-(d.qpos[0]))  # the body started touching: penetration = −z
    e = np.array(pen) - 10.0 / K
    m_tot = m_body + s.added_mass(a_hat)
    omega = np.sqrt(K / m_tot)
    zeta = B / (2 * np.sqrt(K * m_tot))
    up = np.flatnonzero((e[:-1] < 0) & (e[1:] >= 0))
    period = np.mean(np.diff(up)) * 1e-4
    assert period == pytest.approx(2 * np.pi / (omega * np.sqrt(1 - zeta**2)), rel=0.01)
    peaks, _ = scipy.signal.find_peaks(e)
    ratio = e[peaks[1:4]] / e[peaks[:3]]
    assert np.mean(ratio) == pytest.approx(np.exp(-2 * np.pi * zeta / np.sqrt(1 - zeta**2)), rel=0.03)


def test_collisions_only_with_a_surface():
    free = MujocoPlant("lwr4")
    assert '<flag contact="disable"/>' in free.xml and "<contact>" not in free.xml
    surface, _, _ = surface_for(Q0, get_preset("lwr4"), dict(stiffness=1e4, damping=0.0, friction=0.5, impedance=0.01,
                                                             approach=0.05, depth=0.2))
    plant = MujocoPlant("lwr4", surface=surface)
    assert '<flag contact="disable"/>' not in plant.xml and plant.xml.count("<pair ") == 1
    m = plant.model
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)  # only the explicit pair collides
    assert {m.geom(i).name for i in (m.pair_geom1[0], m.pair_geom2[0])} == {SURFACE_GEOM, TIP_GEOM}
    assert free.xml == MujocoPlant("lwr4").xml  # the free-motion testbed is unchanged by the option
    with pytest.raises(InvalidInputError):
        Surface(stiffness=-1.0)
    with pytest.raises(InvalidInputError):
        Surface(normal=(0, 0, 0))


class _Recording(MujocoPlant):
    """Records, at every measure(), the contact wrench on the tool from MuJoCo's contact list
    (an independent computation of what the F/T sensor should read) in the sensor frame."""

    def measure(self):
        meas = super().measure()
        d, m = self.data, self.model
        site = m.site("ft").id
        R, p = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
        f_tot, m_tot = np.zeros(3), np.zeros(3)
        f6 = np.zeros(6)
        tip = m.geom(TIP_GEOM).id
        for i in range(d.ncon):
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, f6)
            f_world = c.frame.reshape(3, 3).T @ f6[:3]  # on geom2
            f_tool = f_world if c.geom2 == tip else -f_world
            f_tot += f_tool
            m_tot += np.cross(c.pos - p, f_tool)
        self.recorded = getattr(self, "recorded", [])
        self.recorded.append((np.concatenate((R.T @ f_tot, R.T @ m_tot)), self.last_true_wrench.copy(), meas.wrench.copy()))
        return meas


def test_ft_sensor_reads_the_contact_force():
    """In contact the F/T sensor's wrench (tool weight removed, noise-free) equals the contact
    wrench from MuJoCo's contact list (massless tool: exactly), and its reading is that wrench
    through the sensor's 5 Hz first-order low-pass (scipy.signal.lfilter)."""
    from dqadmittance.sim.trial import TrialSpec, run_trial

    tb = get_preset("lwr4").replace(ft_force_noise=0.0, ft_torque_noise=0.0, ft_bias=(0.0,) * 6, tool_mass=0.0, tool_compensation="exact")
    contact = dict(stiffness=1e4, damping=10.0, friction=0.5, impedance=0.01, approach=0.005, depth=0.2)
    surface, x_d, _ = surface_for(Q0, tb, contact)
    plant = _Recording(tb, surface=surface)
    run_trial(TrialSpec(controller="tpid", q0=Q0, x_d=x_d, duration=1.0, testbed=tb), plant=plant)
    contact_w, true_w, read_w = (np.array(a) for a in zip(*plant.recorded))
    assert np.abs(contact_w[:, 2]).max() > 2.0  # it pressed (force along the tool axis)
    assert np.abs(true_w - contact_w).max() < 1e-8 * np.abs(contact_w).max()
    a = np.exp(-2 * np.pi * tb.ft_filter_hz * 0.005)
    filtered = scipy.signal.lfilter([1 - a], [1, -a], contact_w, axis=0, zi=a * contact_w[:1])[0]
    assert np.abs(read_w - filtered).max() < 1e-9 * np.abs(contact_w).max()


def _synthetic():
    """0 until 1 s; contact with a decaying oscillation about 5 N (two lift-offs); 5 N at the end."""
    t = np.arange(0, 6, 0.005)
    f = np.zeros_like(t)
    on = t >= 1.0
    tau = t[on] - 1.0
    f[on] = 5.0 * (1 - np.exp(-3 * tau) * np.cos(9 * tau)) * (1 + 0.8 * np.exp(-tau) * np.sin(20 * tau))
    f = np.maximum(f, 0.0)
    f[(t > 1.30) & (t < 1.34)] = 0.0  # lift-offs
    f[(t > 1.60) & (t < 1.62)] = 0.0
    return t, f


def test_metrics_match_an_independent_computation():
    t, f = _synthetic()
    band, window, thr = 0.05, 1.0, 0.01
    m = contact_metrics(t, f, band=band, steady_window=window, threshold=thr)
    on = f > thr
    first = t[on][0]
    steady = f[t >= t[-1] - window].mean()
    # bounces: off-regions (scipy.ndimage.label) after the first touch
    labels, n_off = scipy.ndimage.label(~on[np.argmax(on):])
    # settling: brute force — the earliest t_s with every later sample inside the band
    settle = next(t[i] for i in range(len(t)) if all(abs(v - steady) <= band * steady for v in f[i:]))
    assert m["first_touch"] == pytest.approx(first) and m["first_touch"] > 1.0
    assert m["peak_force"] == pytest.approx(f.max()) and m["peak_force"] > 5.5
    assert m["steady_force"] == pytest.approx(steady) and m["steady_force"] == pytest.approx(5.0, rel=1e-3)
    assert m["overshoot"] == pytest.approx((f.max() - steady) / steady)
    assert m["bounces"] == n_off >= 2
    assert m["settle_time"] == pytest.approx(settle) and m["settle_after_touch"] == pytest.approx(settle - first)
    assert m["lost_contact_at_end"] == 0.0
    # a loss of contact at the end counts as a bounce and nothing settles
    g = f.copy()
    g[t > 5.9] = 0.0
    mg = contact_metrics(t, g, band=band, steady_window=window, threshold=thr)
    assert mg["bounces"] == n_off + 1 and mg["lost_contact_at_end"] == 1.0 and np.isnan(mg["settle_time"])
    # never touching: no first touch, overshoot or settling
    none = contact_metrics(t, np.zeros_like(t))
    assert none["reached_contact"] == 0 and np.isnan(none["first_touch"]) and np.isnan(none["overshoot"])
    with pytest.raises(InvalidInputError):
        contact_metrics(t, f[:-1])
    with pytest.raises(InvalidInputError):
        contact_metrics(t, np.where(t > 2, np.nan, f))


def test_translational_stiffness_is_a_quarter_of_K_d():
    """K_t = K_d/4, checked on the admittance itself: a constant force f along z displaces x_c
    by f / K_t at rest; and the series prediction."""
    from dqrobotics import DQ, E_, translation, vec4

    from dqadmittance.admittance import Admittance

    adm = Admittance(K_d=100.0)
    x_d = DQ([1.0, 0, 0, 0]) + E_ * 0.5 * DQ([0, 0.3, 0.1, 0.5])
    adm.reset(x_d, x_d)
    f = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    for _ in range(int(60 / adm.Ts)):
        ref = adm.step(x_d, np.zeros(8), np.zeros(8), f, x_d.P())
    shift = vec4(translation(ref.x_c))[3] - vec4(translation(x_d))[3]
    assert translational_stiffness(100.0) == 25.0
    assert shift == pytest.approx(2.0 / translational_stiffness(100.0), rel=1e-4)
    assert translational_stiffness([1, 1, 1, 40, 40, 40]) == 10.0
    assert predicted_force(100.0, 1e4, 0.2) == pytest.approx(0.2 * 25 * 1e4 / (25 + 1e4))


def test_contact_config_is_validated():
    cfg = load_config()
    assert cfg.contact.stiffnesses == (1e3, 1e4, 1e5) and cfg.contact.depth == 0.2
    for key, value in (("contact.stiffnesses", []), ("contact.stiffnesses", [1e3, -1.0]), ("contact.stiffnesses", [1e3, 1e3]),
                       ("contact.damping", -1.0), ("contact.impedance", 1.0), ("contact.steady_window", 20.0),
                       ("contact.controllers", ["pid"]), ("contact.q0", [5.0] * 7)):
        with pytest.raises(ConfigError, match="contact"):
            load_config(overrides={key: value})
    reqs = contact_requests(cfg)
    assert [r.id for r in reqs[:3]] == ["contact-tidfl-k1000", "contact-tpid-k1000", "contact-tac-k1000"]
    assert len({r.seed for r in reqs[:3]}) == 1 and reqs[0].seed != reqs[3].seed  # common random numbers per stiffness


def _quick(tmp_path, *extra):
    from dqadmittance.cli import main

    return main(["contact", "--quick", "--set", "contact.stiffnesses=[1e4]", "--set", "contact.approach=0.01",
                 "--set", "contact.duration=1.5", "--out", str(tmp_path / "c"), "-j", "1", "--no-progress", *extra])


def test_cli_quick_run_every_controller_touches_and_resume_skips(tmp_path, capsys):
    import pandas as pd

    from dqadmittance.sim.trial import TrialLog

    assert _quick(tmp_path) == 0
    out = capsys.readouterr().out
    assert "contact: 3/3 trials finished" in out
    root = tmp_path / "c"
    df = pd.read_csv(root / "metrics.csv")
    assert sorted(df["controller"]) == ["tac", "tidfl", "tpid"] and (df["status"] == "ok").all()
    assert (df["reached_contact"] == 1).all() and (df["peak_force"] > 1.0).all()
    for _, row in df.iterrows():
        log = TrialLog.load(root / "trials" / f"{row['id']}.npz")
        c = log.meta["contact"]
        assert c["K_trans"] == 25.0 and c["predicted_force"] == pytest.approx(0.2 / (1 / 25 + 1 / 1e4))
        # the stored metrics are those of the logged force
        again = contact_metrics(log.t, log.contact_force, band=0.05, steady_window=0.5, threshold=0.01)
        for key in ("peak_force", "steady_force", "bounces", "first_touch"):
            assert row[key] == pytest.approx(again[key])
        # in contact at the end: force / penetration is the surface's stiffness (the mapping, in the arm)
        assert log.contact_force[-1] / log.penetration[-1] == pytest.approx(1e4, rel=0.02)
    report = (root / "report" / "report.html").read_text()
    assert "Contact experiment" in report and "data:image/png;base64" in report
    assert_every_table_scrolls(report)  # the per-trial table scrolls sideways on a narrow page
    # the peak plot marks the sensor's range: the trials' testbed's Fz range (ATI Mini45: 290 N)
    logs = {(row["stiffness"], row["controller"]): TrialLog.load(root / "trials" / f"{row['id']}.npz") for _, row in df.iterrows()}
    assert sensor_force_range(logs) == 290.0
    for stem in ("contact_force", "contact_peak"):
        assert (root / "report" / "figures" / f"{stem}.png").is_file()
    assert (root / "report" / "contact.csv").read_text().startswith("controller,stiffness [N/m],status")
    # resume: nothing is rerun
    assert _quick(tmp_path) == 0
    assert "3 from earlier runs, 0 run now" in capsys.readouterr().out
    # `dqadmittance report DIR` on a contact directory writes the contact page
    from dqadmittance.cli import main

    assert main(["report", str(root), "--out", str(tmp_path / "rep")]) == 0
    assert "Contact experiment" in (tmp_path / "rep" / "report.html").read_text()
    # another configuration in the same directory is refused
    with pytest.raises(ConfigError):
        from dqadmittance.experiments.contact import run_contact

        run_contact(load_config(overrides={"contact.stiffnesses": [1e3]}, quick=True), root, progress=False)


def test_a_diverging_contact_trial_is_a_result(tmp_path):
    """A DivergenceError from the trial keeps the contact arrays on the partial log, and the
    record says diverged (failures are outcomes)."""
    from dqadmittance.errors import DivergenceError
    from dqadmittance.experiments import contact as contact_mod

    cfg = load_config(overrides={"contact.stiffnesses": [1e4], "contact.controllers": ["tac"], "contact.duration": 0.3,
                                 "contact.steady_window": 0.1, "contact.approach": 0.01})
    req = contact_requests(cfg)[0]

    def blowing_up(request):
        try:
            # an absurd integral gain: the arm is driven off within the trial
            return contact_trial(type(request)(**{**request.__dict__, "gains": {**request.gains, "K_Iq": 1e9, "K_Pq": 1e7}}))
        except DivergenceError as err:
            assert "contact_force" in err.log.arrays and len(err.log.contact_force) == len(err.log)
            raise

    from dqadmittance.experiments.executors import make_executor

    store, summary = contact_mod.run_contact(cfg, tmp_path / "d", trial_fn=blowing_up, progress=False, executor=make_executor(1))
    rec = json.loads((tmp_path / "d" / "trials" / f"{req.id}.json").read_text())
    assert rec["status"] == "diverged" and "speed" in rec["reason"] and summary.diverged == 1 and summary.finished == 1
    assert rec["metrics"]["stiffness"] == 1e4  # the partial log's metrics are computed


def test_reproduce_runs_the_contact_experiment_and_reports_it(tmp_path):
    """reproduce(contact=True) stores the contact trials in out/contact; the main report has a
    contact section (outcome per controller, the metrics table) and links its own page."""
    from dqadmittance.experiments.campaign import analysis_metrics
    from dqadmittance.experiments.executors import SerialExecutor
    from dqadmittance.experiments.pipeline import reproduce

    from .exp_fakes import FakeTrial

    cfg = load_config(quick=True, overrides={"contact.stiffnesses": [1000.0], "contact.duration": 1.0})
    result = reproduce(cfg, tmp_path / "out", executor=SerialExecutor(), trial_fn=FakeTrial(tmp_path / "calls"),
                       metrics_fn=analysis_metrics, progress=False, contact=True)
    assert result.complete and result.summaries["contact"].total == 3
    html = result.report.read_text()
    assert "Contact with a stiff surface (addition, not in the paper)" in html
    assert_every_table_scrolls(html, at_least=5)  # the contact table among the main report's
    assert_every_table_scrolls((tmp_path / "out" / "report" / "contact" / "report.html").read_text())
    assert "contact/report.html" in html and (tmp_path / "out" / "report" / "contact" / "report.html").exists()
    rows = pd.read_csv(tmp_path / "out" / "report" / "contact.csv")
    assert sorted(rows["controller"]) == ["TAC", "TIDFL", "TPID"]
    # with a custom trial function and contact left at its default, no contact experiment runs
    other = reproduce(cfg, tmp_path / "out2", executor=SerialExecutor(), trial_fn=FakeTrial(tmp_path / "calls2"),
                      metrics_fn=analysis_metrics, progress=False)
    assert "contact" not in other.summaries and not (tmp_path / "out2" / "contact").exists()


def test_contact_on_the_panda_touches_its_own_surface():
    """With robot = "panda" the surface is placed from the Panda's kinematics at its contact q0
    (the ready pose), the plant is the Panda, and the tool reaches the surface."""
    cfg = load_config(quick=True, overrides={"robot": "panda", "contact.stiffnesses": [1000.0], "contact.duration": 1.5,
                                             "contact.controllers": ["tidfl"]})
    assert cfg.contact.q0 == cfg.wrench.q0 and cfg.sim.Ts == 0.001
    (req,) = contact_requests(cfg)
    log = contact_trial(req)
    assert log.meta["status"] == "ok" and log.meta["spec"]["robot"] == "panda"
    force = np.asarray(log["contact_force"])
    assert force.max() > 1.0  # touched: the admittance presses towards x_d beyond the surface
