"""Ensemble curves on a common strain grid: closed-form mean/spread, loading branch, calibration columns."""
import numpy as np
import pandas as pd
import pytest

from analysis.calibrate import CTC_COLUMNS, ISO_COLUMNS
from analysis.curves import (ctc_ensemble, isotropic_ensemble, isotropic_loading_curve,
                             monotone_branch, plot_ensemble_curve, write_ensemble_tables)


def _iso_history(a, v0=1e-9, unload=True, n=40):
    """Isotropic history with p = a * 1e9 * eps_v (linear; exact under linear interpolation),
    an unload-reload loop at half strain and non-uniform strain steps."""
    rng = np.random.default_rng(int(a * 100))
    ev = np.sort(rng.uniform(0.0, 0.05, n))
    ev[0] = 0.0
    rows = [{"stage": "load_1", "volume_m3": v0 * (1 - e), "mean_stress_Pa": a * 1e9 * e} for e in ev[: n // 2]]
    if unload:
        top = ev[n // 2 - 1]
        for e in np.linspace(top, 0.6 * top, 5):
            rows.append({"stage": "unload_1", "volume_m3": v0 * (1 - e), "mean_stress_Pa": 0.3 * a * 1e9 * e})
        for e in np.linspace(0.6 * top, top, 5):
            rows.append({"stage": "reload_1", "volume_m3": v0 * (1 - e), "mean_stress_Pa": 0.3 * a * 1e9 * e})
    # a 'load' row right after the reload sits below the envelope's strain: must be dropped
    rows.append({"stage": "load_2", "volume_m3": v0 * (1 - 0.5 * ev[n // 2 - 1]), "mean_stress_Pa": -1.0})
    rows += [{"stage": "load_2", "volume_m3": v0 * (1 - e), "mean_stress_Pa": a * 1e9 * e} for e in ev[n // 2:]]
    return pd.DataFrame(rows)


def test_monotone_branch():
    x, y = monotone_branch(np.array([0, 1, 0.5, 2, 2, 3]), np.arange(6))
    assert x.tolist() == [0, 1, 2, 3] and y.tolist() == [0, 1, 3, 5]


def test_isotropic_loading_curve_drops_loops():
    h = _iso_history(1.0)
    c = isotropic_loading_curve(h)
    assert np.all(np.diff(c["volumetric_strain"]) > 0)
    # every kept point is on the loading law (the loop and the stray row are gone)
    assert np.allclose(c["mean_stress_Pa"], 1e9 * c["volumetric_strain"], rtol=1e-12, atol=1e-6)


def test_isotropic_ensemble_mean_and_spread():
    slopes = np.array([0.8, 0.9, 1.0, 1.1, 1.2])
    hist = pd.concat([_iso_history(a).assign(realization=r) for r, a in enumerate(slopes)])
    mean, per = isotropic_ensemble(hist, n_points=21)
    assert set(ISO_COLUMNS) <= set(mean.columns) and "realization" in per
    ev = mean["volumetric_strain"].to_numpy()
    # linear curves interpolate exactly: mean = mean slope * eps, std = std(slopes) * eps
    # (relative 1e-10: floating-point rounding)
    assert np.allclose(mean["mean_stress_Pa"], slopes.mean() * 1e9 * ev, rtol=1e-10, atol=1e-3)
    assert np.allclose(mean["mean_stress_Pa_std"], slopes.std(ddof=1) * 1e9 * ev, rtol=1e-10, atol=1e-3)
    assert np.allclose(mean["mean_stress_Pa_p05"], np.percentile(slopes, 5) * 1e9 * ev, rtol=1e-10, atol=1e-3)
    assert np.allclose(mean["mean_stress_Pa_p95"], np.percentile(slopes, 95) * 1e9 * ev, rtol=1e-10, atol=1e-3)
    assert (mean["n_realizations"] == 5).all() and len(per) == 5 * 21
    # the grid stays inside every realization's range (no extrapolation)
    top = min(isotropic_loading_curve(_iso_history(a))["volumetric_strain"].max() for a in slopes)
    assert ev[-1] == pytest.approx(top, rel=1e-12)


def _ctc_history(g, sigma_c, n=30):
    eps = np.linspace(0.0, 0.16, n)   # log axial strain
    evl = 0.2 * eps                   # log volumetric strain
    ea = 1.0 - np.exp(-eps)
    rows = [{"stage": "isotropic", "shear_axial_strain": np.nan, "shear_volumetric_strain": np.nan, "q_Pa": 0.0}]
    rows += [{"stage": "shear", "shear_axial_strain": e, "shear_volumetric_strain": v, "q_Pa": g * a}
             for e, v, a in zip(eps, evl, ea)]
    return pd.DataFrame(rows)


def test_ctc_ensemble_columns_and_strains(tmp_path):
    gs = [1e8, 2e8, 3e8]
    mean, per = ctc_ensemble([_ctc_history(g, 5e6) for g in gs], 5e6, n_points=11)
    assert set(CTC_COLUMNS) <= set(mean.columns) and "volumetric_strain" in mean
    assert (mean["confinement_Pa"] == 5e6).all() and (per["confinement_Pa"] == 5e6).all()
    ea = mean["axial_strain"].to_numpy()
    assert ea[0] == 0.0 and ea[-1] == pytest.approx(1 - np.exp(-0.16), rel=1e-12)
    # q linear in the engineering axial strain: exact mean and std
    assert np.allclose(mean["q_Pa"], 2e8 * ea, rtol=1e-10, atol=1e-3)
    assert np.allclose(mean["q_Pa_std"], 1e8 * ea, rtol=1e-10, atol=1e-3)
    # engineering volumetric strain 1 - V/V_conf from the log strains: 1 - (1 - ea)^0.2,
    # interpolated linearly between records (curvature error < 1e-4 at this spacing)
    assert np.allclose(mean["volumetric_strain"], 1 - (1 - ea) ** 0.2, atol=1e-4)
    m, p = write_ensemble_tables(mean, per, tmp_path / "m.csv", tmp_path / "sub" / "p.csv")
    back = pd.read_csv(m)
    assert np.allclose(back["q_Pa"], mean["q_Pa"])
    fig = plot_ensemble_curve(mean, "axial_strain", "q_Pa", per, scale=1e-6)
    assert len(fig.axes[0].lines) == 1 + 3


def test_bad_input():
    with pytest.raises(ValueError, match="realization"):
        isotropic_ensemble(pd.DataFrame({"stage": ["load"], "volume_m3": [1.0], "mean_stress_Pa": [0.0]}))
    with pytest.raises(ValueError, match="confinement_Pa"):
        ctc_ensemble([_ctc_history(1e8, 5e6)], -1.0)
    with pytest.raises(ValueError, match="lacks"):
        isotropic_ensemble([pd.DataFrame({"stage": ["load"]})])


def test_isotropic_reference_state_travels_with_the_curves():
    """DEM strains count from the first history row (the confined state): its mean stress is
    each curve's reference; the ensemble mean curve carries the mean of the references."""
    slopes = [0.9, 1.1]
    hist = []
    for r, a in enumerate(slopes):
        h = _iso_history(a)
        h["mean_stress_Pa"] += 1e6 * (r + 1)      # confined at 1 and 2 MPa
        hist.append(h.assign(realization=r))
    mean, per = isotropic_ensemble(pd.concat(hist), n_points=11)
    np.testing.assert_allclose(mean["reference_mean_stress_Pa"], 1.5e6, rtol=1e-12)
    for r in (0, 1):
        assert (per.loc[per["realization"] == r, "reference_mean_stress_Pa"] == 1e6 * (r + 1)).all()
    # the first grid point is the reference state itself
    assert mean["volumetric_strain"].iloc[0] == 0.0
    assert mean["mean_stress_Pa"].iloc[0] == pytest.approx(1.5e6, rel=1e-12)
