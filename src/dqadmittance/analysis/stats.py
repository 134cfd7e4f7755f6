"""Statistical tests that reproduce R's results digit for digit.

Each public function names the R function it reproduces and is checked against R's own
printed output (``tests/analysis/data/r_reference_cases.json``):

* :func:`fligner_killeen` -- ``fligner.test`` (Fligner-Killeen:med test of homogeneity of
  variances).
* :func:`welch_t_test` -- ``t.test(a, b)`` with its defaults (Welch, two-sided, 95 %).
* :func:`pairwise_welch` -- ``pairwise.t.test(x, g, pool.sd = FALSE)``.
* :func:`power_t_test_power` and :func:`sample_size` -- ``power.t.test(type = "two.sample",
  strict = FALSE)`` solved for ``power`` and for ``n``.

Inputs are checked at the boundary: a bad argument raises
:class:`dqadmittance.errors.InvalidInputError` naming the argument and what is allowed; no
function returns NaN.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, special
from scipy import stats as _st

from dqadmittance.errors import InvalidInputError

__all__ = [
    "PairwiseResult",
    "paired_t_power",
    "TestResult",
    "fligner_killeen",
    "pairwise_welch",
    "power_t_test_power",
    "sample_size",
    "welch_t_test",
]

_DBL_EPSILON = float(np.finfo(float).eps)
_DBL_MAX = float(np.finfo(float).max)
#: :func:`welch_t_test` rescales samples whose largest magnitude exceeds this (squares and
#: sums of squares would otherwise overflow).
_RESCALE_ABOVE = 2.0**500
#: R's default ``tol`` of ``uniroot`` and ``power.t.test``: ``.Machine$double.eps^0.25``.
R_UNIROOT_TOL = _DBL_EPSILON**0.25

Alternative = Literal["two-sided", "one-sided"]
PAdjust = Literal["bonferroni", "holm", "none"]


@dataclass(frozen=True)
class TestResult:
    """Result of a hypothesis test, the fields of R's ``htest`` object that we use.

    Attributes:
        statistic: test statistic (chi-squared for Fligner-Killeen, t for Welch).
        df: degrees of freedom of the reference distribution.
        p_value: p-value, in [0, 1].
        method: R's ``method`` string, e.g. ``"Welch Two Sample t-test"``.
        alternative: alternative hypothesis, R's spelling (``"two.sided"``).
        conf_int: confidence interval for the location parameter, if the test has one.
        conf_level: confidence level of ``conf_int``.
        estimates: point estimates (for Welch: the two sample means, ``a`` first).
    """

    __test__ = False  # not a pytest test class despite its name

    statistic: float
    df: float
    p_value: float
    method: str
    alternative: str = "two.sided"
    conf_int: tuple[float, float] | None = None
    conf_level: float | None = None
    estimates: tuple[float, ...] | None = None


@dataclass(frozen=True)
class PairwiseResult:
    """Adjusted p-values of all pairwise comparisons, laid out like R's ``pairwise.htest``.

    R's matrix has one row per group but the first and one column per group but the last;
    cell ``(row, col)`` compares ``row`` with ``col`` and only cells on or below the diagonal
    (``row`` after ``col`` in the group order) are defined.

    Attributes:
        method: R's ``method`` string.
        p_adjust: the p-value adjustment used.
        row_names: group names of the rows (all groups but the first).
        col_names: group names of the columns (all groups but the last).
        p_values: adjusted p-value per defined cell, keyed ``(row, col)``, e.g.
            ``("Jun", "May")``.
    """

    method: str
    p_adjust: str
    row_names: tuple[str, ...]
    col_names: tuple[str, ...]
    p_values: Mapping[tuple[str, str], float] = field(default_factory=dict)

    @property
    def matrix(self) -> np.ma.MaskedArray:
        """The ``(k-1) x (k-1)`` matrix; the cells that R leaves ``NA`` are masked."""
        k = len(self.row_names)
        data = np.zeros((k, k))
        mask = np.ones((k, k), dtype=bool)
        for (r, c), p in self.p_values.items():
            i, j = self.row_names.index(r), self.col_names.index(c)
            data[i, j] = p
            mask[i, j] = False
        return np.ma.MaskedArray(data, mask=mask)


# --------------------------------------------------------------------------------------
# validation helpers


def _sample(x: ArrayLike, name: str, *, drop_missing: bool = False) -> np.ndarray:
    """Return ``x`` as a 1-D float array of at least 2 finite values, or raise."""
    try:
        arr = np.asarray(
            [np.nan if v is None else v for v in np.ravel(np.asarray(x, dtype=object))],
            dtype=float,
        )
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a sequence of real numbers: {exc}") from exc
    if np.ndim(x) > 1:
        raise InvalidInputError(f"{name} must be one-dimensional, got shape {np.shape(x)}")
    if drop_missing:
        arr = arr[~np.isnan(arr)]
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)]
        raise InvalidInputError(f"{name} must contain only finite values, got {bad.tolist()}")
    if arr.size < 2:
        raise InvalidInputError(
            f"{name} must have at least 2 observations, got {arr.size}"
        )
    return arr


def _open_unit(value: float, name: str) -> float:
    v = _real(value, name)
    if not 0.0 < v < 1.0:
        raise InvalidInputError(f"{name} must be in the open interval (0, 1), got {value!r}")
    return v


def _positive(value: float, name: str) -> float:
    v = _real(value, name)
    if not v > 0.0:
        raise InvalidInputError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _real(value: float, name: str) -> float:
    if isinstance(value, bool):
        raise InvalidInputError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(v):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    return v


def _tside(alternative: str) -> int:
    sides = {"two-sided": 2, "two.sided": 2, "one-sided": 1, "one.sided": 1}
    if alternative not in sides:
        raise InvalidInputError(
            f"alternative must be 'two-sided' or 'one-sided', got {alternative!r}"
        )
    return sides[alternative]


def _finite_result(value: float, what: str) -> float:
    v = float(value)
    if not math.isfinite(v):  # pragma: no cover - guarded by the input checks
        raise InvalidInputError(f"{what} is undefined for these data (got {v})")
    return v


# --------------------------------------------------------------------------------------
# tests


def fligner_killeen(*groups: ArrayLike) -> TestResult:
    """Fligner-Killeen (median-centred) test of homogeneity of variances.

    Reproduces R's ``fligner.test(x, g)`` ("Fligner-Killeen:med"): each group is centred
    on its median, the absolute deviations are ranked over all groups and turned into
    normal scores ``qnorm((1 + rank / (n + 1)) / 2)``, and the statistic is referred to a
    chi-squared distribution with ``k - 1`` degrees of freedom. Computed with
    ``scipy.stats.fligner(..., center="median")``, which uses the same formula.

    Args:
        *groups: two or more samples, each with at least 2 finite observations.

    Returns:
        The chi-squared statistic, ``df = k - 1`` and the p-value.

    Raises:
        InvalidInputError: fewer than 2 groups, a group with fewer than 2 observations or
            a non-finite value, or all observations equal to their group median (the
            scores then have zero variance and the statistic is undefined).
    """
    if len(groups) < 2:
        raise InvalidInputError(f"groups must be at least 2 samples, got {len(groups)}")
    samples = [_sample(g, f"groups[{i}]") for i, g in enumerate(groups)]
    deviations = np.concatenate([np.abs(s - np.median(s)) for s in samples])
    if np.ptp(deviations) == 0.0:
        raise InvalidInputError(
            "groups: all absolute deviations from the group medians are equal, so the "
            "Fligner-Killeen statistic is undefined (zero variance of the scores)"
        )
    res = _st.fligner(*samples, center="median")
    return TestResult(
        statistic=_finite_result(res.statistic, "Fligner-Killeen statistic"),
        df=float(len(samples) - 1),
        p_value=_finite_result(res.pvalue, "Fligner-Killeen p-value"),
        method="Fligner-Killeen test of homogeneity of variances",
    )


def welch_t_test(a: ArrayLike, b: ArrayLike) -> TestResult:
    """Welch two-sample t-test, two-sided, with a 95 % confidence interval.

    Reproduces R's ``t.test(a, b)`` with its defaults (``var.equal = FALSE``,
    ``alternative = "two.sided"``, ``mu = 0``, ``conf.level = 0.95``): the statistic
    ``(mean(a) - mean(b)) / sqrt(var(a)/na + var(b)/nb)``, the Welch-Satterthwaite degrees
    of freedom, the p-value, the confidence interval of ``mean(a) - mean(b)`` and the two
    means. Computed with ``scipy.stats.ttest_ind(a, b, equal_var=False)``.

    Args:
        a: first sample (R's ``x``), at least 2 finite observations.
        b: second sample (R's ``y``), at least 2 finite observations.

    Returns:
        statistic, df, p_value, conf_int and ``estimates = (mean(a), mean(b))``.

    Raises:
        InvalidInputError: a sample with fewer than 2 observations or a non-finite value,
            both samples (essentially) constant, where R stops with "data are
            essentially constant", or a confidence interval beyond the floating-point range.

    Samples with values beyond ``2**500`` in magnitude are divided by a power of two before
    the test (exact; t, df and p are scale-invariant) and the interval and means are scaled
    back, so values near ``±1e308`` give the correct finite result where R's variances
    overflow.
    """
    x = _sample(a, "a")
    y = _sample(b, "b")
    # Values near the float limit overflow the variances (R then returns p = NA / Inf CI).
    # The test is invariant to a common scale: divide both samples by a power of two (exact
    # in floating point), test, and scale the interval and the means back.
    exp2 = 0
    big = max(float(np.max(np.abs(x))), float(np.max(np.abs(y))))
    if big > _RESCALE_ABOVE:
        exp2 = math.frexp(big)[1]
        x, y = np.ldexp(x, -exp2), np.ldexp(y, -exp2)
    mx, my = float(np.mean(x)), float(np.mean(y))
    stderr = math.sqrt(np.var(x, ddof=1) / x.size + np.var(y, ddof=1) / y.size)
    # R: if(stderr < 10 *.Machine$double.eps * max(abs(mx), abs(my))) stop(...)
    if stderr == 0.0 or stderr < 10 * _DBL_EPSILON * max(abs(mx), abs(my)):
        raise InvalidInputError(
            "a, b: data are essentially constant (both samples have zero variance); "
            "the Welch t-test needs variation in at least one sample"
        )
    with warnings.catch_warnings():
        if np.ptp(x) == 0.0 or np.ptp(y) == 0.0:
            # One sample is exactly constant: its variance term is exactly 0 (as in R), and
            # SciPy's "precision loss in moment calculation" warning about it is spurious.
            warnings.filterwarnings("ignore", message="Precision loss occurred", category=RuntimeWarning)
        res = _st.ttest_ind(x, y, equal_var=False)
    ci = res.confidence_interval(confidence_level=0.95)
    with np.errstate(over="ignore"):
        lo, hi = float(np.ldexp(ci.low, exp2)), float(np.ldexp(ci.high, exp2))
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InvalidInputError(
            "a, b: the 95 % confidence interval of mean(a) - mean(b) exceeds the floating-point "
            f"range (values up to {big:.3g}); rescale the data"
        )
    return TestResult(
        statistic=_finite_result(res.statistic, "Welch t statistic"),
        df=_finite_result(res.df, "Welch df"),
        p_value=_finite_result(res.pvalue, "Welch p-value"),
        method="Welch Two Sample t-test",
        alternative="two.sided",
        conf_int=(lo, hi),
        conf_level=0.95,
        estimates=(math.ldexp(mx, exp2), math.ldexp(my, exp2)),
    )


def _p_adjust(p: Sequence[float], method: str) -> list[float]:
    """R's ``p.adjust(p, method)`` for ``"bonferroni"``, ``"holm"`` and ``"none"``."""
    arr = np.asarray(p, dtype=float)
    n = arr.size
    if method == "none":
        return arr.tolist()
    if method == "bonferroni":
        return np.minimum(1.0, n * arr).tolist()
    # holm: pmin(1, cummax((n - i + 1) * p[o]))[ro]
    order = np.argsort(arr, kind="stable")
    adjusted = np.minimum(1.0, np.maximum.accumulate((n - np.arange(n)) * arr[order]))
    out = np.empty(n)
    out[order] = adjusted
    return out.tolist()


def pairwise_welch(
    groups: Mapping[str, ArrayLike], p_adjust: PAdjust = "bonferroni"
) -> PairwiseResult:
    """Pairwise Welch t-tests between all groups, with adjusted p-values.

    Reproduces R's ``pairwise.t.test(x, g, pool.sd = FALSE, p.adjust.method = p_adjust)``:
    one :func:`welch_t_test` per pair (R's ``t.test(xi, xj)`` with ``i`` after ``j`` in
    the group order), then ``p.adjust`` over all ``k (k - 1) / 2`` p-values. Missing values
    (``None`` or NaN) are dropped from each group first, as ``t.test`` does with ``NA``.
    Note that R's default adjustment is ``"holm"``; here the default is ``"bonferroni"``.

    Args:
        groups: at least 2 groups, name -> sample, in R's level order. Each group needs at
            least 2 non-missing observations; infinite values are rejected.
        p_adjust: ``"bonferroni"``, ``"holm"`` or ``"none"``.

    Returns:
        The adjusted p-values, keyed ``(later group, earlier group)``.

    Raises:
        InvalidInputError: fewer than 2 groups, two labels equal after ``str()`` (e.g. ``1``
            and ``"1"``), a group with fewer than 2 observations or an infinite value, a pair
            whose samples are both constant, or an unknown ``p_adjust``.
    """
    methods = ("bonferroni", "holm", "none")
    if p_adjust not in methods:
        raise InvalidInputError(f"p_adjust must be one of {methods}, got {p_adjust!r}")
    if not isinstance(groups, Mapping):
        raise InvalidInputError("groups must be a mapping of group name -> sample")
    if len(groups) < 2:
        raise InvalidInputError(f"groups must have at least 2 groups, got {len(groups)}")
    names = [str(k) for k in groups]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InvalidInputError(
            f"groups: labels {[k for k in groups if str(k) in dup]!r} collide after str() ({dup}); "
            "give every group a distinct name"
        )
    samples = {
        name: _sample(v, f"groups[{name!r}]", drop_missing=True)
        for name, v in zip(names, groups.values(), strict=True)
    }
    cells: list[tuple[str, str]] = []
    raw: list[float] = []
    for j in range(len(names) - 1):  # R fills column-wise; p.adjust is order-free
        for i in range(j + 1, len(names)):
            cells.append((names[i], names[j]))
            raw.append(welch_t_test(samples[names[i]], samples[names[j]]).p_value)
    adjusted = _p_adjust(raw, p_adjust)
    return PairwiseResult(
        method="t tests with non-pooled SD",
        p_adjust=p_adjust,
        row_names=tuple(names[1:]),
        col_names=tuple(names[:-1]),
        p_values=dict(zip(cells, adjusted, strict=True)),
    )


# --------------------------------------------------------------------------------------
# power.t.test
#
# R evaluates, for the two-sample case with strict = FALSE,
#     nu <- pmax(1e-7, n - 1) * 2
#     pt(qt(sig.level/tside, nu, lower.tail = FALSE), nu,
#        ncp = sqrt(n/2) * delta/sd, lower.tail = FALSE)
# i.e. only the upper rejection region. The helpers below follow R's nmath code paths
# where SciPy's differ: qt() for nu < 1 (SciPy's t quantile is wrong for tiny nu) and
# pnt()'s normal approximation for huge df or ncp.


def _pt_central(x: float, n: float) -> float:
    """R's ``pt(x, n)`` (lower tail) for the central t, as in nmath/pt.c."""
    if math.isinf(x):
        return 1.0 if x > 0 else 0.0
    nx = 1.0 + (x / n) * x
    if nx > 1e100:  # x*x > 1e100 * n: asymptotic tail
        lval = (
            -0.5 * n * (2.0 * math.log(abs(x)) - math.log(n))
            - float(special.betaln(0.5 * n, 0.5))
            - math.log(0.5 * n)
        )
        val = math.exp(lval)
    elif n > x * x:
        val = float(special.betaincc(0.5, n / 2.0, x * x / (n + x * x)))
    else:
        val = float(special.betainc(n / 2.0, 0.5, 1.0 / nx))
    val /= 2.0  # upper tail of |x|
    return 1.0 - val if x > 0 else val


def _qt_upper(p: float, nu: float) -> float:
    """R's ``qt(p, nu, lower.tail = FALSE)``; ``inf`` where R returns ``Inf``."""
    if nu >= 1.0:
        return float(_st.t.isf(p, nu))
    # nmath/qt.c, branch ndf < 1: bracket by doubling, then bisection.
    accu, eps = 1e-13, 1e-11
    p = 1.0 - p
    if p > 1.0 - _DBL_EPSILON:
        return math.inf
    pp = min(1.0 - _DBL_EPSILON, p * (1.0 + eps))
    ux = 1.0
    while ux < _DBL_MAX and _pt_central(ux, nu) < pp:
        ux *= 2.0
    pp = p * (1.0 - eps)
    lx = -1.0
    while lx > -_DBL_MAX and _pt_central(lx, nu) > pp:
        lx *= 2.0
    for _ in range(1000):
        nx = 0.5 * (lx + ux)
        if _pt_central(nx, nu) > p:
            ux = nx
        else:
            lx = nx
        if not math.isfinite(nx):  # R: (Inf - lx) / Inf is NaN, the loop ends
            break
        if nx != 0.0 and (ux - lx) / abs(nx) <= accu:  # C: x / 0 is Inf > accu
            break
    return 0.5 * (lx + ux)


def _pnorm(x: float, mu: float, sigma: float, lower_tail: bool) -> float:
    """R's ``pnorm(x, mu, sigma, lower_tail)`` for ``sigma > 0``, including its handling
    of infinite arguments (nmath/pnorm.c)."""
    if not math.isfinite(x) and x == mu:  # pragma: no cover - not reached from _power
        raise InvalidInputError("pnorm is undefined for x = mu = +-Inf")
    z = (x - mu) / sigma  # sigma >= 1 here; inf / inf gives NaN, as in C
    if not math.isfinite(z):
        below = x < mu
        return (0.0 if below else 1.0) if lower_tail else (1.0 if below else 0.0)
    return float(_st.norm.cdf(z) if lower_tail else _st.norm.sf(z))


def _pnt_upper(t: float, df: float, ncp: float) -> float:
    """R's ``pt(t, df, ncp, lower.tail = FALSE)`` for ``ncp >= 0`` (nmath/pnt.c)."""
    if not math.isfinite(t):
        return 0.0 if t > 0 else 1.0
    if t >= 0.0:
        negdel, tt, dl = False, t, ncp
    else:
        if ncp > 40.0:  # pt(t < 0, ncp > 40) <= Phi(-ncp): R returns exactly 0 (lower)
            return 1.0
        negdel, tt, dl = True, -t, -ncp
    # Abramowitz & Stegun 26.7.10 for df > 4e5 or ncp > ~37.62, as R does
    if df > 4e5 or dl * dl > 2.0 * math.log(2.0) * 1021.0:
        s = 1.0 / (4.0 * df)
        return _pnorm(tt * (1.0 - s), dl, math.sqrt(1.0 + tt * tt * 2.0 * s), negdel)
    p = float(_st.nct.sf(t, df, ncp))
    if not math.isfinite(p):  # pragma: no cover - SciPy's nct is finite in this range
        raise InvalidInputError(f"power: noncentral t undefined at t={t}, df={df}, ncp={ncp}")
    return min(1.0, max(0.0, p))


def _power(n: float, delta: float, sd: float, alpha: float, tside: int) -> float:
    nu = max(1e-7, n - 1.0) * 2.0
    return _pnt_upper(_qt_upper(alpha / tside, nu), nu, math.sqrt(n / 2.0) * delta / sd)


def power_t_test_power(
    n: float,
    delta: float,
    sd: float,
    alpha: float,
    alternative: Alternative = "two-sided",
) -> float:
    """Power of the two-sample t-test with ``n`` observations per group.

    Reproduces ``power.t.test(n = n, delta = delta, sd = sd, sig.level = alpha,
    type = "two.sample", alternative = ..., strict = FALSE)$power``: the probability that
    the noncentral t (``df = 2 (n - 1)``, ``ncp = sqrt(n / 2) * delta / sd``) exceeds
    ``qt(1 - alpha / 2, df)`` (two-sided) or ``qt(1 - alpha, df)`` (one-sided). With
    ``strict = FALSE`` R counts only this upper tail, also for the two-sided test.

    Args:
        n: observations per group, finite and > 1 (R allows non-integer n).
        delta: true difference in means, > 0.
        sd: common standard deviation, > 0.
        alpha: significance level, in (0, 1).
        alternative: ``"two-sided"`` or ``"one-sided"``.

    Returns:
        The power, in [0, 1].

    Raises:
        InvalidInputError: an argument outside the stated range.
    """
    n_ = _real(n, "n")
    if not n_ > 1.0:
        raise InvalidInputError(f"n must be finite and > 1, got {n!r}")
    return _power(
        n_,
        _positive(delta, "delta"),
        _positive(sd, "sd"),
        _open_unit(alpha, "alpha"),
        _tside(alternative),
    )



def paired_t_power(n: float, dz: float, alpha: float) -> float:
    """Power of the two-sided one-sample (paired) t-test on ``n`` pairs for the standardised
    effect ``dz`` = mean / sd of the per-pair differences: with ``df = n − 1``,
    ``ncp = sqrt(n) dz`` and ``c = t_{1 − alpha/2, df}``, ``P(T' > c) + P(T' < −c)`` for the
    noncentral t ``T'`` (both tails, as statsmodels' ``TTestPower``; SciPy's ``nct``).

    Raises:
        InvalidInputError: ``n`` not finite and > 1, ``dz`` not finite, ``alpha`` not in (0, 1).
    """
    from scipy.stats import nct, t as student_t

    n_ = _real(n, "n")
    if not n_ > 1.0:
        raise InvalidInputError(f"n must be finite and > 1, got {n!r}")
    d = _real(dz, "dz")
    a = _open_unit(alpha, "alpha")
    df = n_ - 1.0
    c = float(student_t.ppf(1.0 - a / 2.0, df))
    ncp = math.sqrt(n_) * d
    return float(min(1.0, nct.sf(c, df, ncp) + nct.cdf(-c, df, ncp)))


def _uniroot_upx(
    f: Callable[[float], float], lower: float, upper: float, tol: float, maxiter: int = 1000
) -> float:
    """R's ``uniroot(f, c(lower, upper), tol = tol, extendInt = "upX")$root``.

    The interval is widened exactly as R does (step ``0.01 * max(1e-4, |end|)``, doubling),
    then the root is found with :func:`scipy.optimize.brentq`, whose iteration is R's
    ``zeroin`` with stopping rule ``|c - b| / 2 <= 2 eps |b| + tol / 2`` when called with
    ``xtol = tol`` and ``rtol = 4 eps``.
    """
    f_lower, f_upper = f(lower), f(upper)
    it = 0
    delta = 0.01 * max(1e-4, abs(lower))
    while f_lower > 0.0:
        it += 1
        lower -= delta
        f_lower = f(lower)
        delta *= 2.0
    delta = 0.01 * max(1e-4, abs(upper))
    while f_upper < 0.0:
        it += 1
        if it > maxiter or not math.isfinite(upper + delta):
            raise InvalidInputError(
                "power: no sample size up to the numeric limit reaches the requested power"
            )
        upper += delta
        f_upper = f(upper)
        delta *= 2.0
    if f_lower == 0.0:
        return lower
    if f_upper == 0.0:
        return upper
    root = optimize.brentq(
        f, lower, upper, xtol=tol, rtol=4.0 * _DBL_EPSILON, maxiter=maxiter
    )
    return float(root)


def sample_size(
    delta: float,
    sd: float,
    alpha: float,
    power: float,
    *,
    alternative: Alternative = "two-sided",
    tol: float = R_UNIROOT_TOL,
) -> float:
    """Per-group sample size of the two-sample t-test for a target power.

    Returns the ``n`` of R's ``power.t.test(delta = delta, sd = sd, sig.level = alpha,
    power = power, type = "two.sample", alternative = ..., strict = FALSE, tol = tol)``:
    the root of :func:`power_t_test_power` ``- power``, searched like R's
    ``uniroot(..., c(2, 1e7), extendInt = "upX")`` (the interval is widened when needed)
    and solved with :func:`scipy.optimize.brentq` at R's tolerance, so the result equals
    R's to about 1e-12 relative, not just to ``tol``.

    The two-sided power counts only the upper tail (``strict = FALSE``), so this ``n`` is
    slightly larger than what ``statsmodels``' ``TTestIndPower`` (both tails) returns.

    Note:
        As in R, the result is not rounded up and may be below 2. In that region R's power
        function (``df = 2 (n - 1)`` below 2, huge quantiles) is erratic, and R's root can
        be a jump of that function rather than a point where the power equals ``power``;
        this function returns the same value as R there too.

    Args:
        delta: true difference in means, > 0.
        sd: common standard deviation, > 0.
        alpha: significance level, in (0, 1).
        power: target power, in (0, 1).
        alternative: ``"two-sided"`` (critical value ``qt(1 - alpha/2)``) or
            ``"one-sided"`` (``qt(1 - alpha)``).
        tol: absolute tolerance of the root finder, > 0; R's default
            ``.Machine$double.eps^0.25``.

    Returns:
        The (non-integer) number of observations per group.

    Raises:
        InvalidInputError: an argument outside the stated range, or no finite n reaches
            the target power.
    """
    d = _positive(delta, "delta")
    s = _positive(sd, "sd")
    a = _open_unit(alpha, "alpha")
    target = _open_unit(power, "power")
    tside = _tside(alternative)
    tol_ = _positive(tol, "tol")
    return _uniroot_upx(lambda n: _power(n, d, s, a, tside) - target, 2.0, 1e7, tol_)
