"""Hard cases of the HEP model and its calibration: region boundaries, degenerate regions,
unloading from void closure, flat objectives.  Warnings are errors here, so an overflow or
invalid operation cannot slip through as a silent NaN."""

from pathlib import Path

import numpy as np
import pytest

from analysis import calibrate as cal
from analysis import hep

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.filterwarnings("error")


@pytest.fixture(scope="module")
def lib():
    return hep.load_params(ROOT / "inputs" / "hep" / "dsoil3.yaml")


@pytest.fixture(scope="module")
def demo(lib):
    return lib.replace(K_0=800e6, P_1=10e6, K_1=300e6, mu_2=0.2, P_2=150e6, K_2=2500e6,
                       mu_c=0.3, P_c=600e6, K_c=15000e6)


def test_mu_exactly_at_region_boundaries(demo):
    b = hep.region_boundaries(demo)
    mus = np.array([0.0, float(b["mu_1"]), float(b["mu_2"]), float(b["mu_c"])])
    P, dP = hep.loading_pressure(demo, mus)
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(dP))
    # the boundary points take the values of the fit points (eqs. 3.39, 3.43, 3.48)
    np.testing.assert_allclose(P, [0.0, demo.P_1, demo.P_2, demo.P_c], rtol=1e-12)
    # slopes: boundary belongs to the lower region (mu <= mu_i)
    np.testing.assert_allclose(dP, [demo.K_0, demo.K_0, demo.K_2, demo.K_c], rtol=1e-9)
    for m in mus[1:]:
        Pu, dPu = hep.hydrostatic_pressure(demo, m - 1e-3, m, m - 1e-3)
        assert np.isfinite(Pu) and np.isfinite(dPu) and Pu < float(hep.loading_pressure(demo, m)[0])


def test_unloading_from_exactly_mu_c(demo):
    muc = demo.mu_c
    u_c = hep.unloading_curve(demo, muc)
    u_below = hep.unloading_curve(demo, np.nextafter(muc, 0.0))
    u_above = hep.unloading_curve(demo, muc + 0.01)
    # K_t(mu_c) = K_c; the curve from mu_c is the full-compaction curve (eqs. 3.56-3.58)
    assert float(u_c["K_t"]) == pytest.approx(demo.K_c, rel=1e-12)
    for key in ("mu_s", "K_s", "K_beta", "d"):
        assert float(u_c[key]) == pytest.approx(float(u_above[key]), rel=1e-12)
        assert float(u_c[key]) == pytest.approx(float(u_below[key]), rel=1e-9)   # continuous in mu_max
    mu = np.concatenate([np.linspace(0, muc, 200), np.linspace(muc, 0.2, 200)[1:], np.linspace(0.2, 0.35, 200)[1:]])
    out = hep.single_element(demo, hep.LoadPath(np.ones((mu.size, 3), bool),
                                                 np.repeat(((1 + mu) ** (-1 / 3))[:, None], 3, 1), np.zeros((mu.size, 3))))
    assert np.all(np.isfinite(out["p"]))
    # non-hysteretic: at mu = 0.25 unloading and reloading give the same pressure (rtol: grid interpolation)
    Pd = np.interp(0.25, mu[199:398][::-1], out["p"][199:398][::-1])
    Pr = np.interp(0.25, mu[398:], out["p"][398:])
    assert Pr == pytest.approx(Pd, rel=1e-3)


@pytest.mark.parametrize("fit_type", [1, 2])
def test_zero_width_region2(lib, fit_type):
    # Region 1 runs straight into void closure: mu1 = P1/K0 = mu_c and P1 = Pc
    p = lib.replace(region2_type=fit_type, P_1=lib.P_c, K_0=lib.P_c / lib.mu_c, K_1=lib.K_0,
                    mu_2=lib.mu_c, P_2=lib.P_c, K_2=lib.K_c)
    hep.check_params(p)
    mu = np.linspace(0.0, 0.5, 2001)
    P, dP = hep.loading_pressure(p, mu)
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(dP))
    below = mu <= p.mu_c
    np.testing.assert_allclose(P[below], p.K_0 * mu[below], rtol=1e-12)
    x = mu[~below] - p.mu_c
    np.testing.assert_allclose(P[~below], p.P_c + p.K_c * x + p.B_3 * x * x, rtol=1e-12)
    out = hep.single_element(p, hep.isotropic_path(p, (5e6, 200e6), final_pressure_Pa=800e6, points_per_leg=20))
    assert np.all(np.isfinite(out["p"]))
    out = hep.single_element(p, hep.ctc_path(p, 50e6, np.linspace(0, 0.05, 11)))
    assert out["converged"].all() and np.all(np.isfinite(out["q"]))


