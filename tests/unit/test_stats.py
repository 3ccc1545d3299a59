"""Tests of analysis.stats: Grubbs filter (eqs. 3.64-3.67), Weibull fit, bootstrap ratio CI."""

import numpy as np
import pytest
from scipy import stats as st

from analysis.stats import (
    bootstrap_ratio_ci,
    grubbs_critical,
    grubbs_filter,
    grubbs_statistic,
    weibull_fit,
)


def _gc_direct(n, alpha):
    # Eq. 3.67 written out independently of the module.
    t = st.t.ppf(1 - alpha / (2 * n), n - 2)
    return (n - 1) / np.sqrt(n) * np.sqrt(t**2 / (n - 2 + t**2))


def _g_direct(x):
    return np.max(np.abs(x - x.mean())) / x.std(ddof=1)


# Published critical values of the two-sided Grubbs test, 3 decimals (Grubbs, Technometrics 11,
# 1969, Table 1; the same columns as ASTM E178's two-sided 5 % and 1 % levels).
GRUBBS_TABLE = {
    0.05: {3: 1.155, 4: 1.481, 5: 1.715, 6: 1.887, 7: 2.020, 8: 2.126, 9: 2.215, 10: 2.290, 15: 2.549,
           20: 2.709, 25: 2.822, 30: 2.908, 40: 3.036, 50: 3.128, 100: 3.383},
    0.01: {3: 1.155, 4: 1.496, 5: 1.764, 6: 1.973, 7: 2.139, 8: 2.274, 9: 2.387, 10: 2.482, 15: 2.806,
           20: 3.001, 25: 3.135, 30: 3.236},
}


@pytest.mark.parametrize("alpha", sorted(GRUBBS_TABLE))
def test_critical_value_against_published_table(alpha):
    for n, g_table in GRUBBS_TABLE[alpha].items():
        # 1.5e-3: the table's rounding (5e-4) plus the gap between eq. 3.67 (a Bonferroni-type
        # bound) and the exact distribution the tables were computed from (below 1e-3 here)
        assert grubbs_critical(n, alpha) == pytest.approx(g_table, abs=1.5e-3), (n, alpha)


@pytest.mark.parametrize("n", [3, 10, 100])
def test_critical_value_below_the_largest_possible_statistic(n):
    # No sample of n values has G above (n-1)/sqrt(n) (Samuelson's inequality), reached by one
    # value against n-1 equal ones; G_c rises towards it as alpha -> 0 and falls with alpha.
    g_max = (n - 1) / np.sqrt(n)
    assert grubbs_statistic(np.r_[np.zeros(n - 1), 1.0])[0] == pytest.approx(g_max, rel=1e-12)
    levels = [0.2, 0.05, 0.01, 1e-4, 1e-8]
    g = [grubbs_critical(n, a) for a in levels]
    assert np.all(np.diff(g) > 0) and g[-1] <= g_max * (1 + 1e-15)
    if n <= 10:   # the approach is slow in n: at alpha = 1e-8 it is within 1 % only for small samples
        assert g_max - g[-1] < 0.01 * g_max


def test_planted_outliers_removed_and_decision_matches_direct_computation():
    rng = np.random.default_rng(1)
    x = rng.normal(10.0, 1.0, 25)
    x = np.append(x, [30.0, -12.0])  # two gross outliers, > 20 sigma away
    keep = grubbs_filter(x, alpha=0.05)
    assert not keep[-1] and not keep[-2]
    # Replay the iteration by hand and require the same decisions at each step.
    kept = np.ones(x.size, bool)
    while kept.sum() >= 3:
        y = x[kept]
        if _g_direct(y) > _gc_direct(y.size, 0.05):
            kept[np.flatnonzero(kept)[np.argmax(np.abs(y - y.mean()))]] = False
        else:
            break
    np.testing.assert_array_equal(keep, kept)
    # What remains does not fail the test any more.
    y = x[keep]
    assert _g_direct(y) <= _gc_direct(y.size, 0.05)


def test_single_planted_outlier_at_threshold():
    # Put one value just above and just below the critical distance: decision flips.
    rng = np.random.default_rng(2)
    base = rng.normal(0.0, 1.0, 19)
    base = (base - base.mean()) / base.std(ddof=1)
    n = 20
    gc = _gc_direct(n, 0.05)
    # For base with mean 0, s=1 (ddof=1) over 19 values, adding value v gives
    # G(v) = |v - v/n| / s_n(v) with s_n^2 = (18 + v^2 - v^2/n)/(n-1); solve G=gc for v.
    def g_of(v):
        y = np.append(base, v)
        return _g_direct(y), np.argmax(np.abs(y - y.mean())) == n - 1

    lo, hi = 1.0, 50.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        (lo, hi) = (mid, hi) if g_of(mid)[0] < gc else (lo, mid)
    v_c = 0.5 * (lo + hi)
    assert g_of(v_c * 1.01)[1]
    assert not grubbs_filter(np.append(base, v_c * 1.01))[-1]
    assert grubbs_filter(np.append(base, v_c * 0.99)).all()


