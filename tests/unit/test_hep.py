"""Unit tests of analysis.hep: HEP equations (ch. 3 eqs. 3.35-3.62), library file, driver."""

from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
import yaml

from analysis import hep

ROOT = Path(__file__).resolve().parents[2]
DSOIL3 = ROOT / "inputs" / "hep" / "dsoil3.yaml"


@pytest.fixture(scope="module")
def lib(hep_library):
    return hep_library


@pytest.fixture(scope="module")
def demo(hep_demo_params):
    # Region 1 of positive width (mu1 = 0.0125) and both power exponents > 1 (4.9 and 6.25),
    # so P and dP/dmu continuity at mu2 and mu_c are implied by eqs. 3.44-3.47
    return hep_demo_params


# ----------------------------------------------------------------------------- units, file

TABLE_6_1_VS_MPA = [  # (Table 6.1 value in Mbar, Table 6.2/6.3 value in MPa)
    (0.206, 20600), (0.0109, 1090), (0.0014, 140), (0.00502, 502), (0.0, 0.0),
    (0.032, 3200), (0.00259, 259), (1.0, 100000), (0.0041, 410)]


@pytest.mark.parametrize("mbar,mpa", TABLE_6_1_VS_MPA)
def test_mbar_to_pa_is_exact(mbar, mpa):
    # exact: the Mbar and MPa readings of the same constant give the identical double
    assert hep.to_si(mbar, "Mbar") == hep.to_si(float(mpa), "MPa")
    assert hep.to_si(mbar, "Mbar") == float(Decimal(repr(mbar)) * Decimal(10) ** 11)


def test_inverse_mbar_exact():
    assert hep.to_si(-489.0, "1/Mbar") == -4.89e-9
    assert hep.MBAR_TO_PA == Decimal("1E11")


def test_library_values_and_symbols(lib):
    expected = dict(K_c=2.06e10, K_0=1.09e9, K_1=1.4e8, P_c=5.02e8, P_1=0.0, mu_c=0.385,
                    K_2=3.2e9, P_2=2.59e8, mu_2=0.333, nu_load=0.327, G_max=1e11, A=4.1e8, B_0=-4.89e-9)
    for f, v in expected.items():
        assert getattr(lib, f) == v, f
    assert lib.region2_type == 2 and lib.energy is False


def test_every_unsourced_constant_is_marked_chosen():
    doc = yaml.safe_load(DSOIL3.read_text())
    sourced = {e["field"] for e in doc["parameters"].values()}
    chosen = {e["field"]: e for e in doc["chosen"].values()}
    assert sourced.isdisjoint(chosen)
    numeric = set(hep._NUMERIC_FIELDS)
    assert sourced | set(chosen) == numeric           # nothing taken from code defaults
    assert all("chosen, not sourced" in e["note"] for e in chosen.values())
    assert set(doc["parameters"]) == set(hep.SOURCE_NAMES)


def test_load_rejects_bad_unit(tmp_path):
    doc = yaml.safe_load(DSOIL3.read_text())
    doc["parameters"]["ASUBC"]["unit"] = "GPa"
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="unit"):
        hep.load_params(p)


def test_load_rejects_chosen_without_note(tmp_path):
    doc = yaml.safe_load(DSOIL3.read_text())
    doc["chosen"]["REGION3_B"]["note"] = "from somewhere"
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="chosen, not sourced"):
        hep.load_params(p)


def test_save_load_round_trip(lib, tmp_path):
    path = hep.save_params(lib, tmp_path / "x.yaml", extra={"loss": np.float64(0.1)})
    assert hep.load_params(path) == lib


def test_check_params_names_the_problem(lib):
    with pytest.raises(ValueError, match="inadmissible bulk"):
        hep.check_params(lib.replace(mu_2=0.5))              # mu2 > mu_c
    with pytest.raises(ValueError, match="nu_load"):
        hep.check_params(lib.replace(nu_load=0.5))
    with pytest.raises(ValueError, match="B_0"):
        hep.check_params(lib.replace(B_0=1e-9))