def test_zero_width_first_segment_needs_no_pressure_jump(demo):
    # the second segment then starts at (mu1, P1) with slope K2; K2 = K1 keeps it above its tangent
    ok = demo.replace(mu_2=float(demo.mu_1), P_2=demo.P_1, K_2=demo.K_1)
    hep.check_params(ok)
    P, dP = hep.loading_pressure(ok, np.linspace(0, 0.4, 401))
    assert np.all(np.isfinite(P)) and np.all(np.diff(P) > 0)
    with pytest.raises(ValueError, match="inadmissible"):
        hep.check_params(demo.replace(mu_2=float(demo.mu_1), P_2=2 * demo.P_1))


def test_sub_unit_exponent_has_finite_slope(lib):
    # Table 6.2 optimum: alpha2 = 0.19 < 1, the slope is unbounded at mu2+ in exact arithmetic
    p = lib.replace(K_c=18228e6, K_0=730.1e6, K_1=70.8e6, P_c=572.2e6, P_1=12.8e6, mu_c=0.365,
                    K_2=1993e6, P_2=306.2e6, mu_2=0.362)
    hep.check_params(p)
    assert float(hep.power_segments(p)[1]["alpha"]) < 1
    mu = np.array([p.mu_2, np.nextafter(p.mu_2, 1.0), p.mu_2 + 1e-12, 0.364])
    P, dP = hep.loading_pressure(p, mu)
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(dP))
    out = hep.single_element(p, hep.isotropic_path(p, (5e6, 50e6, 400e6), points_per_leg=20))
    assert np.all(np.isfinite(out["p"]))
    out = hep.single_element(p, hep.ctc_path(p, 400e6, np.linspace(0, 0.05, 11)))
    assert np.all(np.isfinite(out["q"]))


def test_tension_and_zero_pressure_states(lib):
    mu = np.array([0.0, 0.1, -0.05, -0.2, 0.05])
    P, dP = hep.isotropic_response(lib, mu)
    assert np.all(np.isfinite(P)) and np.all(P >= -lib.tension_cutoff)
    assert float(hep.yield_stress(lib, -1e12)) == 0.0           # no exp overflow, clipped at 0
    T = 60
    lam = np.ones((T, 3))
    lam[:, 0] = np.linspace(1.0, 1.05, T)                       # uniaxial extension from rest
    out = hep.single_element(lib, hep.LoadPath(np.ones((T, 3), bool), lam, np.zeros((T, 3))))
    assert np.all(np.isfinite(out["stress"])) and np.all(out["q"] <= out["yield_stress"] + 1e-6)


def test_flat_objective_gives_finite_result(demo):
    # curve entirely inside Region 1: PSUB2 and USUB2 do not change the response at all
    mu = np.linspace(0.0, 0.9 * float(demo.mu_1), 30)
    ev = mu / (1 + mu)
    import pandas as pd
    curve = pd.DataFrame({"volumetric_strain": ev, "mean_stress_Pa": demo.K_0 * mu})
    s = dict(parameters=["PSUB2", "USUB2"], pop_size=8, n_gen=4, seed=0, sweep_points=5, sweep_ga=True,
             sweep_pop_size=6, sweep_n_gen=3, bounds={"PSUB2": [100e6, 200e6], "USUB2": [0.15, 0.25]})
    res = cal.calibrate_bulk(curve, demo, s)
    assert np.isfinite(res["loss"]) and res["loss"] == pytest.approx(0.0, abs=1e-12)
    p = res["params"]
    assert 100e6 <= p.P_2 <= 200e6 and 0.15 <= p.mu_2 <= 0.25
    sw = cal.parameter_sweep(curve, demo, ("PSUB2", "USUB2"), s)
    assert np.all(np.isfinite(sw["grid"]["loss"])) and np.ptp(sw["grid"]["loss"]) <= 1e-12
    assert np.isfinite(sw["best"]["loss"])


def test_zero_curve_is_refused(demo):
    import pandas as pd
    curve = pd.DataFrame({"volumetric_strain": [0.0, 0.01], "mean_stress_Pa": [0.0, 0.0]})
    with pytest.raises(ValueError, match="identically zero"):
        cal.isotropic_loss(demo, curve)


def test_compromise_of_single_point_and_flat_front():
    assert cal.compromise_index(np.array([[0.3, 0.2]])) == 0
    assert cal.compromise_index(np.array([[0.3, 0.2], [0.3, 0.2]])) == 0
    with pytest.raises(ValueError):
        cal.compromise_index(np.array([[np.nan, 1.0]]))
