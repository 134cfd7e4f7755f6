"""The compiled model terms (``dqa::RobotModel<N>``, :mod:`dqadmittance.robots.core_model`)
against the Python route they replace — Pinocchio's Python bindings plus the DQ maps of
:mod:`dqadmittance.robots.dq_pinocchio` written out in NumPy below — on the LWR4+, the Panda
and the 6-joint URDF arm; against dqrobotics on the LWR4+; J̇ against finite differences of J;
the binding's forms (new arrays, in place, kinematics only) and refusals; and the C++
allocation test (no heap allocation inside terms(), with a canary that must be caught)."""

import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from dqrobotics import vec8

import dqadmittance
from dqadmittance.core import _core, native_binary
from dqadmittance.errors import InvalidInputError
from dqadmittance.robots import from_urdf, panda
from dqadmittance.robots.core_model import build_core_model, model_spec, packed_size, packed_views, write_spec
from dqadmittance.robots.dq_pinocchio import JACOBIAN_FRAME, joint_axis

ARM6 = Path(__file__).with_name("arm6.urdf")
N_STATES = 200
NAMES = ("x_vec", "J", "J_dot", "M", "C", "g")


@pytest.fixture(scope="module")
def robots():
    return {
        "lwr4": dqadmittance.lwr4(armature=0.1),
        "panda": panda(),
        "arm6": from_urdf(ARM6, "tcp", armature=0.05),
    }


def _states(robot, count, seed):
    rng = np.random.default_rng(seed)
    qs = rng.uniform(robot.q_min, robot.q_max, size=(count, robot.n))
    dqs = rng.uniform(-robot.qd_max, robot.qd_max, size=(count, robot.n))
    return qs, dqs


def _quat_wxyz(rot):
    xyzw = pin.Quaternion(np.asarray(rot, dtype=float)).coeffs()
    return np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])


def _h4_acc(b, bo, A, src, out, dst, scale):
    w, x, y, z = b[bo], b[bo + 1], b[bo + 2], b[bo + 3]
    a0, a1, a2, a3 = A[src], A[src + 1], A[src + 2], A[src + 3]
    out[dst] += scale * (w * a0 - x * a1 - y * a2 - z * a3)
    out[dst + 1] += scale * (x * a0 + w * a1 + z * a2 - y * a3)
    out[dst + 2] += scale * (y * a0 - z * a1 + w * a2 + x * a3)
    out[dst + 3] += scale * (z * a0 + y * a1 - x * a2 + w * a3)


def _hminus_apply(b, A, out, scale):
    """out += scale · H⁻8(b) A (dqrobotics' haminus8, written out)."""
    _h4_acc(b, 0, A, 0, out, 0, scale)
    _h4_acc(b, 4, A, 0, out, 4, scale)
    _h4_acc(b, 0, A, 4, out, 4, scale)


class PythonRoute:
    """The route the core replaces: Pinocchio's Python calls in ``_raw_terms``' order on one
    Data, the DQ sign product and H⁻ maps (dq_pinocchio's module docstring) in NumPy."""

    def __init__(self, robot):
        model = robot.pin_model
        self.model, self.data, self.fid, n = model, model.createData(), robot.effector_frame_id, robot.n
        self.axes = np.array([joint_axis(model.joints[i]) for i in range(1, n + 1)])
        rots = [model.jointPlacements[i].rotation for i in range(1, n + 1)] + [model.frames[self.fid].placement.rotation]
        self.consts = np.array([_quat_wxyz(r) for r in rots])

    def terms(self, q, dq):
        model, data, fid = self.model, self.data, self.fid
        n = len(q)
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        p = pin.updateFramePlacement(model, data, fid).translation
        Jw = pin.getFrameJacobian(model, data, fid, JACOBIAN_FRAME)
        dJw = pin.getFrameJacobianTimeVariation(model, data, fid, JACOBIAN_FRAME)
        rw, rx, ry, rz = (float(v) for v in self.consts[0])
        for k in range(n):
            h = 0.5 * q[k]
            c, s = np.cos(h), np.sin(h)
            for bw, bx, by, bz in ((c, s * self.axes[k, 0], s * self.axes[k, 1], s * self.axes[k, 2]), tuple(self.consts[k + 1])):
                rw, rx, ry, rz = (
                    rw * bw - rx * bx - ry * by - rz * bz,
                    rw * bx + rx * bw + ry * bz - rz * by,
                    rw * by - rx * bz + ry * bw + rz * bx,
                    rw * bz + rx * by - ry * bx + rz * bw,
                )
        px, py, pz = p
        x = np.array([rw, rx, ry, rz,
                      0.5 * (-px * rx - py * ry - pz * rz), 0.5 * (px * rw + py * rz - pz * ry),
                      0.5 * (-px * rz + py * rw + pz * rx), 0.5 * (px * ry - py * rx + pz * rw)])
        A, Ad = np.zeros((8, n)), np.zeros((8, n))
        A[1:4], A[5:8], Ad[1:4], Ad[5:8] = Jw[3:6], Jw[0:3], dJw[3:6], dJw[0:3]
        J = np.zeros((8, n))
        _hminus_apply(x, A, J, 0.5)
        xdot = np.zeros(8)
        for i in range(8):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * dq[j]
            xdot[i] = acc
        J_dot = np.zeros((8, n))
        _hminus_apply(xdot, A, J_dot, 0.5)
        _hminus_apply(x, Ad, J_dot, 0.5)
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, dq).copy()
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        return x, J, J_dot, M, C, g


