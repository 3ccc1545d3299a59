"""Tests of analysis.bounds: isotropic projections, probe assembly, ratios, RVE size, Hill-Mandel."""

import numpy as np
import pandas as pd
import pytest
from scipy.spatial import ConvexHull

from analysis.bounds import bound_ratios, hill_mandel_residual, rve_size
from dem.elasticity import (
    compliance_from_stress_probes,
    isotropic_compliance,
    isotropic_from_compliance,
    isotropic_from_stiffness,
    isotropic_stiffness,
    stiffness_from_strain_probes,
    strain_from_voigt,
    stress_from_voigt,
    voigt_strain,
    voigt_stress,
)

K0, G0 = 2.1e8, 1.3e8  # Pa, of the order of a confined sand aggregate


def test_isotropic_stiffness_projects_back_exactly():
    m = isotropic_from_stiffness(isotropic_stiffness(K0, G0))
    # Closed form: the projection is exact for an isotropic tensor (round-off only).
    assert m.K == pytest.approx(K0, rel=1e-14)
    assert m.G == pytest.approx(G0, rel=1e-14)
    assert m.E == pytest.approx(9 * K0 * G0 / (3 * K0 + G0), rel=1e-14)
    assert m.nu == pytest.approx((3 * K0 - 2 * G0) / (2 * (3 * K0 + G0)), rel=1e-14)


def test_isotropic_compliance_is_inverse_and_projects_back():
    C = isotropic_stiffness(K0, G0)
    S = np.linalg.inv(C)
    np.testing.assert_allclose(S, isotropic_compliance(K0, G0), rtol=1e-12, atol=1e-12 / G0)
    m = isotropic_from_compliance(S)
    assert m.K == pytest.approx(K0, rel=1e-12)
    assert m.G == pytest.approx(G0, rel=1e-12)


def test_cubic_voigt_and_reuss_closed_forms():
    # Cubic crystal: Voigt K_V = (C11+2C12)/3, G_V = (C11-C12+3C44)/5;
    # Reuss K_R = K_V, G_R = 5 (C11-C12) C44 / (4 C44 + 3 (C11-C12)).
    c11, c12, c44 = 168e9, 121e9, 75e9  # copper-like, strongly anisotropic
    C = np.zeros((6, 6))
    C[:3, :3] = c12
    C[[0, 1, 2], [0, 1, 2]] = c11
    C[[3, 4, 5], [3, 4, 5]] = c44
    v = isotropic_from_stiffness(C)
    r = isotropic_from_compliance(np.linalg.inv(C))
    assert v.K == pytest.approx((c11 + 2 * c12) / 3, rel=1e-13)
    assert v.G == pytest.approx((c11 - c12 + 3 * c44) / 5, rel=1e-13)
    assert r.K == pytest.approx((c11 + 2 * c12) / 3, rel=1e-12)
    assert r.G == pytest.approx(5 * (c11 - c12) * c44 / (4 * c44 + 3 * (c11 - c12)), rel=1e-12)
    assert r.G < v.G  # Reuss below Voigt for an anisotropic crystal


def test_projection_invariant_under_rotation_of_anisotropic_tensor():
    # K_V and G_V are invariants of the 4th-order tensor: rotate a random stiffness.
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    C = A @ A.T + 6 * np.eye(6)
    C4 = _to4(C)
    from scipy.spatial.transform import Rotation

    Q = Rotation.from_rotvec([0.4, 1.0, -0.3]).as_matrix()
    C4r = np.einsum("ia,jb,kc,ld,abcd->ijkl", Q, Q, Q, Q, C4)
    Cr = _to6(C4r)
    a, b = isotropic_from_stiffness(C), isotropic_from_stiffness(Cr)
    assert b.K == pytest.approx(a.K, rel=1e-12) and b.G == pytest.approx(a.G, rel=1e-12)
    Sa, Sb = isotropic_from_compliance(np.linalg.inv(C)), isotropic_from_compliance(np.linalg.inv(Cr))
    assert Sb.K == pytest.approx(Sa.K, rel=1e-12) and Sb.G == pytest.approx(Sa.G, rel=1e-12)
    # Hill's inequality: Reuss <= Voigt for any positive definite stiffness.
    assert Sa.K <= a.K * (1 + 1e-12) and Sa.G <= a.G * (1 + 1e-12)


_VI = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]


