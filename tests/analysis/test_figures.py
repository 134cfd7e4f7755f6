"""Figures 5-10 write non-empty PNG and PDF files from small synthetic logs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from dqrobotics import DQ, exp, log, vec6, vec8

from dqadmittance.analysis import figures as F
from dqadmittance.analysis.metrics import METRIC_NAMES
from dqadmittance.errors import InvalidInputError


def _pose(theta, p) -> np.ndarray:
    """vec8 of the unit DQ exp(θ/2·(rotation) + ε p/2) from vec6(log) = [θ; t]."""
    g = np.concatenate([np.asarray(theta) / 2, np.asarray(p) / 2])
    return np.asarray(vec8(exp(DQ([0, *g[:3], 0, *g[3:]]))), dtype=float)


def synthetic_log(controller: str, T: int = 60, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    t = np.arange(T) * 0.005
    decay = np.exp(-t / 0.1)
    x_d = np.array([_pose([0.1, -0.2, 0.3], [0.4, 0.0, 0.5])] * T)
    x_c = np.array([_pose([0.1, -0.2, 0.3 + 0.05 * s], [0.4, 0.0, 0.5 - 0.02 * s]) for s in decay])
    x = np.array([_pose([0.1, -0.2, 0.3 + 0.08 * s], [0.4, 0.01 * s, 0.5 - 0.03 * s]) for s in decay])
    log_ = {
        "t": t,
        "x": x,
        "x_c": x_c,
        "x_d": x_d,
        "d": np.linalg.norm(x - x_c, axis=1),
        "tau_cmd": rng.normal(size=(T, 7)),
        "wrench_eff": np.column_stack([0.1 * rng.normal(size=(T, 2)), -4.3 * np.ones(T), 0.01 * rng.normal(size=(T, 3))]),
        "diag_cond_M": 50 + 5 * np.sin(t),
        "meta": {"controller": controller, "status": "ok"},
    }
    if controller == "tac":
        log_["diag_cond_MD"] = 0.5 * log_["diag_cond_M"]
    return log_


@pytest.fixture(scope="module")
def logs():
    return {c: synthetic_log(c, seed=i) for i, c in enumerate(["tidfl", "tpid", "tac"])}


def _check(paths, n_expected):
    assert len(paths) == n_expected
    for p in paths:
        assert p.is_file() and p.stat().st_size > 1000
    for p in paths:
        head = p.read_bytes()[:8]
        if p.suffix == ".png":
            assert head.startswith(b"\x89PNG")
        else:
            assert p.suffix == ".pdf" and head.startswith(b"%PDF")


def test_log_coefficients_are_two_log(logs):
    v = logs["tac"]["x"][:3]
    c = F.log_coefficients(v)
    ref = 2 * np.asarray(vec6(log(DQ(v[0]))))
    assert c.shape == (3, 6) and np.allclose(c[0], ref)
    assert np.allclose(F.log_coefficients(logs["tac"]["x_d"][:1])[0], [0.1, -0.2, 0.3, 0.4, 0.0, 0.5], atol=1e-12)
    with pytest.raises(InvalidInputError):
        F.log_coefficients(np.zeros((2, 6)))


def test_fig5_to_fig8(tmp_path, logs):
    _check(F.fig5_wrench(logs, tmp_path), 1)
    _check(F.fig6_log_coefficients(logs, tmp_path), 3)  # one figure per controller
    _check(F.fig7_error_norm(logs, tmp_path), 1)
    _check(F.fig8_conditioning(logs, tmp_path), 1)


def test_png_only_by_default_pdf_on_request(tmp_path, logs):
    assert F.FORMATS == ("png",)
    _check(F.fig7_error_norm(logs, tmp_path / "png"), 1)
    assert not list((tmp_path / "png").glob("*.pdf"))
    with F.figure_formats(pdf=True):
        _check(F.fig7_error_norm(logs, tmp_path / "both"), 2)
        _check(F.fig6_log_coefficients(logs, tmp_path / "both"), 6)
    assert F.FORMATS == ("png",)  # restored after the block
    assert [p.suffix for p in F.save_figure(F.plt.figure(), tmp_path / "x", "s", formats=("pdf",))] == [".pdf"]


def test_figures_accept_attribute_logs(tmp_path, logs):
    from types import SimpleNamespace

    obj = {c: SimpleNamespace(**v) for c, v in logs.items()}
    _check(F.fig7_error_norm(obj, tmp_path), 1)


def test_fig8_needs_conditioning(tmp_path, logs):
    bare = {k: {kk: vv for kk, vv in v.items() if not kk.startswith("diag_")} for k, v in logs.items()}
    with pytest.raises(InvalidInputError):
        F.fig8_conditioning(bare, tmp_path)


def test_boxplots(tmp_path):
    rng = np.random.default_rng(0)
    df = pd.DataFrame(
        [{"controller": c, "pair": k, **{m: abs(rng.normal(1 + i, 0.2)) for m in METRIC_NAMES}}
         for i, c in enumerate(["tidfl", "tpid", "tac"]) for k in range(8)]
    )
    _check(F.fig9_error_boxplots(df, tmp_path), 1)
    _check(F.fig10_control_boxplots(df, tmp_path), 1)
    with pytest.raises(InvalidInputError):
        F.fig9_error_boxplots(df.drop(columns=["max_d"]), tmp_path)


def test_wrench_in_base_frame_recovers_gravity():
    """A weight of 4.3 N along base −z, measured in a rotated sensor frame, maps back to −z."""
    from dqrobotics import DQ, P, conj, exp, vec4, vec8

    from dqadmittance import dq as dqh
    from dqadmittance.analysis.figures import wrench_in_base_frame

    rng = np.random.default_rng(0)
    xs, ws = [], []
    for _ in range(5):
        x = exp(dqh.vec6_inv(rng.normal(size=6)))
        xs.append(vec8(x))
        ws.append(dqh.rotate_wrench(conj(P(x)), np.array([0, 0, -4.3, 0.1, 0.2, 0.3])))
    base = wrench_in_base_frame(np.array(xs), np.array(ws))
    assert np.allclose(base, np.tile([0, 0, -4.3, 0.1, 0.2, 0.3], (5, 1)), atol=1e-12)


def test_fig5_puts_tpid_on_its_own_rows(tmp_path, logs):
    import matplotlib.pyplot as plt

    captured = {}
    orig = F.save_figure

    def grab(fig, out_dir, stem, formats=F.FORMATS):
        captured["axes"] = fig.axes
        captured["titles"] = [ax.get_title(loc="left") for ax in fig.axes]
        captured["lines"] = [[(ln.get_label(), ln.get_linestyle()) for ln in ax.get_lines()] for ax in fig.axes]
        return orig(fig, out_dir, stem, formats)

    F.save_figure = grab
    try:
        F.fig5_wrench(logs, tmp_path)
    finally:
        F.save_figure = orig
    assert len(captured["axes"]) == 12  # (TIDFL + TAC) forces/moments, then TPID's own rows
    assert captured["titles"][0] == "TIDFL and TAC" and captured["titles"][6] == "TPID (own axes)"
    assert [lab for lab, _ in captured["lines"][0]] == ["TIDFL", "TAC"] and captured["lines"][0][1][1] == "--"
    assert [lab for lab, _ in captured["lines"][6]] == ["TPID"]
    plt.close("all")


def test_fig7_floor_is_half_the_smallest_d_after_the_first_second(tmp_path):
    t = np.arange(0.0, 3.0, 0.005)
    d = np.where(t < 1.0, 1e-17 + t * 1e-3, 0.02 + 0.01 * np.sin(t))
    log = {"t": t, "d": d}
    want = 0.5 * float(np.min(d[t >= 1.0]))
    assert F.error_norm_floor({"tac": log}) == pytest.approx(want)
    assert F.error_norm_floor({"tac": {"t": t[:100], "d": d[:100]}}) is None  # shorter than a second
    import matplotlib.pyplot as plt

    orig = F.save_figure
    seen = {}

    def grab(fig, out_dir, stem, formats=F.FORMATS):
        seen["ylim"] = fig.axes[0].get_ylim()
        return orig(fig, out_dir, stem, formats)

    F.save_figure = grab
    try:
        F.fig7_error_norm({"tac": log}, tmp_path)
    finally:
        F.save_figure = orig
    assert seen["ylim"][0] == pytest.approx(want)
    plt.close("all")


def test_wrench_in_base_frame_equals_the_per_row_rotation():
    """All rows at once (einsum) against quat_to_matrix row by row, on random unit poses."""
    from dqadmittance.analysis.figures import wrench_in_base_frame
    from dqadmittance.dq import quat_to_matrix

    rng = np.random.default_rng(7)
    r = rng.normal(size=(300, 4))
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    x = np.hstack([r, rng.normal(size=(300, 4))])
    w = rng.normal(size=(300, 6)) * 20
    ref = np.array([np.concatenate([quat_to_matrix(x[k, :4]) @ w[k, :3], quat_to_matrix(x[k, :4]) @ w[k, 3:]]) for k in range(300)])
    assert np.abs(wrench_in_base_frame(x, w) - ref).max() <= 1e-13 * np.abs(ref).max()
    with pytest.raises(InvalidInputError, match=r"x rows \(T, 8\) and wrenches \(T, 6\)"):
        wrench_in_base_frame(x[:, :3], w)


def test_fig8_marks_the_steps_where_m_plus_dbar_is_not_positive_definite(tmp_path):
    """Such a step has no condition number (logged +inf; older logs: a negative ratio): no point
    on the cond(M + D̄) curve, a mark instead, and nothing to warn about."""
    import warnings

    from dqadmittance.analysis.figures import fig8_conditioning

    t = np.arange(200) * 0.005
    cmd = np.full(200, 9.0)
    cmd[80:85], cmd[100] = np.inf, -75.6
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (png,) = fig8_conditioning({"tac": {"t": t, "diag_cond_M": np.full(200, 34.0), "diag_cond_MD": cmd}}, tmp_path)
    assert png.exists() and png.stat().st_size > 0
