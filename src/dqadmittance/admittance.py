"""The outer loop: dual-quaternion-log admittance (eq. 18, Section 3.1).

State ``y = vec6(log x_dc)`` with ``x_dc = x_c* x_d`` and ``ẏ``; the imposed apparent impedance
is ``M_d ÿ + B_d ẏ + K_d y = −Γ_log^c`` with ``Γ_log^c = G_logᵀ(x_dc) ς^c`` (eq. 17) and ``ς^c``
the measured wrench rotated from the effector into the compliant frame.  The linear part is
integrated exactly over each control period (zero-order hold on Γ), so the discrete poles are
``exp(s Ts)`` of the roots of ``M_d s² + B_d s + K_d``.

**Axis order.** The admittance works on ``y = [θ; t]``: the first three coordinates are the
*rotation* (half the rotation angle × axis, [rad]), the last three the *translation* (half the
translation, [m]).  A gain given as 6 values is therefore ``[rotation x, y, z, translation x, y,
z]`` — the reverse of a wrench ``[f; m]`` (force first).  To leave no doubt, pass
``K_d=dict(rotation=..., translation=...)`` (each a number or 3 numbers).

**SI units.** Each gain acts on ``y = ½ [φ n; p]`` against ``Γ_log = 2 [m; f]`` (to first order
in the angle; exactly for translation and rotation about a fixed axis), so the apparent mass,
damping and stiffness in SI units are ``M_d/4, B_d/4, K_d/4`` [kg | kg m², N s/m | N m s/rad,
N/m | N m/rad]: ``K_d = 100`` is 25 N/m.  :meth:`Admittance.from_si` takes SI gains per axis,
translation first (:mod:`dqadmittance.gains`, docs/GAINS.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Union, overload

import math

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike
from dqrobotics import DQ, P, conj, exp, haminus8, hamiplus8, is_unit, log, vec4, vec6, vec8

from . import dq as dqh
from .compiled import BACKENDS, native
from .validation import TOO_LARGE, control_period, flag, real_array, show
from .errors import InvalidInputError, NonFiniteError

_CONJ8 = np.array([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])

#: tolerance of the unit checks in :meth:`Admittance.step` (``| |P|² − 1 |`` and ``|P·D|``)
UNIT_TOL = 1e-6

PAPER_M_D = 1.5
PAPER_B_D = 300.0
PAPER_K_D = 100.0


#: allowed eigenvalues of each admittance gain (SI units): outside, the products of the step
#: (``M_d⁻¹ K_d y`` …) under- or overflow long before any physical meaning is left
GAIN_RANGE = (1e-12, 1e12)
#: the fastest continuous pole may be at most this many times faster than the control rate
#: (``max |s| · Ts``; the paper's gains: 1.0): beyond, the zero-order-hold discretisation
#: ``expm([A B; 0 0] Ts)`` loses its meaning and, for extreme gains, its finiteness
MAX_POLE_TS = 1e4


#: the order of the 6 admittance coordinates (and of a gain given as 6 values)
AXES = ("rotation x", "rotation y", "rotation z", "translation x", "translation y", "translation z")

#: what a gain of :class:`Admittance` may be: a number (× I₆), 6 diagonal values in the order
#: :data:`AXES`, a 6×6 SPD matrix, or ``{"rotation": r, "translation": t}`` (each a number or 3)
Gain = Union[ArrayLike, Mapping[str, Any]]


def axis_gain(value, name: str):
    """A gain with named halves → its 6 diagonal values ``[rotation ×3, translation ×3]``.

    ``{"rotation": r, "translation": t}`` (each a number or 3 numbers, both keys required) gives
    ``[r, r, r, t, t, t]`` (or the 3 + 3 values); any other value is returned unchanged for
    :func:`spd_matrix`.
    """
    if not isinstance(value, Mapping):
        return value
    keys = set(value)
    if keys != {"rotation", "translation"}:
        raise InvalidInputError(
            f"{name} as a mapping must have exactly the keys 'rotation' and 'translation', got {sorted(map(str, keys))}"
        )
    halves = []
    for key in ("rotation", "translation"):
        arr = real_array(value[key], f"{name}[{key!r}]", "a number or 3 numbers")
        if arr.ndim == 0:
            arr = np.full(3, float(arr))
        if arr.shape != (3,):
            raise InvalidInputError(f"{name}[{key!r}] must be a number or 3 numbers, got shape {arr.shape}")
        halves.append(arr)
    return np.concatenate(halves)


def spd_matrix(value, n: int, name: str) -> np.ndarray:
    """Validate a gain: scalar (× I), diagonal (n,) or full (n, n) symmetric positive definite,
    its eigenvalues within :data:`GAIN_RANGE`."""
    arr = real_array(value, name, f"a number, {n} numbers or an {n}x{n} matrix")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr}")
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    if arr.shape != (n, n):
        raise InvalidInputError(f"{name} must be a scalar, shape ({n},) or ({n}, {n}), got shape {arr.shape}")
    lo, hi = GAIN_RANGE
    biggest = float(np.abs(arr).max())
    if biggest > hi:  # |a_ij| <= the spectral norm: the eigenvalue bound is broken already
        raise InvalidInputError(f"{name} has an entry {biggest:.3g} beyond the allowed gain range: eigenvalues in [{lo:g}, {hi:g}]")
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * max(1.0, biggest)):
        raise InvalidInputError(f"{name} must be symmetric, got {arr}")
    sym = 0.5 * (arr + arr.T)
    eig = np.linalg.eigvalsh(sym)
    if eig.min() <= 0:
        raise InvalidInputError(f"{name} must be positive definite (eigenvalues {eig})")
    if eig.min() < lo or eig.max() > hi:
        raise InvalidInputError(
            f"{name} has eigenvalues {eig.min():.3g} .. {eig.max():.3g}; allowed: within [{lo:g}, {hi:g}]"
        )
    return sym


def _checked_gains(M_d, B_d, K_d, Ts: float):
    """``(M_d, B_d, K_d, A)``: the validated gains and the continuous system matrix of
    ``[y; ẏ]' = A [y; ẏ] + …``; refuses a fastest pole with ``|s| Ts > MAX_POLE_TS``."""
    M, B, K = (spd_matrix(axis_gain(g, name), 6, name) for g, name in ((M_d, "M_d"), (B_d, "B_d"), (K_d, "K_d")))
    m_inv = np.linalg.inv(M)
    a = np.zeros((12, 12))
    a[:6, 6:] = np.eye(6)
    a[6:, :6] = -m_inv @ K
    a[6:, 6:] = -m_inv @ B
    fastest = float(np.abs(np.linalg.eigvals(a)).max()) * Ts
    if not fastest <= MAX_POLE_TS:
        raise InvalidInputError(
            f"admittance gains M_d, B_d, K_d too stiff for Ts = {Ts:g} s: the fastest pole of "
            f"M_d s^2 + B_d s + K_d is |s| = {fastest / Ts:.3g} 1/s, |s| Ts = {fastest:.3g}; "
            f"allowed: |s| Ts <= {MAX_POLE_TS:g}"
        )
    return M, B, K, a