# ----------------------------------------------------------------------------- loading curve


def test_power_segment_constants_match_eqs_3_44_to_3_47(demo):
    s1, s2 = hep.power_segments(demo)
    mu1 = demo.P_1 / demo.K_0
    a1 = (demo.mu_2 - mu1) * (demo.K_2 - demo.K_1) / (demo.P_2 - demo.P_1 - demo.K_1 * (demo.mu_2 - mu1))
    Ka1 = (demo.P_2 - demo.P_1 - demo.K_1 * (demo.mu_2 - mu1)) / (demo.mu_2 - mu1) ** a1
    a2 = (demo.mu_c - demo.mu_2) * (demo.K_c - demo.K_2) / (demo.P_c - demo.P_2 - demo.K_2 * (demo.mu_c - demo.mu_2))
    Ka2 = (demo.P_c - demo.P_2 - demo.K_2 * (demo.mu_c - demo.mu_2)) / (demo.mu_c - demo.mu_2) ** a2
    # rel 1e-12: same closed form, different association order
    assert float(s1["alpha"]) == pytest.approx(a1, rel=1e-12)
    assert float(s1["K_alpha"]) == pytest.approx(Ka1, rel=1e-12)
    assert float(s2["alpha"]) == pytest.approx(a2, rel=1e-12)
    assert float(s2["K_alpha"]) == pytest.approx(Ka2, rel=1e-12)
    # eq. 3.43 in its printed form at an interior point of each segment
    for s, mu in ((s1, 0.1), (s2, 0.25)):
        x = mu - float(s["mu_a"])
        P_eq = float(s["P_a"]) + float(s["K_a"]) * x + float(s["K_alpha"]) * x ** float(s["alpha"])
        assert float(hep.loading_pressure(demo, mu)[0]) == pytest.approx(P_eq, rel=1e-12)


def test_type1_constants_match_eqs_3_41_3_42(demo):
    p = demo.replace(region2_type=1)
    (s,) = hep.power_segments(p)
    mu1 = p.P_1 / p.K_0
    D = p.P_c - p.P_1 - p.K_1 * (p.mu_c - mu1)
    assert float(s["alpha"]) == pytest.approx((p.mu_c - mu1) * (p.K_c - p.K_1) / D, rel=1e-12)
    assert float(s["K_alpha"]) == pytest.approx(D / (p.mu_c - mu1) ** float(s["alpha"]), rel=1e-12)


@pytest.mark.parametrize("fit_type", [1, 2])
def test_continuity_at_region_boundaries(demo, fit_type):
    p = demo.replace(region2_type=fit_type)
    b = hep.region_boundaries(p)
    eps = 1e-9
    inner = [b["mu_c"]] + ([b["mu_2"]] if fit_type == 2 else [])
    for mu in [float(b["mu_1"])] + [float(m) for m in inner]:
        (Pl, Pr), (dl, dr) = hep.loading_pressure(p, np.array([mu - eps, mu + eps]))
        # P: the jump across 2 eps is bounded by (max slope) * 2 eps; 1e-6 relative is generous
        assert Pr - Pl == pytest.approx(0.0, abs=1e-6 * float(p.P_c))
        assert Pr >= Pl
    for mu in inner:
        (_, _), (dl, dr) = hep.loading_pressure(p, np.array([float(mu) - eps, float(mu) + eps]))
        # slope: curvature (< 1e13 Pa here) times 2 eps, relative to slopes of 1e9..1e10 Pa
        assert dr == pytest.approx(dl, rel=1e-5)
    # at mu1 the slope jumps from K0 (Region 1) to K1 (start of the power fit, alpha > 1)
    (_, _), (dl, dr) = hep.loading_pressure(p, np.array([float(b["mu_1"]) - eps, float(b["mu_1"]) + eps]))
    assert dl == p.K_0
    assert dr == pytest.approx(p.K_1, rel=1e-6)
    # Region 3 starts with slope Kc and the printed quadratic (eq. 3.48)
    x = 0.05
    P3, d3 = hep.loading_pressure(p, p.mu_c + x)
    assert float(P3) == pytest.approx(p.P_c + p.K_c * x + p.B_3 * x * x, rel=1e-12)
    assert float(d3) == pytest.approx(p.K_c + 2 * p.B_3 * x, rel=1e-12)