def _to4(C):
    C4 = np.zeros((3, 3, 3, 3))
    for p, (i, j) in enumerate(_VI):
        for q, (k, l) in enumerate(_VI):
            for a, b in {(i, j), (j, i)}:
                for c, d in {(k, l), (l, k)}:
                    C4[a, b, c, d] = C[p, q]
    return C4


def _to6(C4):
    return np.array([[C4[i, j, k, l] for (k, l) in _VI] for (i, j) in _VI])


def test_voigt_roundtrip_and_energy():
    rng = np.random.default_rng(1)
    e = rng.normal(size=(3, 3))
    e = e + e.T
    s = rng.normal(size=(3, 3))
    s = s + s.T
    np.testing.assert_allclose(strain_from_voigt(voigt_strain(e)), e, atol=1e-15)
    np.testing.assert_allclose(stress_from_voigt(voigt_stress(s)), s, atol=1e-15)
    # Engineering shears make the Voigt dot product equal the tensor double contraction.
    assert voigt_stress(s) @ voigt_strain(e) == pytest.approx(np.sum(s * e), rel=1e-13)


def test_probe_assembly_recovers_tensor():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(6, 6))
    C = 1e8 * (A @ A.T + 6 * np.eye(6))
    eps = 1e-4
    # Six unit-component strain probes plus an isotropic one (as the probe scene runs them).
    probes = [strain_from_voigt(eps * np.eye(6)[k]) for k in range(6)] + [eps * np.eye(3) / 3]
    d_strain = np.array(probes)
    d_stress = stress_from_voigt(voigt_strain(d_strain) @ C.T)
    np.testing.assert_allclose(stiffness_from_strain_probes(d_strain, d_stress), C, rtol=1e-9)
    S = np.linalg.inv(C)
    d_sig = np.array([stress_from_voigt(1e4 * np.eye(6)[k]) for k in range(6)])
    d_eps = strain_from_voigt(voigt_stress(d_sig) @ S.T)
    np.testing.assert_allclose(compliance_from_stress_probes(d_sig, d_eps), S, rtol=1e-9, atol=1e-9 * np.abs(S).max())
    with pytest.raises(ValueError, match="at least 6"):
        stiffness_from_strain_probes(d_strain[:5], d_stress[:5])
    with pytest.raises(ValueError, match="span"):
        bad = d_strain.copy()
        bad[5] = bad[4]
        stiffness_from_strain_probes(bad[:6], d_stress[:6])


def _synthetic_table(ns, ratio_of_n, reps=40, seed=3, scatter=0.03):
    """Long table: per n, `reps` KUBC and SUBC realizations with <KUBC>/<SUBC> = ratio_of_n(n)."""
    rng = np.random.default_rng(seed)
    rows = []
    for n in ns:
        for b, f in (("KUBC", ratio_of_n(n)), ("SUBC", 1.0)):
            for kind in ("secant", "tangent"):
                for _ in range(reps):
                    z = 1 + scatter * rng.normal()
                    rows.append(dict(n=n, boundary=b, kind=kind, E=2e8 * f * z, G=1e8 * f * z,
                                     K=1.5e8 * f * z, window=1e-3 * n ** (1 / 3), kept=True))
    return pd.DataFrame(rows)


def test_bound_ratios_recover_planted_ratios_and_honour_kept():
    ns = [100, 1000, 10000]
    tab = _synthetic_table(ns, lambda n: 1 + 3.0 / np.sqrt(n))
    out = bound_ratios(tab, n_boot=500, seed=0)
    assert len(out) == 3 * 2 * 3
    for _, r in out.iterrows():
        true = 1 + 3.0 / np.sqrt(r.n)
        # 40 realizations with 3 % scatter: ratio sd ~ 0.7 %; interval must cover, and
        # the estimate lie within 3 % of the planted value.
        assert r.ci_low <= true <= r.ci_high
        assert r.ratio == pytest.approx(true, rel=0.03)
        assert r.n_upper == r.n_lower == 40
    # A wild row marked not kept is ignored.
    tab2 = pd.concat([tab, pd.DataFrame([dict(n=100, boundary="SUBC", kind="secant", E=1e20, G=1e20, K=1e20,
                                               window=1.0, kept=False)])], ignore_index=True)
    out2 = bound_ratios(tab2, n_boot=500, seed=0)
    pd.testing.assert_frame_equal(out.drop(columns="window"), out2.drop(columns="window"))
    with pytest.raises(ValueError, match="lacks"):
        bound_ratios(tab.drop(columns="boundary"))