def check_gains(M_d: Gain, B_d: Gain, K_d: Gain, Ts: float) -> None:
    """Validate admittance gains for the control period Ts as :class:`Admittance` does (SPD,
    eigenvalues in :data:`GAIN_RANGE`, ``|s| Ts <= MAX_POLE_TS``) without discretising."""
    _checked_gains(M_d, B_d, K_d, control_period(Ts))


@dataclass(frozen=True)
class CompliantReference:
    """The outer loop's output at one control instant (base frame).

    Attributes:
        x_c: compliant pose, unit DQ.  x_c_vec, x_c_dot, x_c_ddot: ``vec8`` of x_c, ẋ_c, ẍ_c, shape (8,).
        y, y_dot: ``vec6 log(x_c* x_d)`` and its rate, shape (6,).
        wrench_c: the measured wrench in the compliant frame ``[f; m]``, shape (6,).
    """

    x_c: DQ
    x_c_vec: np.ndarray
    x_c_dot: np.ndarray
    x_c_ddot: np.ndarray
    y: np.ndarray
    y_dot: np.ndarray
    wrench_c: np.ndarray


class Admittance:
    """Dual-quaternion-log admittance controller (eq. 18).

    The six coordinates are ``[rotation; translation]`` (:data:`AXES`), the reverse of a
    wrench's ``[f; m]``: ``K_d=[200, 200, 200, 50, 50, 50]`` stiffens the *rotation*.  Name the
    halves to avoid the mistake: ``K_d=dict(rotation=50, translation=200)``.

    Args:
        M_d, B_d, K_d: apparent inertia, damping, stiffness (:data:`Gain`): a number (× I₆),
            6 diagonal values in the order ``[rotation x y z, translation x y z]``, a 6×6 SPD
            matrix, or ``dict(rotation=r, translation=t)`` with r, t a number or 3 numbers.
            Defaults: the paper's 1.5 I, 300 I, 100 I. Units: the log coordinates
            ``y = [θ; t]`` are [rad] (half the rotation angle) and [m] (half the translation);
            the SI gains are a quarter of these (:meth:`from_si` takes SI values).
        Ts: control period [s]; pass the plant's (``Ts=plant.Ts``) so that there is one value
            (:class:`~dqadmittance.loop.ControlLoop` and ``run_trial`` refuse a mismatch).
        shortest_path: if True, the initial displacement is taken from the representative of
            ``x_c* x_d`` with non-negative real rotation part, removing the unwinding the paper
            admits to (Section 6). Default False (the paper).
        backend: ``"compiled"`` (default: one call per step into the C++ core,
            ``dqa::Admittance`` of ``cpp/include/dqadmittance/admittance.hpp``, which holds the
            state) or ``"numpy"`` (the readable reference path below; the two are tested equal).

    Attributes:
        y, y_dot: the current state ``vec6 log(x_c* x_d)`` and its rate, shape (6,) (copies).
    """

    def __init__(
        self,
        M_d: Gain = PAPER_M_D,
        B_d: Gain = PAPER_B_D,
        K_d: Gain = PAPER_K_D,
        Ts: float = 0.005,
        shortest_path: bool = False,
        backend: str = "compiled",
    ):
        self.M_d, self.B_d, self.K_d, a = _checked_gains(M_d, B_d, K_d, control_period(Ts))
        self.Ts = float(Ts)
        self.shortest_path = flag(shortest_path, "shortest_path")
        if not isinstance(backend, str) or backend not in BACKENDS:
            raise InvalidInputError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.backend = backend
        m_inv = np.linalg.inv(self.M_d)
        b = np.zeros((12, 6))
        b[6:] = -m_inv
        # exact zero-order-hold discretisation of [y; ẏ]' = A [y; ẏ] + B Γ
        big = np.zeros((18, 18))
        big[:12, :12] = a * self.Ts
        big[:12, 12:] = b * self.Ts
        e = scipy.linalg.expm(big)
        if not np.isfinite(e).all():  # pragma: no cover - excluded by the bounds above; kept as the last word
            raise InvalidInputError(f"admittance gains M_d, B_d, K_d give a non-finite discretisation at Ts = {self.Ts:g} s")
        self._ad, self._bd = np.ascontiguousarray(e[:12, :12]), np.ascontiguousarray(e[:12, 12:])
        self._m_inv = np.ascontiguousarray(m_inv)
        self._a = a
        self._a_low = np.ascontiguousarray(a[6:])
        self._sign = 1.0
        if backend == "compiled":
            # the state lives in the C++ object; _state and _x_c_vec are views of it
            self._core = native().Admittance(self._ad, self._bd, self._a_low, self._m_inv)
            self._state = self._core.state  # [y; ẏ]
            self._x_c_vec = self._core.x_c  # the last x_c (updated in place)
            self._x_c_vec[:] = (1.0, 0, 0, 0, 0, 0, 0, 0)
        else:
            self._core = None
            self._state = np.zeros(12)  # [y; ẏ]
            self._x_c_vec = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])  # the last x_c (updated in place)

    @classmethod
    def from_si(
        cls,
        mass: ArrayLike | Mapping[str, Any] | None = None,
        damping: ArrayLike | Mapping[str, Any] | None = None,
        stiffness: ArrayLike | Mapping[str, Any] | None = None,
        *,
        damping_ratio: ArrayLike | Mapping[str, Any] | None = None,
        order: str = "translation_first",
        **kwargs: Any,
    ) -> "Admittance":
        """The admittance with per-axis gains in SI units, translation first ``[x y z rx ry rz]``.

        mass [kg, kg m²], damping [N s/m, N m s/rad] or ``damping_ratio`` ζ (``b = 2 ζ √(k m)``),
        stiffness [N/m, N m/rad] — the convention of ros2_controllers' admittance_controller and
        libfranka — mapped exactly to ``M_d, B_d, K_d`` by
        :meth:`dqadmittance.gains.AdmittanceGains.from_si` (each DQ-log gain is 4 × the SI
        value; docs/GAINS.md).  Omitted: the paper's value.  ``kwargs``: the other arguments of
        :class:`Admittance` (``Ts``, ``shortest_path``, ``backend``).

        Example: ``Admittance.from_si(stiffness=[500, 500, 500, 50, 50, 50], damping_ratio=[1] * 6, Ts=0.005)``.
        """
        from .gains import AdmittanceGains

        gains = AdmittanceGains.from_si(mass, damping, stiffness, damping_ratio=damping_ratio, order=order)
        return cls(**gains.as_kwargs(), **kwargs)

    @property
    def _x_c(self) -> DQ:
        return DQ(self._x_c_vec)

    @property
    def y(self) -> np.ndarray:
        """The current ``vec6 log(x_c* x_d)``, shape (6,) (a copy)."""
        return self._state[:6].copy()

    @property
    def y_dot(self) -> np.ndarray:
        """Its rate, shape (6,) (a copy)."""
        return self._state[6:].copy()

    def reset(self, x_d: DQ, x_c0: DQ) -> None:
        """Start from ``x_c(0) = x_c0`` at rest (``ẏ = 0``): ``y = vec6 log(x_c0* x_d)``.

        Both must be unit dual quaternions (``dqrobotics.is_unit``, which ``log`` requires:
        normalise with ``dqrobotics.normalize`` first if they carry rounding errors)."""
        for name, value in (("x_d", x_d), ("x_c0", x_c0)):
            if not isinstance(value, DQ):
                raise InvalidInputError(f"{name} must be a unit dual quaternion (dqrobotics DQ), got {show(value)}")
            if not is_unit(value):
                v = vec8(value)
                if not np.isfinite(v).all():
                    raise NonFiniteError(name, v)
                raise InvalidInputError(
                    f"{name} must be a unit dual quaternion (|P| = 1, P·D = 0 to dqrobotics' tolerance; "
                    f"use dqrobotics.normalize), got {v}"
                )
        x_dc = conj(x_c0) * x_d
        self._sign = 1.0
        if self.shortest_path and vec4(P(x_dc))[0] < 0:
            # −x_dc is the same displacement the short way round; x_c = −x_d x_dc* keeps
            # x_c(0) = x_c0 (same DQ sign as the robot's pose) and ends at −x_d (= pose x_d)
            x_dc = -1.0 * x_dc
            self._sign = -1.0
        self._state[:] = 0.0  # in place: the compiled backend's state is the core's memory
        self._state[:6] = vec6(log(x_dc))
        self._x_c_vec[:] = vec8(x_c0)
        if self._core is not None:
            self._core.sign = self._sign

    @overload
    def step(
        self,
        x_d: DQ,
        wrench_eff: ArrayLike,
        x_eff: DQ,
        *,
        x_d_dot: ArrayLike | None = None,
        x_d_ddot: ArrayLike | None = None,
    ) -> CompliantReference: ...

    @overload
    def step(
        self, x_d: DQ, x_d_dot: ArrayLike, x_d_ddot: ArrayLike, wrench_eff: ArrayLike, r_eff: DQ, /
    ) -> CompliantReference: ...

    def step(self, x_d, *args, x_d_dot=None, x_d_ddot=None) -> CompliantReference:
        """One control period: returns x_c, ẋ_c, ẍ_c now and advances y, ẏ by Ts.

        ``step(x_d, wrench_eff, x_eff, *, x_d_dot=None, x_d_ddot=None)``; the older positional
        form ``step(x_d, x_d_dot, x_d_ddot, wrench_eff, r_eff)`` still works.

        Args:
            x_d: desired pose (unit DQ).
            wrench_eff: wrench ``[f; m]`` (force first) applied by the environment, in the
                effector frame [N, N m], shape (6,) (``Measurement.wrench``); NaN/inf raise
                :class:`NonFiniteError`; a finite one so large that the step overflows (norm
                beyond ~1e150) gives a non-finite reference, which the inner loop refuses (the
                trial stops as diverged), with no NumPy warning.
            x_eff: the effector's pose in the base frame (unit DQ, ``ModelTerms.x``); only its
                rotation ``P(x_eff)`` is used (to rotate the wrench), so a unit quaternion (the
                old ``r_eff``) is accepted too.
            x_d_dot, x_d_ddot: ``vec8`` of ẋ_d and ẍ_d, shape (8,); default zero (a fixed x_d).
        """
        if len(args) == 4 and x_d_dot is None and x_d_ddot is None:  # the old positional form
            x_d_dot, x_d_ddot, wrench_eff, r_eff = args
        elif len(args) == 2:
            wrench_eff, x_eff = args
            if not isinstance(x_eff, DQ):
                raise InvalidInputError(f"x_eff must be the effector pose (dqrobotics DQ), got {show(x_eff)}")
            r_eff = P(x_eff)
            x_d_dot = np.zeros(8) if x_d_dot is None else x_d_dot
            x_d_ddot = np.zeros(8) if x_d_ddot is None else x_d_ddot
        else:
            raise InvalidInputError(
                "Admittance.step takes (x_d, wrench_eff, x_eff, *, x_d_dot=None, x_d_ddot=None) "
                f"or the older (x_d, x_d_dot, x_d_ddot, wrench_eff, r_eff); got {1 + len(args)} positional arguments"
            )
        w = wrench_eff if type(wrench_eff) is np.ndarray and wrench_eff.dtype == np.float64 else real_array(wrench_eff, "wrench_eff", "6 numbers [f; m]")
        if w.shape != (6,):
            raise InvalidInputError(f"wrench_eff must have shape (6,), got {w.shape}")
        if not math.hypot(*w.tolist()) <= TOO_LARGE and not np.isfinite(w).all():
            # a finite but huge reading (a blown-up sensor) passes: the reference it gives is
            # then non-finite and the inner loop stops the trial as a divergence, as the fused
            # loop does (no NumPy warning on either backend)
            raise NonFiniteError("wrench", w)
        if type(x_d_dot) is not np.ndarray or x_d_dot.dtype != np.float64:
            x_d_dot = real_array(x_d_dot, "x_d_dot", "8 numbers (vec8 of the rate of x_d)")
        if type(x_d_ddot) is not np.ndarray or x_d_ddot.dtype != np.float64:
            x_d_ddot = real_array(x_d_ddot, "x_d_ddot", "8 numbers (vec8 of the acceleration of x_d)")
        if x_d_dot.shape != (8,) or x_d_ddot.shape != (8,):
            raise InvalidInputError(f"x_d_dot and x_d_ddot must have shape (8,), got {x_d_dot.shape} and {x_d_ddot.shape}")
        if not isinstance(x_d, DQ) or not isinstance(r_eff, DQ):
            name, value = ("x_d", x_d) if not isinstance(x_d, DQ) else ("r_eff", r_eff)
            raise InvalidInputError(f"{name} must be a unit dual quaternion (dqrobotics DQ), got {show(value)}")
        x_d_vec = vec8(x_d)
        r_vec = vec4(r_eff)
        p = x_d_vec[:4]
        if not math.hypot(*x_d_vec.tolist(), *x_d_dot.tolist(), *x_d_ddot.tolist(), *r_vec.tolist()) <= TOO_LARGE:
            for what, value in (("x_d", x_d_vec), ("x_d_dot", x_d_dot), ("x_d_ddot", x_d_ddot), ("r_eff", r_vec)):
                if not np.isfinite(value).all():
                    raise NonFiniteError(what, value)
            raise InvalidInputError(
                f"x_d, x_d_dot, x_d_ddot, r_eff too large (norm beyond {TOO_LARGE:g}): {x_d_vec}, {x_d_dot}, {x_d_ddot}, {r_vec}"
            )
        # unit checks (NaN fails them too): |P|² = 1, P·D = 0 for x_d, |r|² = 1, r pure rotation
        if not (abs(p @ p - 1.0) <= UNIT_TOL and abs(p @ x_d_vec[4:]) <= UNIT_TOL):
            if not np.isfinite(x_d_vec).all():
                raise NonFiniteError("x_d", x_d_vec)
            raise InvalidInputError(f"x_d must be a unit dual quaternion (|P| = 1, P·D = 0 within {UNIT_TOL:g}), got {x_d_vec}")
        if not abs(r_vec @ r_vec - 1.0) <= UNIT_TOL:
            raise InvalidInputError(f"r_eff must be a unit quaternion (within {UNIT_TOL:g}), got {r_vec}")
        if self.backend == "compiled":
            xc, wrench_c, old = self._core.step(x_d_vec, x_d_dot, x_d_ddot, r_vec, w)
            x_c_vec = xc[0]
            return CompliantReference(DQ(x_c_vec), x_c_vec, xc[1], xc[2], old[:6], old[6:], wrench_c)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow: see the wrench above
            return self._step_numpy(x_d, x_d_dot, x_d_ddot, w, r_eff)

    def _step_numpy(self, x_d: DQ, x_d_dot, x_d_ddot, w, r_eff: DQ) -> CompliantReference:
        """The reference implementation of :meth:`step` (``backend="numpy"``)."""
        if not math.isfinite(sum(v * v for v in self._state.tolist())):
            # a state overflowed by a huge wrench (Python's math would raise): a NaN reference, as the kernel gives
            nan8, nan6 = np.full(8, np.nan), np.full(6, np.nan)
            self._state[:] = np.nan
            self._x_c_vec[:] = np.nan
            return CompliantReference(DQ(nan8), nan8, nan8.copy(), nan8.copy(), nan6, nan6.copy(), nan6.copy())
        y, y_dot = self.y, self.y_dot
        # wrench in the compliant frame: r_eff^c = r_c* r_eff (eq. after 18)
        wrench_c = _rotate_wrench(vec4(conj(P(self._x_c)) * r_eff), w)
        gamma = _gamma_log(y, wrench_c)
        state = np.concatenate((y, y_dot))
        y_ddot = self._a[6:] @ state - self._m_inv @ gamma
        # x_dc, ẋ_dc = Q8 ẏ, ẍ_dc = Q̇8 ẏ + Q8 ÿ (eq. 11 and its derivative), fused
        xdc = _exp_and_derivatives(y, y_dot, y_ddot)  # (8, 3): x_dc, ẋ_dc, ẍ_dc
        xdc_conj = _CONJ8[:, None] * xdc
        # x_c = x_d x_dc*, and the product rule (Section 3.1); σ = ±1 (see shortest_path)
        sign = self._sign
        prods = (sign * hamiplus8(x_d)) @ xdc_conj  # x_d x_dc*, x_d ẋ_dc*, x_d ẍ_dc*
        x_c_vec, x_c_dot, x_c_ddot = prods[:, 0], prods[:, 1], prods[:, 2]
        if x_d_dot.any() or x_d_ddot.any():  # a moving x_d
            hm = sign * haminus8(DQ(xdc_conj[:, 0]))
            x_c_dot = x_c_dot + hm @ x_d_dot
            x_c_ddot = x_c_ddot + hm @ x_d_ddot + 2.0 * sign * (hamiplus8(DQ(x_d_dot)) @ xdc_conj[:, 1])
        x_c = DQ(x_c_vec)
        ref = CompliantReference(x_c, x_c_vec, x_c_dot, x_c_ddot, y, y_dot, wrench_c)
        # advance the state exactly over Ts with Γ held
        self._state = self._ad @ state + self._bd @ gamma
        self._x_c_vec[:] = x_c_vec
        return ref

    @property
    def continuous_poles(self) -> np.ndarray:
        """Eigenvalues of the continuous linear dynamics (roots of ``det(M_d s² + B_d s + K_d)``)."""
        return np.linalg.eigvals(self._a)


