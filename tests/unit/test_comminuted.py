"""Comminuted ensembles: the empirical PSD, the comminuted source model, the level PSD of crush-up
files and the virgin-versus-comminuted table.  Pure numpy (the crushed state is built from real
Apollonian packings and the comminution limit, no LAMMPS)."""
import math

import h5py
import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.comminution import (comminuted_comparison_figure, comminuted_comparison_table, ensemble_label,
                                  level_psd)
from analysis.psd import mass_cdf
from dem.apollonian import apollonian_packing, comminution_limit
from dem.cloud import draw_realization, write_comminuted_source_model, write_source_model
from dem.material import EmpiricalPSD, sample_grains

D_MIN = 0.1e-3  # m, the comminution limit of inputs/scenes/isotropic_crushing.yaml


def crushed_state(material, rule, n=400, broken_fraction=0.4, seed=3):
    """(diameters, book masses) of n virgin grains whose largest ``broken_fraction`` broke into
    their Apollonian packings down to D_MIN, masses booked by the comminution limit's ``rule``."""
    d = np.sort(sample_grains(material, np.random.default_rng(seed), n)["diameter"])
    rho = material.density
    cut = int(n * (1 - broken_fraction))
    diameters, masses = [d[:cut]], [rho * math.pi / 6 * d[:cut] ** 3]
    for parent in d[cut:]:
        _, radii = apollonian_packing(parent / 2, D_MIN / 2)
        budget = comminution_limit(radii, parent / 2, rho, D_MIN, rule=rule)
        diameters.append(2 * radii[budget.keep])
        masses.append(budget.masses)
    return np.concatenate(diameters), np.concatenate(masses)


def test_inverse_cdf_draws_observed_diameters_at_their_weights():
    """1e5 draws only return observed diameters, each at its weight: the count of each value
    is within 5 binomial standard deviations of N w_i (a chance failure < 1e-5 per value)."""
    d = np.array([0.3e-3, 0.1e-3, 0.2e-3, 0.4e-3])
    w = np.array([1.0, 5.0, 0.0, 2.0])  # a zero weight: never drawn
    psd = EmpiricalPSD.from_weights(d, w)
    np.testing.assert_array_equal(psd.diameters, [0.1e-3, 0.3e-3, 0.4e-3])
    assert psd.cumulative[-1] == 1.0
    n = 100_000
    draws = psd.sample(np.random.default_rng(1), n)
    values, counts = np.unique(draws, return_counts=True)
    np.testing.assert_array_equal(values, psd.diameters)
    p = np.array([5.0, 1.0, 2.0]) / 8.0
    assert np.all(np.abs(counts - n * p) < 5 * np.sqrt(n * p * (1 - p)))
    # generalized inverse of the step CDF, both ends included
    np.testing.assert_array_equal(psd.quantile([1e-12, 5 / 8, 5 / 8 + 1e-12, 1.0]), [0.1e-3, 0.1e-3, 0.3e-3, 0.4e-3])
    assert psd.cdf(0.35e-3) == pytest.approx(6 / 8)
    with pytest.raises(ValueError, match="u must lie"):
        psd.quantile([0.0])
    with pytest.raises(ValueError, match="weights"):
        EmpiricalPSD.from_weights(d, np.zeros(4))
    with pytest.raises(ValueError, match="positive"):
        EmpiricalPSD.from_book_masses([-1e-3], [1.0], 2720.0)