@pytest.mark.parametrize("which", ["lwr4", "panda", "arm6"])
def test_core_equals_python_route(which, robots):
    """The core's six terms = the Python route's on 200 random states, ≤ 1e-12 relative to the
    term's largest entry (the figures printed; M, C, g expected bit-identical: the same
    explicitly instantiated Pinocchio code on the same numbers)."""
    robot = robots[which]
    ref, core = PythonRoute(robot), build_core_model(robot.pin_model, robot.effector_frame_id)
    worst = dict.fromkeys(NAMES, 0.0)
    exact = dict.fromkeys(NAMES, 0)
    for q, dq in zip(*_states(robot, N_STATES, seed=31)):
        for name, a, b in zip(NAMES, core.terms(q, dq), ref.terms(q, dq)):
            assert a.shape == b.shape
            worst[name] = max(worst[name], float(np.abs(a - b).max() / np.abs(b).max()))
            exact[name] += int(np.array_equal(a, b))
    print(f"{which}: max relative difference", {k: f"{v:.1e}" for k, v in worst.items()}, "bit-identical states", exact)
    assert max(worst.values()) <= 1e-12, worst
    for name in ("M", "C", "g"):
        assert exact[name] == N_STATES, (name, exact)


def test_model_terms_equal_dqrobotics_on_lwr4(robots):
    """RobotModel.terms (the core) x, J, J̇ = dqrobotics' fkm, pose_jacobian,
    pose_jacobian_derivative (≤ 1e-12, same sign of x)."""
    robot = robots["lwr4"]
    kin, worst = robot.kinematics, np.zeros(3)
    for q, dq in zip(*_states(robot, N_STATES, seed=32)):
        t = robot.terms(q, dq)
        worst = np.maximum(worst, [
            np.abs(t.x_vec - vec8(kin.fkm(q))).max(),
            np.abs(t.J - kin.pose_jacobian(q)).max(),
            np.abs(t.J_dot - kin.pose_jacobian_derivative(q, dq)).max(),
        ])
    print(f"core vs dqrobotics: |Δx| {worst[0]:.1e}, |ΔJ| {worst[1]:.1e}, |ΔJ̇| {worst[2]:.1e}")
    assert np.all(worst <= 1e-12), worst


@pytest.mark.parametrize("which", ["lwr4", "panda", "arm6"])
def test_j_dot_is_the_derivative_of_j(which, robots):
    """J̇ ≈ (J(q + h q̇) − J(q − h q̇)) / 2h and J q̇ ≈ dx/dt along q̇ (central differences)."""
    robot = robots[which]
    core, h = robot._core, 1e-6
    worst = np.zeros(2)
    for q, dq in zip(*_states(robot, 30, seed=33)):
        x, J, J_dot = core.kinematics(q, dq)
        xp, Jp, _ = core.kinematics(q + h * dq, dq)
        xm, Jm, _ = core.kinematics(q - h * dq, dq)
        worst = np.maximum(worst, [np.abs(J_dot - (Jp - Jm) / (2 * h)).max(), np.abs(J @ dq - (xp - xm) / (2 * h)).max()])
    assert worst[0] < 1e-6 and worst[1] < 1e-7, worst


def test_binding_forms_agree_and_layouts(robots):
    """terms, terms_into and kinematics give the same numbers; J, J̇ column-major, M, C
    row-major (the layouts of the route they replace); the class by joint count."""
    for robot in robots.values():
        core, n = robot._core, robot.n
        assert isinstance(core, _core.RobotModel7 if n == 7 else _core.RobotModelX) and core.n == n
        q, dq = _states(robot, 1, seed=34)
        new = core.terms(q[0], dq[0])
        out = (np.zeros(8), np.zeros((8, n), order="F"), np.zeros((8, n), order="F"), np.zeros((n, n)), np.zeros((n, n)), np.zeros(n))
        assert core.terms_into(q[0], dq[0], *out) == 0
        for a, b in zip(new, out):
            assert np.array_equal(a, b)
        for a, b in zip(core.kinematics(q[0], dq[0]), new[:3]):
            assert np.array_equal(a, b)
        packed, kin = np.zeros(packed_size(n)), np.zeros(packed_size(n, dynamics=False))
        assert core.terms_packed(q[0], dq[0], packed) == 0 and core.kinematics_packed(q[0], dq[0], kin) == 0
        public = robot.terms(q[0], dq[0])
        raw = robot._raw_terms(q[0], dq[0])
        for forms in (new, packed_views(packed, n), raw[:6], [getattr(public, k) for k in NAMES]):
            assert len(forms) == 6
            for a, b in zip(forms, new):
                assert a.shape == b.shape and np.array_equal(a, b)
            assert forms[1].flags["F_CONTIGUOUS"] and forms[2].flags["F_CONTIGUOUS"]
            assert forms[3].flags["C_CONTIGUOUS"] and forms[4].flags["C_CONTIGUOUS"]
        for a, b in zip(packed_views(kin, n), new[:3]):
            assert np.array_equal(a, b)
        for a, b in zip(robot.dq_pinocchio.terms(q[0], dq[0]), new[:3]):
            assert np.array_equal(a, b)
        # strided inputs and outputs (any strides: no copies demanded of the caller)
        qs = np.zeros((n, 2))
        qs[:, 0], qs[:, 1] = q[0], dq[0]
        wide = np.zeros((2 * n, 2 * n))[::2, ::2]
        out2 = (np.zeros(16)[::2], np.zeros((8, n)), np.zeros((8, n)), wide, np.zeros((n, n), order="F"), np.zeros(2 * n)[::2])
        assert core.terms_into(qs[:, 0], qs[:, 1], *out2) == 0
        for a, b in zip(out2, new):
            assert np.array_equal(a, b)