def test_loading_curve_is_increasing(lib, demo):
    for p in (lib, demo):
        mu = np.linspace(0.0, 0.5, 5001)
        P, dP = hep.loading_pressure(p, mu)
        assert np.all(np.diff(P) > 0)
        assert np.all(dP > 0)


def test_invert_loading(demo):
    for P in (1e6, 5e6, 150e6, 400e6, 900e6):
        mu = hep.invert_loading(demo, P)
        assert float(hep.loading_pressure(demo, mu)[0]) == pytest.approx(P, rel=1e-12)


# ----------------------------------------------------------------------------- unload / reload


def _cycle(mu_max, mu_min, n=400):
    return np.concatenate([np.linspace(0, mu_max, n), np.linspace(mu_max, mu_min, n)[1:],
                           np.linspace(mu_min, mu_max, n)[1:], np.linspace(mu_max, mu_max + 0.02, n)[1:]])


@pytest.mark.parametrize("unload", ["toes", "fan"])
def test_reload_option_2_is_the_chord_and_rejoins_the_loading_curve(demo, unload):
    p = demo.replace(reload_option=2, unload_option=unload)
    mu_max, mu_min, n = 0.22, 0.19, 400
    mu = _cycle(mu_max, mu_min, n)
    P, _ = hep.isotropic_response(p, mu)
    Pmax = float(hep.loading_pressure(p, mu_max)[0])
    Pmin = P[2 * n - 2]
    rel = slice(2 * n - 1, 3 * n - 2)
    Kr = (Pmax - Pmin) / (mu_max - mu_min)                        # eq. 3.54
    # eq. 3.53 on the reload leg; 1e-9 relative: float round-off only
    np.testing.assert_allclose(P[rel], Pmin + Kr * (mu[rel] - mu_min), rtol=1e-9)
    assert P[3 * n - 3] == pytest.approx(Pmax, rel=1e-12)
    tail = slice(3 * n - 2, None)
    np.testing.assert_allclose(P[tail], hep.loading_pressure(p, mu[tail])[0], rtol=1e-12)
    # unloading lies below the reload chord: a hysteresis loop
    unl = slice(n, 2 * n - 1)
    assert np.all(P[unl] <= Pmin + Kr * (mu[unl] - mu_min) + 1e-6 * Pmax)


def test_reload_option_1_retraces_the_unloading_curve(demo):
    p = demo.replace(reload_option=1)
    n = 400
    mu = _cycle(0.22, 0.19, n)
    P, _ = hep.isotropic_response(p, mu)
    unl = P[n - 1:2 * n - 1]
    rel = P[2 * n - 2:3 * n - 2][::-1]
    np.testing.assert_allclose(rel, unl, rtol=1e-12, atol=1e-9)   # same points, same curve
    assert P[3 * n - 3] == pytest.approx(float(hep.loading_pressure(p, 0.22)[0]), rel=1e-12)