def test_clean_normal_samples_rejected_at_nominal_rate():
    rng = np.random.default_rng(3)
    trials, n, alpha = 2000, 30, 0.05
    any_removed = sum(not grubbs_filter(rng.normal(size=n), alpha).all() for _ in range(trials))
    frac = any_removed / trials
    # Under H0 the first pass rejects with probability alpha (slightly less: eq. 3.67 is a
    # Bonferroni-type bound); 4 binomial standard deviations of 2000 trials ~ 0.0195.
    sd = np.sqrt(alpha * (1 - alpha) / trials)
    assert abs(frac - alpha) < 4 * sd, frac


def test_grubbs_small_and_degenerate_inputs():
    assert grubbs_filter([]).shape == (0,)
    assert grubbs_filter([1.0, 100.0]).all()  # n < 3: undefined, keep all
    assert grubbs_filter([5.0, 5.0, 5.0, 5.0]).all()  # zero spread: no outlier
    assert grubbs_statistic([5.0, 5.0, 5.0])[0] == 0.0
    with pytest.raises(ValueError, match="finite"):
        grubbs_filter([1.0, np.nan, 2.0, 3.0])
    with pytest.raises(ValueError, match="alpha"):
        grubbs_filter([1.0, 2.0, 3.0], alpha=1.5)
    with pytest.raises(ValueError, match="1-D"):
        grubbs_filter(np.ones((3, 3)))


@pytest.mark.parametrize("shape,scale", [(2.59, 0.428e-3), (5.48, 95.9e9), (1.2, 3.0)])
def test_weibull_fit_recovers_parameters(shape, scale):
    rng = np.random.default_rng(4)
    x = st.weibull_min(shape, scale=scale).rvs(1000, random_state=rng)
    fit = weibull_fit(x)
    # Issue tolerance: 5 % at 1000 draws (MLE standard error of the shape ~ 2.5 %).
    assert fit.shape == pytest.approx(shape, rel=0.05)
    assert fit.scale == pytest.approx(scale, rel=0.05)
    # Data drawn from the family: KS should not reject.
    assert fit.ks_pvalue > 0.01
    assert fit.n == 1000


def test_weibull_gof_detects_wrong_family():
    rng = np.random.default_rng(5)
    # Bimodal positive data are not Weibull: the KS statistic is large and p tiny.
    x = np.concatenate([rng.normal(1.0, 0.05, 500), rng.normal(3.0, 0.05, 500)])
    fit = weibull_fit(x)
    assert fit.ks_pvalue < 1e-6


def test_weibull_bad_input():
    with pytest.raises(ValueError, match="positive"):
        weibull_fit([1.0, -2.0, 3.0])
    with pytest.raises(ValueError, match="at least 3"):
        weibull_fit([1.0, 2.0])
    with pytest.raises(ValueError, match="equal"):
        weibull_fit([2.0, 2.0, 2.0])


def test_bootstrap_ratio_point_and_determinism():
    rng = np.random.default_rng(6)
    u, lo = rng.normal(12.0, 1.0, 40), rng.normal(10.0, 1.0, 35)
    a = bootstrap_ratio_ci(u, lo, n_boot=1000, seed=7)
    b = bootstrap_ratio_ci(u, lo, n_boot=1000, seed=7)
    assert a == b
    assert a.ratio == pytest.approx(u.mean() / lo.mean(), rel=1e-15)
    assert a.low < a.ratio < a.high
    assert (a.n_upper, a.n_lower) == (40, 35)


def test_bootstrap_ratio_coverage():
    # Coverage of the true ratio 1.2 over 300 repeated experiments should be near 95 %.
    # Percentile bootstrap at n=30 under-covers slightly; binomial sd at 300 is 0.013, so
    # accept [0.89, 0.99].
    rng = np.random.default_rng(8)
    hits = 0
    for _ in range(300):
        u, lo = rng.normal(12.0, 2.0, 30), rng.normal(10.0, 2.0, 30)
        ci = bootstrap_ratio_ci(u, lo, n_boot=400, seed=rng)
        hits += ci.low <= 1.2 <= ci.high
    assert 0.89 <= hits / 300 <= 0.99


def test_bootstrap_paired_narrower_for_correlated_samples():
    rng = np.random.default_rng(9)
    common = rng.normal(10.0, 2.0, 50)  # realization-to-realization scatter shared by both
    u = 1.1 * common + rng.normal(0, 0.05, 50)
    lo = common + rng.normal(0, 0.05, 50)
    w_ind = np.subtract(*bootstrap_ratio_ci(u, lo, 1000, 0)[2:0:-1])
    w_pair = np.subtract(*bootstrap_ratio_ci(u, lo, 1000, 0, paired=True)[2:0:-1])
    assert w_pair < 0.2 * w_ind
    with pytest.raises(ValueError, match="paired"):
        bootstrap_ratio_ci(u, lo[:-1], 1000, 0, paired=True)
    with pytest.raises(ValueError, match="zero"):
        bootstrap_ratio_ci(u, np.zeros(5), 1000, 0)