@pytest.mark.parametrize("rule", ["scale_density", "keep_density"])
def test_drawn_ensemble_has_the_crushed_mass_passing_curve(eglin, rule):
    """Number draws from EmpiricalPSD.from_book_masses, weighed at the card density, have the
    mass-passing curve of the crushed state's book masses (all fragments >= d_min).

    Tolerance 0.02 in mass fraction: with 2e5 draws the largest deviation along the curve was
    0.002-0.005 over 8 seeds, so 0.02 is four times the worst.  Under scale_density the weights
    matter: plain number weights (density ignored) miss the curve by 0.075, and inverse-CDF
    sampling of the mass-weighted distribution by 0.35."""
    d, m = crushed_state(eglin, rule)
    fines = d < D_MIN  # only virgin grains: their book mass is at the card density
    np.testing.assert_allclose(m[fines], eglin.density * math.pi / 6 * d[fines] ** 3, rtol=1e-12)
    psd = EmpiricalPSD.from_book_masses(d, m, eglin.density)
    if rule == "keep_density":  # every book mass is the card density's: plain number weights
        np.testing.assert_allclose(np.diff(np.concatenate([[0.0], psd.cumulative])), 1.0 / d.size, rtol=1e-9)
    draws = psd.sample(np.random.default_rng(2), 200_000)
    grid = np.unique(d)
    want = mass_cdf(d, at=grid, masses=m)
    got = mass_cdf(draws, at=grid)  # card density: mass proportional to d^3
    assert np.max(np.abs(got - want)) < 0.02
    if rule == "scale_density":
        assert np.max(np.abs(mass_cdf(d, at=grid) - want)) > 0.05
    # sampling the mass-weighted CDF by number would give a much coarser ensemble
    by_mass = EmpiricalPSD.from_weights(d, m).sample(np.random.default_rng(2), 200_000)
    assert np.max(np.abs(mass_cdf(by_mass, at=grid) - want)) > 0.1


def test_comminuted_source_model_and_its_realizations(tmp_path, eglin):
    """The comminuted source: diameters only from the crushed set (fines below d_min only where
    the crushed state had them: virgin grains), the other properties from the card (KS at 1 %),
    reproducible, on its own random stream (not the virgin source's draws)."""
    d, m = crushed_state(eglin, "scale_density")
    path = tmp_path / "comminuted.h5"
    psd = write_comminuted_source_model(path, eglin, d, m, 100e6, 20_000, seed=5, chunk=8_000, attrs={"study": "t"})
    with h5py.File(path) as h5:
        diam, youngs, friction = h5["diameter"][()], h5["youngs_modulus"][()], h5["friction_angle_deg"][()]
        draw = h5["survival_draw"][()]
        assert h5.attrs["comminution_level_Pa"] == 100e6 and h5.attrs["psd_grains"] == d.size
    assert np.all(np.isin(diam, psd.diameters))
    assert diam.min() >= d.min()
    fines_virgin = np.mean(psd.cdf(np.nextafter(D_MIN, 0)))  # number fraction below d_min in the PSD
    assert np.mean(diam < D_MIN) == pytest.approx(fines_virgin, abs=5 * math.sqrt(fines_virgin / diam.size) + 1e-12)
    assert stats.kstest(youngs, eglin.youngs_modulus.cdf).pvalue > 0.01
    assert stats.kstest(friction, eglin.friction_angle_deg.cdf).pvalue > 0.01
    assert stats.kstest(draw, "uniform").pvalue > 0.01
    # finer than the virgin card: the crushed number median is below the Weibull's
    assert np.median(diam) < eglin.diameter.scale * math.log(2) ** (1 / eglin.diameter.shape)
    again = tmp_path / "again.h5"
    write_comminuted_source_model(again, eglin, d, m, 100e6, 20_000, seed=5, chunk=8_000)
    r1, r2 = draw_realization(path, 300, 5, 1), draw_realization(again, 300, 5, 1)
    for key in r1:
        np.testing.assert_array_equal(r1[key], r2[key])
    virgin = tmp_path / "virgin.h5"
    write_source_model(virgin, eglin, 20_000, seed=5, chunk=8_000)
    with h5py.File(virgin) as h5:
        assert not np.any(np.isin(h5["youngs_modulus"][()][:100], youngs))
    with pytest.raises(ValueError, match="level_Pa"):
        write_comminuted_source_model(tmp_path / "x.h5", eglin, d, m, 0.0, 10, seed=5)


def _snapshots(path, stages):
    """stages: list of (stage, level, diameters, masses)."""
    with h5py.File(path, "w") as h5:
        for k, (stage, level, d, m) in enumerate(stages):
            g = h5.create_group(f"snapshot_{k:03d}")
            g.create_dataset("diameter", data=d)
            g.create_dataset("mass", data=m)
            g.create_dataset("id", data=np.arange(len(d)))
            g.attrs.update(stage=stage, target_pressure_Pa=level, crushed_mass_fraction=0.0)