@pytest.mark.parametrize("K_u0", [3e9, 1e6])
@pytest.mark.parametrize("unload", ["toes", "fan"])
def test_unload_slope_never_below_virgin_slope(demo, lib, K_u0, unload):
    for base in (demo, lib):
        p = base.replace(K_unload_0=K_u0, unload_option=unload)
        mu1, muc = float(p.mu_1), float(p.mu_c)
        mm = np.linspace(mu1 + 1e-4, muc, 300)
        u = hep.unloading_curve(p, mm)
        _, Kv = hep.loading_pressure(p, mm)
        assert np.all(u["K_t"] >= Kv)
        # numerical left slope of the unloading curve at mu_max; rel 1e-4 covers FD error
        h = 1e-7 * mm
        Pu0, _ = hep.hydrostatic_pressure(p, mm, mm, mm)
        Pu1, _ = hep.hydrostatic_pressure(p, mm - h, mm, mm - h)
        assert np.all((Pu0 - Pu1) / h >= Kv * (1 - 1e-4))


def test_unloading_curve_satisfies_eqs_3_50_to_3_52(demo):
    mm = np.array([0.05, 0.15, 0.25, 0.3])
    u = hep.unloading_curve(demo, mm)
    d = u["d"]
    beta_352 = d * (u["K_t"] - u["K_s"]) / (u["P_ref"] - u["K_s"] * d)
    np.testing.assert_allclose(beta_352, u["beta"], rtol=1e-10)
    Kb = (u["P_ref"] - u["K_s"] * d) / d ** u["beta"]                 # eq. 3.51 with mu_s
    np.testing.assert_allclose(Kb, u["K_beta"], rtol=1e-12)
    P_s, _ = hep.hydrostatic_pressure(demo, u["mu_s"], mm, u["mu_s"])
    np.testing.assert_allclose(P_s, 0.0, atol=1e-6)                  # zero-pressure intercept
    x = 0.5 * d
    P_mid, _ = hep.hydrostatic_pressure(demo, u["mu_s"] + x, mm, u["mu_s"] + x)
    np.testing.assert_allclose(P_mid, u["K_s"] * x + u["K_beta"] * x ** u["beta"], rtol=1e-12)


def test_non_hysteretic_after_full_compaction(demo):
    n = 300
    mu = np.concatenate([np.linspace(0, 0.33, n), np.linspace(0.33, 0.26, n)[1:], np.linspace(0.26, 0.34, n)[1:]])
    for opt in (1, 2):
        p = demo.replace(reload_option=opt)
        P, _ = hep.isotropic_response(p, mu)
        down, up = mu[n - 1:2 * n - 1], mu[2 * n - 2:]
        Pd, Pu = P[n - 1:2 * n - 1], P[2 * n - 2:]
        # reloading retraces unloading (interpolated on the same mu); rtol from interpolation
        np.testing.assert_allclose(np.interp(down[::-1], up, Pu), Pd[::-1], rtol=1e-3, atol=1e-3 * p.P_c)
        above = mu >= p.mu_c
        np.testing.assert_allclose(P[above], hep.loading_pressure(p, mu[above])[0], rtol=1e-12)
        # eqs. 3.56-3.58: passes (mu_c, P_c) with slope K_c
        Pc, Kc = hep.hydrostatic_pressure(p, p.mu_c - 1e-12, 0.33, 0.26)
        assert float(Pc) == pytest.approx(p.P_c, rel=1e-9)
        assert float(Kc) == pytest.approx(p.K_c, rel=1e-6)


def test_region1_unloads_elastically(demo):
    mu = np.array([0.0, 0.01, 0.005, 0.0, 0.008])
    P, _ = hep.isotropic_response(demo, mu)
    np.testing.assert_allclose(P, demo.K_0 * mu, rtol=1e-15)       # eq. 3.49