def test_non_finite_input_and_refusals(robots):
    robot = robots["arm6"]
    core, n = robot._core, robot.n
    out = (np.zeros(8), np.zeros((8, n), order="F"), np.zeros((8, n), order="F"), np.zeros((n, n)), np.zeros((n, n)), np.zeros(n))
    for a in out:
        a.fill(7.0)
    bad = np.zeros(n)
    bad[2] = np.nan
    assert core.terms_into(bad, np.zeros(n), *out) == 2  # Status::BadInput, outputs untouched
    assert all(np.all(a == 7.0) for a in out)
    assert core.terms_into(np.zeros(n), np.full(n, np.inf), *out) == 2
    with pytest.raises(ValueError, match="finite"):
        core.terms(bad, np.zeros(n))
    with pytest.raises(InvalidInputError, match="finite"):
        robot.dq_pinocchio.terms(bad, np.zeros(n))
    raw = robot._raw_terms(bad, np.zeros(n))
    assert all(np.isnan(a).all() for a in raw[:6])
    with pytest.raises(TypeError):  # no silent conversion of the inputs
        core.terms(np.zeros(n, dtype=np.float32), np.zeros(n))
    with pytest.raises(ValueError, match="shape"):
        core.terms(np.zeros(n + 1), np.zeros(n + 1))
    with pytest.raises(ValueError, match="output arrays"):
        core.terms_into(np.zeros(n), np.zeros(n), *out[:5], np.zeros(n + 1))
    packed = np.full(packed_size(n), 7.0)
    assert core.terms_packed(bad, np.zeros(n), packed) == 2 and np.all(packed == 7.0)
    with pytest.raises(ValueError, match="shape"):
        core.terms_packed(np.zeros(n), np.zeros(n), np.zeros(packed_size(n) - 1))
    with pytest.raises(TypeError):  # a strided output vector is refused, not copied
        core.terms_packed(np.zeros(n), np.zeros(n), np.zeros(2 * packed_size(n))[::2])
    # construction: the spec's checks
    spec = model_spec(robot.pin_model, robot.effector_frame_id)
    with pytest.raises(ValueError, match="for 7 joints"):
        _core.RobotModel7(**spec)
    for key, value, match in (
        ("axes", spec["axes"] * 1.01, "unit vector"),
        ("masses", -spec["masses"], "mass"),
        ("armature", np.full(n, np.nan), "armature"),
        ("rotations", spec["rotations"] * 2.0, "rotation"),
        ("levers", spec["levers"][:-1], "shape"),
        ("joint_types", [9] * n, "joint type"),
    ):
        with pytest.raises(ValueError, match=match):
            _core.RobotModelX(**{**spec, key: value})


@pytest.mark.parametrize("which", ["lwr4", "arm6"])
def test_cpp_terms_do_not_allocate(which, robots, tmp_path):
    """cpp/tests/test_model_alloc.cpp: no malloc/new inside RobotModel<N>::terms() (malloc
    interposed, counted), its canary (one allocation in the counted window) caught, and the
    C++ numbers on the exported model equal to the binding's."""
    robot = robots[which]
    spec_path = tmp_path / "spec.txt"
    write_spec(spec_path, model_spec(robot.pin_model, robot.effector_frame_id))
    q, dq = _states(robot, 1, seed=35)
    x, J, J_dot, M, C, g = robot._core.terms(q[0], dq[0])
    res = subprocess.run([str(native_binary("test_model_alloc")), str(spec_path), *(repr(float(v)) for v in (*q[0], *dq[0]))],
                         capture_output=True, text=True, timeout=120)
    print(res.stdout, res.stderr)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "canary caught" in res.stdout and "terms allocations: 0" in res.stdout
    printed = np.array([float(v) for v in res.stdout.split("values:")[1].splitlines()[0].split()])
    assert np.array_equal(printed, np.concatenate([x, J.ravel("F"), J_dot.ravel("F"), M.ravel(), C.ravel(), g]))
