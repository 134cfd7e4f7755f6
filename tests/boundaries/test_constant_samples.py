"""A constant sample gives the package's own result or error, never a leaked SciPy warning."""

from __future__ import annotations

import math
import warnings

import pytest
from scipy import stats as st

from dqadmittance.analysis.stats import welch_t_test
from dqadmittance.errors import InvalidInputError


@pytest.mark.parametrize("a, b", [([1.0] * 5, [1, 2, 3, 4, 5]), ([1, 2, 3, 4, 5], [1.0] * 5), ([0.128] * 7, [0.1, 0.2, 0.15])])
def test_welch_with_one_constant_sample_is_the_closed_form_and_silent(a, b):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails the test
        res = welch_t_test(a, b)
    # Independent closed form: the constant sample's variance term is exactly 0, so
    # t = (mean(a) - mean(b)) / sqrt(var(v)/n_v) and the Welch df is n_v - 1.
    varying = b if len(set(a)) == 1 else a
    n = len(varying)
    mean = sum(varying) / n
    var = sum((v - mean) ** 2 for v in varying) / (n - 1)
    se = math.sqrt(var / n)
    t = (sum(a) / len(a) - sum(b) / len(b)) / se
    assert res.statistic == pytest.approx(t, rel=1e-12)
    assert res.df == pytest.approx(n - 1, rel=1e-12)
    assert res.p_value == pytest.approx(2 * st.t.sf(abs(t), n - 1), rel=1e-10)
    half = st.t.ppf(0.975, n - 1) * se
    diff = sum(a) / len(a) - sum(b) / len(b)
    assert res.conf_int == pytest.approx((diff - half, diff + half), rel=1e-10)


def test_welch_r_reference_value():
    # R 4.x: t.test(rep(1, 5), 1:5) -> t = -2.8284, df = 4, p-value = 0.04742,
    # 95 percent confidence interval: -3.96324350 -0.03675650
    res = welch_t_test([1.0] * 5, [1, 2, 3, 4, 5])
    assert res.statistic == pytest.approx(-2.8284271, abs=1e-6)
    assert res.df == pytest.approx(4.0)
    assert res.p_value == pytest.approx(0.04742, abs=5e-6)
    assert res.conf_int == pytest.approx((-3.9632435, -0.0367565), abs=1e-6)


def test_welch_with_both_samples_constant_is_our_error():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInputError, match="essentially constant"):
            welch_t_test([1.0] * 5, [2.0] * 4)