def test_energy_pressure_hand_values_and_limits(demo):
    """Eqs. 3.36-3.37 at two points worked by hand, and their limits in e."""
    p = demo.replace(energy=True, a_e=0.5, b_e=1.0, e_0=1e5, rho_0=2000.0)
    # mu = 0.1, e = 5e4 J/kg: eta = 1.1, rho = 2200 kg/m^3, e/(e0 eta^2) = 5e4/1.21e5 = 50/121,
    # S = 1/(1 + 50/121) = 121/171, P_e = (1/2 + 121/171) 2200 * 5e4 = (206.5/171) 1.1e8 = 132.8362573 MPa
    assert float(hep.energy_pressure(p, 5e4, 0.1)) == pytest.approx(132.8362573e6, rel=1e-9)
    # mu = 0, e = e0 = 1e5: S = b/2 = 0.5, P_e = (0.5 + 0.5) 2000 * 1e5 = 200 MPa
    assert float(hep.energy_pressure(p, 1e5, 0.0)) == pytest.approx(200e6, rel=1e-12)
    # cold limit e -> 0: S -> b, P_e / (rho e) -> a + b = 1.5; hot limit e -> inf: S -> 0, -> a = 0.5
    # (relative corrections e/e0 = 1e-8 and e0/e = 1e-8)
    assert float(hep.energy_pressure(p, 1e-3, 0.0)) / (2000 * 1e-3) == pytest.approx(1.5, rel=1e-7)
    assert float(hep.energy_pressure(p, 1e13, 0.0)) / (2000 * 1e13) == pytest.approx(0.5, rel=1e-7)
    assert float(hep.energy_pressure(demo, 5e4, 0.1)) == 0.0        # the term is off by default


# ----------------------------------------------------------------------------- deviatoric


def test_shear_modulus_hand_values_and_limits(lib):
    """Eqs. 3.61-3.62 at points worked by hand; isotropic elasticity G = E/(2(1+nu)) with
    E = 3B(1-2nu) as the independent check of the 1.5 (1-2nu)/(1+nu) factor."""
    p = lib.replace(nu_load=0.25, nu_unload=0.0, G_max=5e9)
    # dP/dmu = 2 GPa at mu = 0.1: B = 0.9 * 2 = 1.8 GPa; nu = 0.25: E = 3 * 1.8 * 0.5 = 2.7 GPa,
    # G = 2.7 / 2.5 = 1.08 GPa
    assert float(hep.shear_modulus(p, 2e9, 0.1, True)) == pytest.approx(1.08e9, rel=1e-12)
    # unloading, nu = 0: E = 3B = 5.4 GPa, G = E/2 = 2.7 GPa
    assert float(hep.shear_modulus(p, 2e9, 0.1, False)) == pytest.approx(2.7e9, rel=1e-12)
    # rho dP/drho form: B = 1.1 * 2 = 2.2 GPa, G = 3 * 2.2 * 0.5 / 2.5 = 1.32 GPa
    assert float(hep.shear_modulus(p.replace(bulk_modulus_form="one_plus_mu"), 2e9, 0.1, True)) == \
        pytest.approx(1.32e9, rel=1e-12)
    # cap: dP/dmu = 10 GPa gives 5.4 GPa > G_max = 5 GPa
    assert float(hep.shear_modulus(p, 1e10, 0.1, True)) == 5e9
    # incompressible limit nu -> 1/2: G/B -> 0 (here 1.5 * 2e-4 / 1.4999 = 2.0001e-4)
    g = float(hep.shear_modulus(p.replace(nu_load=0.4999), 2e9, 0.1, True))
    assert g / 1.8e9 == pytest.approx(2.0001e-4, rel=1e-4)
    # a softening branch (negative slope) gives no negative shear stiffness
    assert float(hep.shear_modulus(p, -1e9, 0.1, True)) == 0.0


