"""Material card sampling and binning into atom types."""
import numpy as np
import pytest
from scipy import stats

from dem.material import bin_atom_types, quantile_bins, sample_grains


def test_samples_follow_the_card_distributions(eglin):
    """KS tests at 1 % on 2e4 draws against the card's own distributions."""
    g = sample_grains(eglin, np.random.default_rng(0), 20_000)
    assert stats.kstest(g["diameter"], eglin.diameter.cdf).pvalue > 0.01
    assert stats.kstest(g["youngs_modulus"], eglin.youngs_modulus.cdf).pvalue > 0.01
    assert stats.kstest(g["friction_angle_deg"], eglin.friction_angle_deg.cdf).pvalue > 0.01
    lo, hi = eglin.friction_angle_deg.low, eglin.friction_angle_deg.high
    assert g["friction_angle_deg"].min() >= lo and g["friction_angle_deg"].max() <= hi
    assert 0.0 < g["survival_draw"].min() and g["survival_draw"].max() < 1.0
    # Table 5.1 scale 0.428 mm: Weibull mean = scale * Gamma(1 + 1/k)
    from math import gamma
    assert g["diameter"].mean() == pytest.approx(0.428e-3 * gamma(1 + 1 / 2.59), rel=0.02)


def test_quantile_bins_are_equal_count_and_keep_the_mean():
    x = np.random.default_rng(1).lognormal(size=1000)
    index, rep = quantile_bins(x, 4)
    counts = np.bincount(index)
    assert counts.tolist() == [250, 250, 250, 250]
    # bins are ordered and each representative lies inside its bin
    for b in range(4):
        assert x[index == b].min() <= rep[b] <= x[index == b].max()
    assert np.all(np.diff(rep) > 0)
    assert np.sum(rep[index]) == pytest.approx(np.sum(x), rel=1e-12)


def test_atom_types_cover_every_combination():
    rng = np.random.default_rng(2)
    e, a = rng.weibull(5.48, 900) * 95.9e9, rng.normal(19.1, 5.7, 900)
    types, youngs, friction = bin_atom_types(e, a, 3, 2)
    assert set(types) == set(range(1, 7))
    assert len(youngs) == len(friction) == 6
    # the stiffest third of the grains get the largest modulus
    stiff = e > np.quantile(e, 2 / 3) + 1.0
    assert np.all(youngs[types[stiff] - 1] == youngs.max())
    assert np.all((friction > 0) & (friction < 1.1))
