"""Weibull grain strengths (eqs. 3.30–3.33) and the Brazilian criterion (eq. 3.34)."""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from dem import crushing

# Eglin sand material card (Table 5.1): characteristic stress, reference diameter, modulus.
SIGMA0 = 36e6
D0 = 1.36e-3
M = 2.5


# ------------------------------------------------------------------------ strengths
def test_strength_sample_matches_survival_function_ks():
    rng = np.random.default_rng(20261214)
    d = 0.428e-3
    p = crushing.draw_survival_probabilities(rng, 100_000)
    sigma = crushing.weibull_strength(d, p, SIGMA0, D0, M)

    def cdf(s):
        return 1.0 - crushing.survival_probability(s, d, SIGMA0, D0, M)

    # KS test at the 1 % level, as required; with the correct law this fails 1 % of seeds.
    assert stats.kstest(sigma, cdf).pvalue > 0.01
    # A wrong size exponent (D^2 instead of D^3) must be rejected by the same test.
    def wrong_cdf(s):
        return 1.0 - np.exp(-((d / D0) ** 2) * (s / SIGMA0) ** M)
    assert stats.kstest(sigma, wrong_cdf).pvalue < 1e-6


def test_strength_is_numpy_weibull_with_size_scaled_scale():
    # Eq. 3.33 is a two-parameter Weibull of shape m and scale sigma0 (D0/D)^(3/m).
    d = np.array([0.2e-3, 0.5e-3, 1.36e-3, 3e-3])
    p = np.linspace(0.01, 0.99, 7)[:, None]
    expected = stats.weibull_min(c=M, scale=SIGMA0 * (D0 / d) ** (3 / M)).isf(p)
    got = crushing.weibull_strength(d, p, SIGMA0, D0, M)
    np.testing.assert_allclose(got, expected, rtol=1e-12)  # same closed form, rounding only


def test_size_effect_characteristic_stress_scales_as_d_to_minus_3_over_m():
    rng = np.random.default_rng(7)
    diam = np.array([0.1e-3, 0.3e-3, 1.0e-3, 3.0e-3])
    char = []
    for d in diam:
        s = crushing.weibull_strength(d, crushing.draw_survival_probabilities(rng, 100_000),
                                      SIGMA0, D0, M)
        # Characteristic stress = the stress at 1/e survival, estimated empirically.
        char.append(np.quantile(s, 1.0 - math.exp(-1.0)))
    slope = np.polyfit(np.log(diam), np.log(char), 1)[0]
    # Quantile of 1e5 draws: relative std ~ 0.4 %, over 1.5 decades the slope error is
    # ~0.003; 0.02 leaves margin and still rejects -3/m ± 10 %.
    assert abs(slope - (-3.0 / M)) < 0.02
    np.testing.assert_allclose(char, crushing.characteristic_strength(diam, SIGMA0, D0, M),
                               rtol=0.02)
    # At fixed P_q the size effect is exact.
    p = 0.3
    ratio = crushing.weibull_strength(diam, p, SIGMA0, D0, M) / crushing.weibull_strength(D0, p, SIGMA0, D0, M)
    np.testing.assert_allclose(ratio, (diam / D0) ** (-3 / M), rtol=1e-12)


def test_characteristic_stress_is_37_percent_survival():
    d = np.array([0.2e-3, 1.36e-3, 2e-3])
    s0 = crushing.characteristic_strength(d, SIGMA0, D0, M)
    np.testing.assert_allclose(crushing.survival_probability(s0, d, SIGMA0, D0, M),
                               math.exp(-1.0), rtol=1e-12)
    assert crushing.characteristic_strength(D0, SIGMA0, D0, M) == pytest.approx(SIGMA0, rel=1e-15)