def test_yield_surface_hand_values_and_limits(lib):
    """Eq. 3.59, Y = A - C exp(B0 p), C = A - Y0, at points worked by hand."""
    p = lib.replace(A=300e6, Y_0=10e6, B_0=-2e-9)          # C = 290 MPa
    pr = np.array([0.0, 1e8, 5e8])
    # p = 0: Y = Y0 = 10 MPa; 100 MPa: exp(-0.2) = 0.81873075, 300 - 290 * 0.81873075 = 62.568082 MPa;
    # 500 MPa: exp(-1) = 0.36787944, 300 - 290 * 0.36787944 = 193.314962 MPa
    np.testing.assert_allclose(hep.yield_stress(p, pr), [10e6, 62.568082e6, 193.314962e6], rtol=1e-8)
    # high pressure: Y -> A; friction slope at p = 0: dY/dp = -C B0 = 290e6 * 2e-9 = 0.58
    assert float(hep.yield_stress(p, 1e11)) == pytest.approx(300e6, rel=1e-12)
    h = 1e3       # forward difference: curvature C B0^2 h / 2 ~ 6e-7 relative
    assert (float(hep.yield_stress(p, h)) - 10e6) / h == pytest.approx(0.58, rel=1e-5)
    # Y0 = 0: no strength at zero pressure and none in tension
    q = lib.replace(A=300e6, Y_0=0.0, B_0=-2e-9)
    np.testing.assert_array_equal(hep.yield_stress(q, np.array([0.0, -1e8])), [0.0, 0.0])


@pytest.mark.parametrize("conf", [5e6, 50e6, 400e6])
def test_ctc_stays_on_or_inside_failure_surface(lib, conf):
    out = hep.single_element(lib, hep.ctc_path(lib, conf, np.linspace(0, 0.15, 76)))
    assert out["converged"].all()
    # 1e-9 relative: radial return puts q on Y up to round-off
    assert np.all(out["q"] <= out["yield_stress"] * (1 + 1e-9) + 1e-6)
    ref = 19
    # lateral stress held at the confinement within the driver tolerance (1e-3 Pa + 1e-10 rel)
    np.testing.assert_allclose(out["stress"][ref:, 1:], conf, atol=1e-3 + 1e-10 * conf)
    # triaxial: q = sigma_a - sigma_r up to the lateral-stress tolerance (twice, both sides)
    np.testing.assert_allclose(out["q"][ref:], out["stress"][ref:, 0] - conf, rtol=1e-9,
                               atol=2 * (1e-3 + 1e-10 * conf))


def test_random_mixed_path_never_leaves_surface(lib):
    rng = np.random.default_rng(3)
    T = 150
    dln = rng.normal(-0.002, 0.004, size=(T, 3))
    lam = np.exp(np.cumsum(dln, axis=0))
    path = hep.LoadPath(np.ones((T, 3), bool), lam, np.zeros((T, 3)))
    out = hep.single_element(lib, path)
    assert np.all(out["q"] <= out["yield_stress"] * (1 + 1e-9) + 1e-6)
    assert np.all(np.isfinite(out["stress"]))


