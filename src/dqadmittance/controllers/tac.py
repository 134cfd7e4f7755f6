"""TAC: task-space adaptive controller with online JSIM conditioning (eqs. 22, 24–26, 28).

Control law (24): ``u = Jᵀ a_x + M q̈_r + C q̇_r + g + Y â`` with
``q̇_r = J⁺ vec8 ẋ_r``, ``q̈_r = J⁺ (vec8 ẍ_r − J̇ q̇)``, ``ẋ_r = ẋ_c − α x̃``,
``ẍ_r = ẍ_c − α ẋ̃`` and task gains ``K = J⁺ᵀ K_q J⁺`` (eq. 28).

Conditioning (Section 4.3.1): ``M = U S Uᵀ`` (symmetric eigendecomposition, sorted
descending), ``D̄ = U diag(â) Uᵀ``, regressor ``Y = [u₁u₁ᵀq̈_r … uₙuₙᵀq̈_r]`` so ``Y â = D̄ q̈_r``.
Bounds from the current M: ``Δσ = (σₙ + σ₁)/10``, ``β_min = σₙ + Δσ``, ``β_max = σ₁ − Δσ``,
``δ = (β_max − β_min)/n``, ``η_max,i = β_max − (i−1)δ``, ``η_min,i = β_max − iδ``.
Adaptation (26): ``â̇ = P ν + (I − P) L Λ ρ``, ``ν = −L Yᵀ s``, ``s = q̇ − q̇_r``,
``ρᵢ = sgn(η_min,i − âᵢ)``.  Projection flag ``pᵢ`` (``projection=``):

- ``"eq26"``: exactly the text, ``pᵢ = 0`` iff (âᵢ < η_min,i ∧ νᵢ ≤ 0) ∨ (âᵢ > η_max,i ∧ νᵢ ≥ 0).
  An estimate outside Ω whose nominal update points inwards, however slowly, is left to the
  nominal law; measured on the LWR4+ with armature, â₇ then stays below Ω for good and
  cond(M + D̄) ends *above* cond(M) (see the tests).
- ``"fig3"`` (default): the reading of Fig. 3's caption, "outside the region and the update ν
  makes it remain outside": ``pᵢ = 0`` iff âᵢ is outside its sub-interval and the nominal step
  ``âᵢ + Ts νᵢ`` is still outside on the same side.  It coincides with ``"eq26"`` whenever ν
  points outwards.

``â`` is integrated by forward Euler over Ts.

When ``cond(M) ≤ 1.5`` the bounds collapse (β_min ≥ β_max): then no D̄ inside Ω exists.
Defined behaviour (``collapse="freeze"``): the adaptation is frozen (â̇ = 0) and the
conditioning term is not applied (Y â → 0) for that step, since M is already well
conditioned; the diagnostics report ``bounds_valid = False``.

``cond(M + D̄)`` (diagnostic ``cond_MD``) is computed from the eigenvalues ``σᵢ + âᵢ`` of
``M + D̄ = U (S + diag(â)) Uᵀ`` with the â applied in this step.  Where one of them is ≤ 0 (or
NaN) M + D̄ is indefinite or singular: then ``cond_MD = +inf`` and ``md_indefinite = True`` — a
violation of ``cond(M + D̄) < cond(M)``, never a negative "condition number" that a ``<`` test
would count as an improvement.  Nothing in eq. 26 keeps â ≥ 0 in discrete time: one forward-Euler
step ``Ts νᵢ`` is unbounded (docs/CONTROLLERS.md, "How far one step of â can go").

Departures from the paper (options, all off by default):

- ``rate_limit`` [kg m²/s]: ``|â̇ᵢ| ≤ rate_limit`` (a bounded update; ``None``: no bound);
- ``clip_to_region``: after each update ``âᵢ`` is clipped into ``[η_min,i, η_max,i]`` of this
  step's M (a discrete-time projection onto Ω);
- :class:`TACNoDbar` (``"tac_nodbar"``): the same law with D̄ ≡ 0 — â ≡ 0, no update, no
  ``Y â`` — the ablation of the conditioning term.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dsyevd as _dsyevd

from ..errors import InvalidInputError
from ..validation import flag, integer, real_array, show
from .base import MAX_GAIN, MAX_JOINTS, PINV_RCOND, InnerController, _state_vector, bounded_number, diagonal_gain

PAPER_ALPHA = 0.5
PAPER_L = 0.1
PAPER_A_HAT0 = (0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02)
#: Λ is not given in the paper. 10 drives an estimate outside Ω back to its border at
#: L·Λ = 1 (kg m²)/s — the sub-intervals are ~0.1–0.5 kg m² wide on the LWR4+ — so â(0)
#: reaches Ω within the first seconds without dominating the nominal law inside Ω.
DEFAULT_LAMBDA = 10.0


class TAC(InnerController):
    """Task-space adaptive JSIM-conditioning controller.

    Args:
        projection: ``"fig3"`` (default) or ``"eq26"``, see the module docstring.
        alpha: α of ẋ_r, ẍ_r [1/s]; paper 0.5.
        L: adaptation gain, positive diagonal (scalar, (n,) or diagonal (n, n)); paper 0.1 I₇.
        Lambda: Λ, positive diagonal, accelerates the projection onto Ω; not in the paper,
            default 10 I₇ (see ``DEFAULT_LAMBDA``).
        a_hat0: â(0), shape (n,); paper [0.1 0.05 0.04 0.03 0.02 0.02 0.02].
        rate_limit: not in the paper: a bound on ``|â̇ᵢ|`` [kg m²/s] (nominal and projection
            rates alike); ``None`` (default): none, the paper's law.
        clip_to_region: not in the paper: clip ``âᵢ`` into ``[η_min,i, η_max,i]`` of this
            step's M after each update; False (default): the paper's law.
        **kwargs: the shared gains (see :class:`InnerController`).
    """

    name = "tac"
    gain_mapping = "transpose"
    #: whether D̄ is applied and adapted (False: :class:`TACNoDbar`, the same code path)
    conditioning = True

    PROJECTIONS = ("fig3", "eq26")

    def __init__(
        self,
        *,
        alpha: float = PAPER_ALPHA,
        L=PAPER_L,
        Lambda=DEFAULT_LAMBDA,
        a_hat0=PAPER_A_HAT0,
        projection: str = "fig3",
        rate_limit: float | None = None,
        clip_to_region: bool = False,
        **kwargs,
    ):
        super().__init__(**kwargs)
        self.projection = projection
        self.alpha = bounded_number(alpha, "alpha")
        self.L = np.diag(diagonal_gain(L, self.n, "L")).copy()
        self.Lambda = np.diag(diagonal_gain(Lambda, self.n, "Lambda")).copy()
        a0 = real_array(a_hat0, "a_hat0", f"{self.n} finite numbers >= 0")
        if a0.shape != (self.n,) or not np.all(np.isfinite(a0)) or np.any(a0 < 0) or np.any(a0 > MAX_GAIN):
            raise InvalidInputError(f"a_hat0 must be {self.n} finite values >= 0 and <= {MAX_GAIN:g} [kg m^2], got {show(a_hat0)}")
        self.a_hat0 = a0.copy()
        #: the bound on |â̇ᵢ| [kg m²/s] (inf: none, the paper)
        self.rate_limit = math.inf if rate_limit is None else bounded_number(rate_limit, "rate_limit")
        self.clip_to_region = flag(clip_to_region, "clip_to_region")
        if self._core is not None:
            self._core.set_tac(self.alpha, self.L, self.Lambda, self._fig3, self.conditioning, self.rate_limit,
                               self.clip_to_region)
            self._a_hat = self._core.a_hat  # a view of the C++ state
        self.a_hat = a0.copy()
        self._i = np.arange(self.n, dtype=float)

    @property
    def projection(self) -> str:
        """``"fig3"`` or ``"eq26"`` (module docstring); may be changed between steps."""
        return self._projection

    @projection.setter
    def projection(self, value: str) -> None:
        if not isinstance(value, str) or value not in self.PROJECTIONS:
            raise InvalidInputError(f"projection must be one of {self.PROJECTIONS}, got {value!r}")
        self._projection = value
        self._fig3 = value == "fig3"
        if getattr(self, "_core", None) is not None:
            self._core.fig3 = self._fig3

    @property
    def a_hat(self) -> np.ndarray:
        """The estimate â, shape (n,). With the compiled backend this array is a view of the C++
        loop's state, updated in place by each step (copy it to keep a value); assigning
        validates and stores a float64 copy (into that state)."""
        return self._a_hat

    @a_hat.setter
    def a_hat(self, value) -> None:
        arr = _state_vector(value, self.n, "a_hat")
        if self._core is not None:
            self._a_hat[:] = arr  # the core's memory
        else:
            self._a_hat = arr

    def reset(self) -> None:
        super().reset()
        self.a_hat = self.a_hat0.copy()

    def bounds(self, sigma_desc: np.ndarray):
        """(β_min, β_max, η_min, η_max) from the eigenvalues of M sorted descending."""
        s1, sn = sigma_desc[0], sigma_desc[-1]
        d_sigma = (sn + s1) / 10.0
        beta_min, beta_max = sn + d_sigma, s1 - d_sigma
        delta = (beta_max - beta_min) / self.n
        eta_max = beta_max - self._i * delta
        eta_min = beta_max - (self._i + 1.0) * delta
        return beta_min, beta_max, eta_min, eta_max

    def adaptation_rate(self, a_hat, nu, eta_min, eta_max):
        """â̇ of eq. 26 and the projection flags (True where pᵢ = 0)."""
        if self.projection == "eq26":
            projected = ((a_hat < eta_min) & (nu <= 0)) | ((a_hat > eta_max) & (nu >= 0))
        else:
            nominal = a_hat + self.Ts * nu
            projected = ((a_hat < eta_min) & (nominal < eta_min)) | ((a_hat > eta_max) & (nominal > eta_max))
        rho = np.sign(eta_min - a_hat)
        rate = np.where(projected, self.L * self.Lambda * rho, nu)
        # a departure, off by default (rate_limit = inf leaves every rate as it is)
        rate = np.minimum(np.maximum(rate, -self.rate_limit), self.rate_limit)
        return rate, projected

    @staticmethod
    def md_condition(sigma: np.ndarray, a_hat: np.ndarray) -> tuple[float, bool]:
        """``(cond(M + D̄), indefinite)`` from the eigenvalues σ of M (descending) and â:
        ``M + D̄ = U (S + diag(â)) Uᵀ`` has the eigenvalues ``σᵢ + âᵢ``; where one is ≤ 0 (or
        NaN) M + D̄ is not positive definite: ``(+inf, True)`` — never a negative ratio."""
        md = sigma + a_hat
        if not np.all(md > 0.0):
            return math.inf, True
        return float(md.max() / md.min()), False

    def _torque(self, q, dq, ref, terms, J_pinv):
        a_x, x_err, x_err_dot = self.task_acceleration(ref, terms, dq, J_pinv)
        J, M = terms.J, terms.M
        dq_r = J_pinv @ (ref.x_c_dot - self.alpha * x_err)
        ddq_r = J_pinv @ (ref.x_c_ddot - self.alpha * x_err_dot - terms.J_dot @ dq)
        sigma, U, info = _dsyevd(M)  # symmetric eigendecomposition (SciPy's LAPACK), ascending
        if info != 0:
            sigma, U = np.linalg.eigh(M)
        sigma, U = sigma[::-1], U[:, ::-1]  # descending
        beta_min, beta_max, eta_min, eta_max = self.bounds(sigma)
        bounds_valid = bool(beta_min < beta_max)
        a_hat = self.a_hat
        proj = U.T @ ddq_r  # Y = U diag(Uᵀ q̈_r): Y â = D̄ q̈_r
        if bounds_valid and self.conditioning:
            conditioning = U @ (a_hat * proj)
            s = dq - dq_r
            nu = -self.L * (proj * (U.T @ s))  # −L Yᵀ s
            rate, projected = self.adaptation_rate(a_hat, nu, eta_min, eta_max)
            a_next = a_hat + self.Ts * rate
            if self.clip_to_region:  # a departure, off by default
                a_next = np.minimum(np.maximum(a_next, eta_min), eta_max)
            self.a_hat = a_next
            cond_md, md_indefinite = self.md_condition(sigma, a_hat)
        else:  # D̄ not applied (collapsed bounds, or TAC without D̄): M + D̄ = M
            conditioning = np.zeros(self.n)
            projected = np.zeros(self.n, dtype=bool)
            cond_md, md_indefinite = float(sigma[0] / sigma[-1]), False
        tau = J.T @ a_x + M @ ddq_r + terms.C @ dq_r + terms.g + conditioning
        diag = {
            "cond_M": float(sigma[0] / sigma[-1]),
            "cond_MD": cond_md,
            "a_hat": a_hat.copy(),
            "beta_min": float(beta_min),
            "beta_max": float(beta_max),
            "projected": projected,
            "bounds_valid": bounds_valid,
            "md_indefinite": md_indefinite,
        }
        return tau, diag

    def _torque_compiled(self, dq, ref, terms):
        out = self._core.step(dq, terms.x_vec, terms.J, terms.J_dot, terms.M, terms.C, terms.g, ref.x_c_vec,
                              ref.x_c_dot, ref.x_c_ddot, ref.wrench_c)
        if out is None:
            return None
        tau, cond_m, cond_md, a_old, beta_min, beta_max, projected, valid, md_indefinite = out
        diag = {
            "cond_M": cond_m,
            "cond_MD": cond_md,
            "a_hat": a_old,
            "beta_min": beta_min,
            "beta_max": beta_max,
            "projected": projected,
            "bounds_valid": valid,
            "md_indefinite": md_indefinite,
        }
        return tau, diag


class TACNoDbar(TAC):
    """TAC without D̄: the ablation of the conditioning term (``"tac_nodbar"``, not in the paper).

    Eq. 24 with ``Y â ≡ 0``: ``u = Jᵀ a_x + M q̈_r + C q̇_r + g`` (task gains of eq. 28, ``q̇_r``,
    ``q̈_r`` with TAC's α), â ≡ 0 and never updated — TAC's own code path (NumPy and C++) with
    the conditioning switched off, not a copy.  The diagnostics are TAC's: ``cond_MD = cond_M``
    (D̄ = 0), ``a_hat`` = 0, ``projected`` all False, ``md_indefinite`` False.  It is not one
    of the paper's other laws: TIDFL (eqs. 20–21) multiplies its whole task-space correction
    by M (``M J⁺ (a_x − J̇ q̇)``) and uses ``C q̇``; TPID (eq. 23) has no model term at all.

    Args:
        alpha: α of ẋ_r, ẍ_r [1/s]; paper 0.5 (TAC's).
        **kwargs: the shared gains (see :class:`InnerController`). TAC's adaptation options
            (L, Λ, â(0), projection, rate_limit, clip_to_region) do not exist here.
    """

    name = "tac_nodbar"
    conditioning = False
    #: TAC's options that are no option of the ablation (it has no adaptation)
    excluded_options = ("L", "Lambda", "a_hat0", "projection", "rate_limit", "clip_to_region")

    def __init__(self, *, alpha: float = PAPER_ALPHA, **kwargs):
        bad = sorted(k for k in kwargs if k in self.excluded_options)
        if bad:
            raise InvalidInputError(f"tac_nodbar has no adaptation: option(s) {', '.join(map(repr, bad))} do not apply")
        n = integer(kwargs.get("n", 7), "n", lo=1, hi=MAX_JOINTS)
        super().__init__(alpha=alpha, a_hat0=np.zeros(n), **kwargs)