def _ratio_table(ns, ratios, halfwidth):
    return pd.DataFrame([dict(n=n, kind="secant", modulus=m, ratio=r, ci_low=r - halfwidth, ci_high=r + halfwidth,
                              window=1e-3 * n ** (1 / 3))
                         for n, r in zip(ns, ratios) for m in ("E", "G", "K")])


def test_rve_size_on_synthetic_ratios():
    ns = [100, 300, 1000, 3000, 10000]
    # ratio = 1 + 2/sqrt(n): 1.2, 1.115, 1.063, 1.0365, 1.02 ; delta = 0.05
    t = _ratio_table(ns, [1 + 2 / np.sqrt(n) for n in ns], 0.02)
    res = rve_size(t, delta=0.05)
    assert res.reached and res.n == 3000
    assert res.window == pytest.approx(1e-3 * 3000 ** (1 / 3))
    assert res.n_low == 1000  # 1.063 - 0.02 <= 1.05: interval touches the band
    assert res.n_high == 10000  # only 1.0365 + 0.02 > 1.05, so the first fully inside is 1e4
    assert "3000" in str(res)
    # Not reached.
    res2 = rve_size(_ratio_table(ns, [1.5] * 5, 0.01), delta=0.05)
    assert not res2.reached and str(res2) == "not reached" and res2.n is None
    # A dip below the band at one n followed by a rise is not taken for the RVE.
    res3 = rve_size(_ratio_table(ns, [1.2, 1.01, 1.1, 1.02, 1.01], 0.005), delta=0.05)
    assert res3.n == 3000
    # Ratios below 1 - delta (lower bound above upper) are not convergence.
    res4 = rve_size(_ratio_table(ns, [0.8] * 5, 0.01), delta=0.05)
    assert not res4.reached
    # One modulus lagging holds the RVE back.
    t5 = _ratio_table(ns, [1.01] * 5, 0.001)
    t5.loc[(t5.modulus == "G") & (t5.n < 1000), "ratio"] = 1.2
    assert rve_size(t5, 0.05).n == 1000


def _closed_surface(seed=4):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(300, 3))
    p = 5e-3 * p / np.linalg.norm(p, axis=1, keepdims=True)
    t = ConvexHull(p).simplices
    x = p[t].mean(axis=1)
    A = 0.5 * np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    flip = np.einsum("ij,ij->i", A, x) < 0
    A[flip] *= -1
    return x, A, float(np.einsum("ij,ij->", x, A) / 3)


def test_hill_mandel_identity_and_uniform_boundary_conditions():
    x, A, V = _closed_surface()
    rng = np.random.default_rng(5)
    s = rng.normal(size=(3, 3))
    sigma = 1e6 * (s + s.T)
    H = 1e-4 * rng.normal(size=(3, 3))
    f_rand = 1e-2 * rng.normal(size=x.shape)
    u_rand = 1e-7 * rng.normal(size=x.shape)
    # Uniform traction with arbitrary displacements: residual 0 (Hill-Mandel holds).
    hm = hill_mandel_residual(A @ sigma.T, u_rand, x, A, V)
    assert hm.residual < 1e-10
    # Uniform displacement with arbitrary forces: residual 0.
    hm = hill_mandel_residual(f_rand, x @ H.T, x, A, V)
    assert hm.residual < 1e-10
    # Arbitrary fields: the identity W_b - sigma:H = eq. 2.14 sum holds on a closed surface,
    # and the residual is not zero.
    hm = hill_mandel_residual(f_rand, u_rand, x, A, V)
    assert hm.boundary_work - hm.macro_work == pytest.approx(hm.fluctuation_work, rel=1e-9)
    assert hm.residual > 1e-3
    # With independently supplied measures that are wrong, the residual shows it.
    hm = hill_mandel_residual(A @ sigma.T, x @ H.T, x, A, V, stress=1.1 * sigma)
    # W_b = sigma:H exactly, macro = 1.1 sigma:H -> residual 0.1/1.1.
    assert hm.residual == pytest.approx(0.1 / 1.1, rel=1e-9)
    with pytest.raises(ValueError, match="zero"):
        hill_mandel_residual(np.zeros_like(x), u_rand, x, A, V)
    # Deviatoric stress against volumetric strain: sigma:H = 0 up to round-off -> error.
    dev = np.diag([1e6, -1e6, 0.0])
    with pytest.raises(ValueError, match="zero"):
        hill_mandel_residual(A @ dev.T, 1e-4 * x, x, A, V)
    with pytest.raises(ValueError, match="shape"):
        hill_mandel_residual(f_rand, u_rand, x, A, V, stress=np.eye(4))