def test_density_is_minus_derivative_of_survival_and_integrates_to_one():
    d = 0.6e-3
    s = np.linspace(1e6, 150e6, 40)
    h = 1e-3 * s
    fd = -(crushing.survival_probability(s + h, d, SIGMA0, D0, M)
           - crushing.survival_probability(s - h, d, SIGMA0, D0, M)) / (2 * h)
    # Central difference with h = 1e-3 s: truncation ~1e-6 relative.
    np.testing.assert_allclose(crushing.strength_density(s, d, SIGMA0, D0, M), fd, rtol=1e-5)
    # Integrate in units of sigma0 so that quad sees an O(1) integrand.
    total, _ = integrate.quad(lambda u: SIGMA0 * crushing.strength_density(u * SIGMA0, d, SIGMA0, D0, M),
                              0, np.inf, limit=200)
    assert total == pytest.approx(1.0, abs=1e-8)


def test_strength_input_errors():
    with pytest.raises(ValueError, match="survival_probability"):
        crushing.weibull_strength(1e-3, 0.0, SIGMA0, D0, M)
    with pytest.raises(ValueError, match="survival_probability"):
        crushing.weibull_strength(1e-3, 1.5, SIGMA0, D0, M)
    with pytest.raises(ValueError, match="diameter"):
        crushing.weibull_strength(-1e-3, 0.5, SIGMA0, D0, M)
    with pytest.raises(ValueError, match="m must"):
        crushing.weibull_strength(1e-3, 0.5, SIGMA0, D0, 0.0)
    p = crushing.draw_survival_probabilities(np.random.default_rng(0), 1000)
    assert np.all((p > 0) & (p <= 1))


# ------------------------------------------------------------------------- criterion
def _diametral(F, R, overlap=0.0):
    """Grain 0 at the origin squeezed along z by grains 1 (above) and 2 (below)."""
    radii = np.array([R, R, R])
    i = np.array([0, 0])
    j = np.array([1, 2])
    branch = np.array([[0, 0, 2 * R - overlap], [0, 0, -(2 * R - overlap)]], dtype=float)
    force = np.array([[0, 0, -F], [0, 0, F]], dtype=float)  # on 0, pushing it inward
    return i, j, force, branch, radii


def test_diametral_compression_love_stress_and_brazilian_factor():
    F, R = 10.0, 0.4e-3
    D = 2 * R
    stress = crushing.grain_stress(*_diametral(F, R))
    expected = np.zeros((3, 3))
    expected[2, 2] = -6 * F / (math.pi * D ** 2)  # F D / V, V = pi D^3 / 6; compression: negative
    np.testing.assert_allclose(stress[0], expected, rtol=1e-12, atol=1e-12 * expected[2, 2])
    sigma_t = crushing.brazilian_tensile_stress(stress)[0]
    # sigma_t = sigma1 / 2 = (3/pi) F / D^2: the documented characteristic-stress factor.
    assert sigma_t / (F / D ** 2) == pytest.approx(3 / math.pi, rel=1e-12)
    assert crushing.characteristic_to_tensile(F / D ** 2) == pytest.approx(sigma_t, rel=1e-12)
    # Grains 1 and 2 get one pole load each: sigma_zz = -F (R) / V (tension positive).
    assert stress[1, 2, 2] == pytest.approx(-F * R / (4 / 3 * math.pi * R ** 3), rel=1e-12)


def test_diametral_crush_force_under_criterion():
    # A grain of strength sigma_q (as sigma_t) breaks at F = (pi/3) sigma_q D^2, not before.
    R = 0.5e-3
    D = 2 * R
    strength = np.full(3, 20e6)
    f_break = math.pi / 3 * strength[0] * D ** 2
    for F, expect in ((0.999 * f_break, False), (1.001 * f_break, True)):
        stress = crushing.grain_stress(*_diametral(F, R))
        assert crushing.broken_mask(stress, strength)[0] == expect
        broken, direction, _ = crushing.find_broken(*_diametral(F, R), strength)
        assert broken[0] == expect
        if expect:
            # The major principal direction is the load axis.
            assert abs(direction[0] @ np.array([0, 0, 1.0])) == pytest.approx(1.0, abs=1e-12)