def _exp_and_derivatives(y: np.ndarray, y_dot: np.ndarray, y_ddot: np.ndarray) -> np.ndarray:
    """``vec8`` of x = exp(y), ẋ = Q8 ẏ and ẍ = Q̇8 ẏ + Q8 ÿ as the columns of an (8, 3) array.

    The same quantities as :func:`dqadmittance.dq.q8_log` / :func:`~dqadmittance.dq.q8_dot_log`
    (tested equal), written with the quaternion identities ``x = r + ε ½ p r``,
    ``ẋ = ṙ + ε ½ (ṗ r + p ṙ)``, ``ẍ = r̈ + ε ½ (p̈ r + 2 ṗ ṙ + p r̈)``, ``ṙ = Q4 θ̇``,
    ``r̈ = Q̇4 θ̇ + Q4 θ̈``, ``p = 2t``; in scalar arithmetic (hot path: 8×3 values).
    """
    a, b, c, p1, p2, p3 = y.tolist()
    ad, bd, cd, pd1, pd2, pd3 = y_dot.tolist()
    add, bdd, cdd, pdd1, pdd2, pdd3 = y_ddot.tolist()
    s = math.sqrt(a * a + b * b + c * c)
    big_theta, f, fp = dqh._theta_functions(s)
    th_thd = a * ad + b * bd + c * cd
    thd_thd = ad * ad + bd * bd + cd * cd
    th_thdd = a * add + b * bdd + c * cdd
    big_theta_dot = f * th_thd
    f_dot = fp * th_thd
    # ṙ = Q4 θ̇ ; Q̇4 θ̇ ; Q4 θ̈
    k1 = f * th_thd
    r_dot = (-big_theta * th_thd, k1 * a + big_theta * ad, k1 * b + big_theta * bd, k1 * c + big_theta * cd)
    k2 = f_dot * th_thd + f * thd_thd
    k3 = f * th_thd + big_theta_dot
    k4 = f * th_thdd
    r_ddot = (
        -big_theta_dot * th_thd - big_theta * thd_thd - big_theta * th_thdd,
        k2 * a + k3 * ad + k4 * a + big_theta * add,
        k2 * b + k3 * bd + k4 * b + big_theta * bdd,
        k2 * c + k3 * cd + k4 * c + big_theta * cdd,
    )
    r = (math.cos(s), big_theta * a, big_theta * b, big_theta * c)
    # dual parts with p = 2t pure: ½ p r ; ½ (ṗ r + p ṙ) ; ½ (p̈ r + 2 ṗ ṙ + p r̈)  (½·2 = 1)
    pr, pdr = _pure_mul(p1, p2, p3, r), _pure_mul(pd1, pd2, pd3, r)
    prd, pdrd = _pure_mul(p1, p2, p3, r_dot), _pure_mul(pd1, pd2, pd3, r_dot)
    prdd, pddr = _pure_mul(p1, p2, p3, r_ddot), _pure_mul(pdd1, pdd2, pdd3, r)
    return np.array(
        [
            (r[i], r_dot[i], r_ddot[i]) for i in range(4)
        ]
        + [(pr[i], pdr[i] + prd[i], pddr[i] + 2.0 * pdrd[i] + prdd[i]) for i in range(4)]
    )


