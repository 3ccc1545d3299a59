"""PSD analysis: mass CDFs, normalized Wasserstein distances, Weibull fits, crushed mass."""

import numpy as np
import pytest
from scipy import integrate, stats

from analysis import psd

# Eglin sand PSD (Table 5.1): Weibull shape and scale (m) of the number distribution.
SHAPE, SCALE = 2.59, 0.428e-3


def test_mass_cdf_closed_form_small_set():
    d = np.array([1.0, 2.0, 3.0]) * 1e-4
    ds, F = psd.mass_cdf(d[::-1])
    total = 1 + 8 + 27
    np.testing.assert_allclose(ds, d)
    np.testing.assert_allclose(F, [1 / total, 9 / total, 1.0], rtol=1e-15)
    np.testing.assert_allclose(psd.mass_cdf(d, at=[0.5e-4, 1e-4, 2.5e-4, 9e-4]),
                               [0.0, 1 / total, 9 / total, 1.0], rtol=1e-15)
    # Explicit masses override d^3.
    np.testing.assert_allclose(psd.mass_cdf(d, masses=[1, 1, 2])[1], [0.25, 0.5, 1.0])
    assert psd.mass_median(d) == pytest.approx(3e-4)  # 27/36 of the mass is the largest grain


def test_mass_cdf_of_weibull_sample_matches_incomplete_gamma():
    rng = np.random.default_rng(1)
    d = stats.weibull_min(SHAPE, scale=SCALE).rvs(200_000, random_state=rng)
    x = np.linspace(0.1e-3, 1.0e-3, 10)
    # d^3-weighted empirical CDF of 2e5 draws: statistical error ~ 2e-3.
    np.testing.assert_allclose(psd.mass_cdf(d, at=x), psd.weibull_mass_cdf(x, SHAPE, SCALE), atol=6e-3)


def test_wasserstein_of_shifted_equal_mass_sets_is_the_shift():
    rng = np.random.default_rng(2)
    d = rng.uniform(0.2e-3, 0.8e-3, 500)
    w = rng.uniform(0.5, 2.0, 500)
    shift = 0.05e-3
    ref = 0.4e-3
    got = psd.wasserstein_percent(d, d + shift, ref, masses_a=w, masses_b=w)
    # Translation: W1 equals the shift exactly (rounding only).
    assert got == pytest.approx(100 * shift / ref, rel=1e-9)


def test_wasserstein_of_scaled_sets_with_d3_weights():
    # B = c A: the d^3 weights normalize to the same fractions, the monotone coupling
    # d -> c d is optimal in 1-D, so W1 = (c - 1) * mass-weighted mean diameter.
    rng = np.random.default_rng(3)
    d = stats.weibull_min(SHAPE, scale=SCALE).rvs(2000, random_state=rng)
    c = 0.8
    mean_mass = np.sum(d ** 4) / np.sum(d ** 3)
    ref = psd.mass_median(d)
    expected = 100 * (1 - c) * mean_mass / ref
    assert psd.wasserstein_percent(d, c * d, ref) == pytest.approx(expected, rel=1e-9)


def test_wasserstein_equals_area_between_mass_cdfs():
    # W1 = integral |F_a - F_b| dx, computed here from the step CDFs independently.
    rng = np.random.default_rng(4)
    a = rng.uniform(0.1e-3, 1e-3, 300)
    b = rng.lognormal(np.log(0.3e-3), 0.5, 400)
    grid = np.sort(np.concatenate([a, b]))
    Fa = psd.mass_cdf(a, at=grid[:-1])
    Fb = psd.mass_cdf(b, at=grid[:-1])
    area = np.sum(np.abs(Fa - Fb) * np.diff(grid))
    assert psd.wasserstein_percent(a, b, 1.0) == pytest.approx(100 * area, rel=1e-9)
    assert psd.wasserstein_percent(a, a, 1.0) == 0.0


def test_weibull_fit_number_recovers_parameters():
    rng = np.random.default_rng(5)
    d = stats.weibull_min(SHAPE, scale=SCALE).rvs(50_000, random_state=rng)
    k, lam = psd.weibull_fit(d)
    # MLE on 5e4 draws: std of shape ~0.4 %, of scale ~0.2 %; 2 % leaves margin.
    assert k == pytest.approx(SHAPE, rel=0.02)
    assert lam == pytest.approx(SCALE, rel=0.02)


def test_weibull_fit_mass_recovers_rosin_rammler_curve():
    # Grains whose mass-passing curve is exactly Rosin–Rammler (k, lambda): equal-mass
    # grains at the quantiles of that CDF.
    k0, lam0 = 1.8, 0.3e-3
    u = (np.arange(2000) + 0.5) / 2000
    d = stats.weibull_min(k0, scale=lam0).ppf(u)
    k, lam = psd.weibull_fit(d, weighting="mass", masses=np.ones_like(d))
    # Mid-step positions reproduce the quantiles exactly: the fit is exact to rounding.
    assert k == pytest.approx(k0, rel=1e-4)
    assert lam == pytest.approx(lam0, rel=1e-4)


def test_weibull_mass_cdf_is_a_cdf_of_the_d3_weighted_density():
    x = 0.5e-3
    # Integrate in units of the scale so that quad sees an O(1) integrand.
    f = stats.weibull_min(SHAPE).pdf
    num, _ = integrate.quad(lambda u: u ** 3 * f(u), 0, x / SCALE)
    den, _ = integrate.quad(lambda u: u ** 3 * f(u), 0, np.inf)
    assert psd.weibull_mass_cdf(x, SHAPE, SCALE) == pytest.approx(num / den, rel=1e-8)


def test_crushed_mass_fraction():
    ids = np.array([10, 11, 12, 13])
    d = np.array([1.0, 2.0, 1.0, 2.0]) * 1e-4
    # Grain 11 (d = 2) broke into fragments with new ids 20..22.
    current = np.array([10, 12, 13, 20, 21, 22])
    assert psd.crushed_mass_fraction(ids, d, current) == pytest.approx(8 / 18, rel=1e-15)
    assert psd.crushed_mass_fraction(ids, d, ids) == 0.0
    assert psd.crushed_mass_fraction(ids, d, np.array([], dtype=int)) == 1.0
    with pytest.raises(ValueError, match="unique"):
        psd.crushed_mass_fraction(np.array([1, 1, 2, 3]), d, current)


def test_psd_input_errors():
    with pytest.raises(ValueError, match="diameters"):
        psd.mass_cdf([])
    with pytest.raises(ValueError, match="diameters"):
        psd.mass_cdf([1e-4, -1e-4])
    with pytest.raises(ValueError, match="reference_diameter"):
        psd.wasserstein_percent([1e-4], [2e-4], 0.0)
    with pytest.raises(ValueError, match="weighting"):
        psd.weibull_fit([1e-4, 2e-4], weighting="volume")