def _random_contacts(rng, n=60, nc=300):
    radii = rng.uniform(0.2e-3, 0.6e-3, n)
    i = rng.integers(0, n, nc)
    j = (i + rng.integers(1, n, nc)) % n
    unit = rng.normal(size=(nc, 3))
    unit /= np.linalg.norm(unit, axis=1)[:, None]
    overlap = rng.uniform(0, 1e-2, nc) * np.minimum(radii[i], radii[j])
    branch = unit * (radii[i] + radii[j] - overlap)[:, None]
    # Mostly compressive normal force plus a tangential part.
    force = -unit * rng.uniform(0.1, 5.0, nc)[:, None] + rng.normal(scale=0.5, size=(nc, 3))
    return i, j, force, branch, radii, overlap


def test_love_stress_sums_to_contact_virial():
    # sum_p V_p sigma_p = sum_c sym(f_ij ⊗ (x_j - x_i)) (tension positive: grain i's lever
    # points to j, the force on j is -f_ij at a lever toward i): the contact points cancel in pairs.
    rng = np.random.default_rng(3)
    i, j, force, branch, radii, overlap = _random_contacts(rng)
    stress = crushing.grain_stress(i, j, force, branch, radii, overlap)
    volume = 4 / 3 * math.pi * radii ** 3
    lhs = np.einsum("p,pab->ab", volume, stress)
    virial = np.einsum("ca,cb->ab", force, branch)
    rhs = 0.5 * (virial + virial.T)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12 * np.abs(rhs).max())
    # Overlap computed from the branch length gives the same answer.
    np.testing.assert_allclose(crushing.grain_stress(i, j, force, branch, radii), stress,
                               rtol=1e-12, atol=1e-12 * np.abs(stress).max())
    np.testing.assert_allclose(stress, np.swapaxes(stress, 1, 2), atol=0)


def test_bound_dominates_and_find_broken_agrees_with_full_check():
    rng = np.random.default_rng(11)
    i, j, force, branch, radii, overlap = _random_contacts(rng)
    stress = crushing.grain_stress(i, j, force, branch, radii, overlap)
    bound = crushing.tensile_stress_bound(i, j, force, radii)
    sigma_t = crushing.brazilian_tensile_stress(stress)
    w = crushing.principal_stresses(stress)
    assert np.all(bound >= sigma_t)
    assert np.all(bound / 2 >= np.abs(w).max(axis=1))
    # Strengths around the actual sigma_t: some grains break, some do not, many skipped.
    strength = np.abs(sigma_t) * rng.choice([0.5, 1.5, 10.0], size=sigma_t.size)
    broken, direction, n_checked = crushing.find_broken(i, j, force, branch, radii, strength, overlap)
    np.testing.assert_array_equal(broken, crushing.broken_mask(stress, strength))
    assert 0 < broken.sum() < broken.size
    assert n_checked < broken.size  # the bound skipped the strongest grains
    _, vec = crushing.principal_stresses(stress[broken], vectors=True)
    np.testing.assert_allclose(np.abs(np.einsum("na,na->n", direction, vec[:, :, 0])), 1.0, atol=1e-9)
    # Nothing near its strength: no grain needs the eigen-decomposition.
    broken, direction, n_checked = crushing.find_broken(i, j, force, branch, radii, 1.01 * bound, overlap)
    assert n_checked == 0 and not broken.any() and direction.shape == (0, 3)


def test_principal_stresses_order_and_vectors():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(20, 3, 3))
    s = a + np.swapaxes(a, 1, 2)
    w, v = crushing.principal_stresses(s, vectors=True)
    assert np.all(np.diff(w, axis=1) <= 0)
    # compression-positive principal stresses: the eigenpairs of -s
    np.testing.assert_allclose(np.einsum("nab,nbk->nak", -s, v), v * w[:, None, :], atol=1e-12)


def test_criterion_input_errors():
    i, j, force, branch, radii = _diametral(1.0, 1e-3)
    with pytest.raises(ValueError, match="force"):
        crushing.grain_stress(i, j, force[:1], branch, radii)
    with pytest.raises(ValueError, match="index radii"):
        crushing.grain_stress(i, j + 5, force, branch, radii)
    with pytest.raises(ValueError, match="i != j"):
        crushing.grain_stress(i, i, force, branch, radii)
    with pytest.raises(ValueError, match="strength"):
        crushing.broken_mask(np.zeros((3, 3, 3)), np.zeros(2))