def _pure_mul(u1: float, u2: float, u3: float, q) -> tuple[float, float, float, float]:
    """Quaternion product (0, u) q for a pure u and q = (w, v): (−u·v, w u + u × v)."""
    w, v1, v2, v3 = q
    return (
        -(u1 * v1 + u2 * v2 + u3 * v3),
        w * u1 + u2 * v3 - u3 * v2,
        w * u2 + u3 * v1 - u1 * v3,
        w * u3 + u1 * v2 - u2 * v1,
    )


def _rotate_wrench(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """:func:`dqadmittance.dq.rotate_wrench` for the hot path (q = vec4 of a unit quaternion)."""
    qw, qx, qy, qz = q.tolist()
    wl = w.tolist()
    out = []
    for k in (0, 3):
        vx, vy, vz = wl[k], wl[k + 1], wl[k + 2]
        # v' = v + 2 q_w (u × v) + 2 u × (u × v), u = (qx, qy, qz)
        cx, cy, cz = qy * vz - qz * vy, qz * vx - qx * vz, qx * vy - qy * vx
        out += (
            vx + 2.0 * (qw * cx + qy * cz - qz * cy),
            vy + 2.0 * (qw * cy + qz * cx - qx * cz),
            vz + 2.0 * (qw * cz + qx * cy - qy * cx),
        )
    return np.array(out)


def _gamma_log(y: np.ndarray, wrench_c: np.ndarray) -> np.ndarray:
    """``Γ_log = G_logᵀ(exp y) ς`` (eq. 17) without forming G_log: ``Γ = [2 Q4ᵀ vec4(m̄ r); 2 f]``
    with ``m̄ = (0, m)`` (since ``H⁻₄(r*)ᵀ = H⁻₄(r)`` for a unit r)."""
    a, b, c = y[:3].tolist()
    s = math.sqrt(a * a + b * b + c * c)
    big_theta, f, _ = dqh._theta_functions(s)
    w, x1, x2, x3 = math.cos(s), big_theta * a, big_theta * b, big_theta * c
    f1, f2, f3, m1, m2, m3 = wrench_c.tolist()
    # v = m̄ r (quaternion product (0, m)(w, x))
    v0 = -m1 * x1 - m2 * x2 - m3 * x3
    v1 = m1 * w + m2 * x3 - m3 * x2
    v2 = -m1 * x3 + m2 * w + m3 * x1
    v3 = m1 * x2 - m2 * x1 + m3 * w
    proj = f * (a * v1 + b * v2 + c * v3) - big_theta * v0
    return np.array(
        [
            2.0 * (proj * a + big_theta * v1),
            2.0 * (proj * b + big_theta * v2),
            2.0 * (proj * c + big_theta * v3),
            2.0 * f1,
            2.0 * f2,
            2.0 * f3,
        ]
    )