def test_level_psd_pools_the_loading_snapshots(tmp_path):
    d = np.array([1e-4, 2e-4, 3e-4])
    _snapshots(tmp_path / "a.h5", [("load_2e+07", 20e6, d, d ** 3), ("unload_2e+07", 10e6, d * 2, d),
                                   ("reload_2e+07", 20e6, d * 3, d), ("load_5e+07", 50e6, d / 2, d ** 3)])
    _snapshots(tmp_path / "b.h5", [("load_2e+07", 20e6, d[:2], d[:2] ** 3), ("load_5e+07", 50e6, d, d)])
    dd, mm = level_psd([tmp_path / "a.h5", tmp_path / "b.h5"], 20e6)
    np.testing.assert_array_equal(dd, np.concatenate([d, d[:2]]))  # the loading stage, not the reload
    np.testing.assert_array_equal(mm, np.concatenate([d ** 3, d[:2] ** 3]))
    with pytest.raises(ValueError, match=r"b\.h5: no loading snapshot at 1e\+08 Pa"):
        level_psd([tmp_path / "b.h5"], 100e6)


def _moduli(e_kubc, e_subc, n=100, conf=5e6, realizations=4, porosity=0.4):
    rows = []
    for r in range(realizations):
        for b, e in (("KUBC", e_kubc), ("SUBC", e_subc)):
            for kind in ("secant", "tangent"):
                scatter = 1.0 + 0.01 * (r - (realizations - 1) / 2)  # symmetric: the mean is e
                rows.append({"n": n, "realization": r, "confinement_Pa": conf, "boundary": b, "kind": kind,
                             "E": e * scatter, "G": 0.4 * e * scatter, "K": 0.7 * e * scatter,
                             "window": 1e-3, "porosity": porosity})
    return pd.DataFrame(rows)


def test_comparison_table_against_virgin(tmp_path):
    """Ratios and the *_vs_virgin columns of a constructed case (means exact by symmetry)."""
    table = comminuted_comparison_table({None: _moduli(1.2e9, 1.0e9), 100e6: _moduli(1.5e9, 1.0e9, porosity=0.3)},
                                        seed=1, n_boot=200)
    assert set(table.ensemble) == {"virgin", "comminuted at 100 MPa"}
    assert ensemble_label(None) == "virgin"
    assert len(table) == 2 * 2 * 3  # ensembles x kinds x moduli
    v = table[(table.ensemble == "virgin") & (table.kind == "secant") & (table.modulus == "E")].iloc[0]
    c = table[(table.ensemble != "virgin") & (table.kind == "secant") & (table.modulus == "K")].iloc[0]
    assert v.ratio == pytest.approx(1.2) and math.isnan(v.comminution_level_Pa)
    assert v.KUBC_mean_Pa == pytest.approx(1.2e9) and v.KUBC_vs_virgin == pytest.approx(1.0)
    assert c.ratio == pytest.approx(1.5) and c.comminution_level_Pa == 100e6
    assert c.KUBC_vs_virgin == pytest.approx(1.5 / 1.2) and c.SUBC_vs_virgin == pytest.approx(1.0)
    assert c.ratio_vs_virgin == pytest.approx(1.5 / 1.2) and c.porosity_mean == pytest.approx(0.3)
    assert c.ci_low <= c.ratio <= c.ci_high
    assert (table.KUBC_nonpositive == 0).all() and (table.SUBC_nonpositive == 0).all()
    # a kept realization whose stress probe slipped (negative apparent modulus) is counted
    slipped = _moduli(1.5e9, 1.0e9, realizations=2)  # too few for the Grubbs filter to drop it
    slipped.loc[(slipped.realization == 0) & (slipped.boundary == "SUBC"), "E"] = -3e10
    t2 = comminuted_comparison_table({None: slipped}, seed=1, n_boot=200)
    assert set(t2[t2.modulus == "E"].SUBC_nonpositive) == {1} and set(t2[t2.modulus == "K"].SUBC_nonpositive) == {0}
    path = comminuted_comparison_figure(table, tmp_path / "cmp.png")
    assert path.stat().st_size > 10_000