def test_stepwise_driver_matches_vectorized_isotropic_branch(lib):
    path = hep.isotropic_path(lib, (5e6, 50e6), points_per_leg=40)
    fast = hep.single_element(lib, path)
    batched = hep.LoadPath(path.strain_controlled, path.stretch[:, :, None], path.stress)
    slow = hep.single_element(lib, batched)            # (T, 3, 1) stretch -> stepwise loop
    np.testing.assert_allclose(slow["p"], fast["p"], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(slow["q"], 0.0, atol=1e-6)


def test_batch_equals_individual_runs(lib):
    nus = np.array([0.2, 0.3, 0.4])
    batch = hep.stack_params(lib, {"VCURL": nus})
    ea = np.linspace(0, 0.05, 11)
    qb = hep.single_element(batch, hep.ctc_path(batch, 20e6, ea))["q"]
    for i, nu in enumerate(nus):
        p = lib.replace(nu_load=float(nu))
        qi = hep.single_element(p, hep.ctc_path(p, 20e6, ea))["q"]
        # the root solve stops within tolerance at slightly different iterates
        np.testing.assert_allclose(qb[:, i], qi, rtol=1e-6, atol=1.0)


def test_isotropic_path_hits_cycle_pressures(lib):
    cps = (5e6, 20e6, 50e6, 100e6, 200e6, 400e6)
    out = hep.single_element(lib, hep.isotropic_path(lib, cps, points_per_leg=20))
    for P in cps:
        assert np.min(np.abs(out["p"] - P)) <= 1e-6 * P
    assert out["p"].max() == pytest.approx(400e6, rel=1e-9)
    assert np.all(out["p"] >= 0)


def test_isochoric_shear_loading_and_unloading_moduli(lib):
    # isotropic confinement to mu0, then isochoric principal log strains (a, -a, 0): P and the
    # branch slope stay fixed, so q = 2 sqrt(3) G a with G from eq. 3.61 (nu_l, then nu_u)
    mu0 = float(hep.invert_loading(lib, 50e6))
    lam0 = (1 + mu0) ** (-1 / 3)
    a_up = np.linspace(0, 1e-4, 11)
    a_dn = np.linspace(1e-4, 0.5e-4, 6)[1:]
    a = np.concatenate([a_up, a_dn])
    lam = np.empty((a.size + 1, 3))
    lam[0] = lam0
    lam[1:, 0] = lam0 * np.exp(-a)
    lam[1:, 1] = lam0 * np.exp(a)
    lam[1:, 2] = lam0
    out = hep.single_element(lib, hep.LoadPath(np.ones((a.size + 1, 3), bool), lam, np.zeros((a.size + 1, 3))))
    _, dP = hep.loading_pressure(lib, mu0)
    G_l = float(hep.shear_modulus(lib, dP, mu0, True))
    G_u = float(hep.shear_modulus(lib, dP, mu0, False))
    q = out["q"][1:]
    assert np.all(q[:11] < out["yield_stress"][1:12])           # elastic range
    # rel 1e-6: the volume stays at mu0 to round-off, so B and G are those of mu0
    np.testing.assert_allclose(q[:11], 2 * np.sqrt(3) * G_l * a_up, rtol=1e-6)
    np.testing.assert_allclose(q[11:], 2 * np.sqrt(3) * (G_l * 1e-4 - G_u * (1e-4 - a_dn)), rtol=1e-6)


def test_two_stress_controlled_axes_with_different_targets(lib):
    # axis 0 strain-driven, axes 1 and 2 held at different stresses: two unknowns (Newton branch)
    T = 30
    ctrl = np.ones((T, 3), bool)
    ctrl[:, 1:] = False
    lam = np.ones((T, 3))
    lam[:, 0] = np.linspace(1.0, 0.97, T)
    stress = np.zeros((T, 3))
    ramp = np.linspace(0.0, 1.0, T)
    stress[:, 1] = 10e6 * ramp
    stress[:, 2] = 20e6 * ramp
    out = hep.single_element(lib, hep.LoadPath(ctrl, lam, stress))
    assert out["converged"].all()
    # driver tolerance 1e-3 Pa + 1e-10 relative
    np.testing.assert_allclose(out["stress"][:, 1:], stress[:, 1:], atol=1e-3 + 1e-10 * 20e6)
    assert np.all(out["q"] <= out["yield_stress"] * (1 + 1e-9) + 1e-6)


def test_energy_term_consistent_between_drivers(lib):
    p = lib.replace(energy=True)
    errs = []
    for n in (100, 400):
        path = hep.isotropic_path(p, (50e6,), points_per_leg=n)
        fast = hep.single_element(p, path)
        slow = hep.single_element(p, hep.LoadPath(path.strain_controlled, path.stretch[:, :, None], path.stress))
        errs.append(np.abs(slow["p"] - fast["p"]).max() / fast["p"].max())
    off = hep.single_element(lib, path)
    assert np.all(fast["p"] >= off["p"] - 1e-6)                # compression adds internal energy
    assert fast["p"].max() > off["p"].max()
    # the explicit (vectorized) and semi-implicit (stepwise) energy updates are both first
    # order: the gap shrinks about 4x for 4x finer steps (band 3-5 allows for higher terms)
    assert errs[1] < 5e-3
    assert 3.0 < errs[0] / errs[1] < 5.0
