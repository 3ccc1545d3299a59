"""Tests of analysis.ensemble: confinement summaries, outlier marking, ratio and RVE tables."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats as st

from analysis.ensemble import (
    bound_ratio_table,
    ensemble_statistics,
    kubc_subc_violations,
    mark_outliers,
    rve_table,
    summary_table,
    weibull_fit_table,
)
from analysis.stats import grubbs_critical, weibull_fit

MODULI = ("E", "G", "K")


def moduli_table(planted, realizations=20, seed=0, base_spread=0.1, pair_noise=0.002):
    """Synthetic moduli table with planted ratios <KUBC>/<SUBC>.

    planted : {confinement_Pa: {n: ratio or {(kind, modulus): ratio, "default": ratio}}}.
    SUBC modulus of a realization: lognormal around a base that grows with confinement
    (spread `base_spread`); its KUBC modulus: the same value times the planted ratio times a
    small lognormal pair noise, so every KUBC value exceeds its SUBC partner when the planted
    ratio exceeds exp(4 pair_noise). Window size grows as n^(1/3) (m).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for conf, per_n in planted.items():
        for n, spec in per_n.items():
            for kind in ("secant", "tangent"):
                window = 0.6e-3 * n ** (1.0 / 3.0) * np.exp(rng.normal(0.0, 0.01, realizations))
                porosity = 0.38 + rng.normal(0.0, 0.005, realizations)
                base = {m: 2e8 * (conf / 1e6) ** 0.5 * np.exp(rng.normal(0.0, base_spread, realizations))
                        for m in MODULI}
                for r in range(realizations):
                    for b in ("KUBC", "SUBC"):
                        row = dict(n=n, realization=r, confinement_Pa=conf, boundary=b, kind=kind,
                                   window=window[r], porosity=porosity[r])
                        for m in MODULI:
                            ratio = spec if np.isscalar(spec) else spec.get((kind, m), spec["default"])
                            f = ratio * np.exp(rng.normal(0.0, pair_noise)) if b == "KUBC" else 1.0
                            row[m] = base[m][r] * f
                        rows.append(row)
    return pd.DataFrame(rows)


def planted_ratio(planted, conf, n, kind, m):
    spec = planted[conf][n]
    return spec if np.isscalar(spec) else spec.get((kind, m), spec["default"])


# RVE expected with delta = 0.05 (all moduli and kinds within 1.05 at that n and above):
#   1 MPa: 1e5; 5 MPa: 1e4; 20 MPa: a dip into the band at 1e4 that leaves it again at 1e5,
#   so not reached; 50 MPa: one tangent modulus still out at 1e4, so 1e5.
PLANTED = {
    1e6: {1000: 1.30, 10000: 1.12, 100000: 1.02},
    5e6: {1000: 1.20, 10000: 1.03, 100000: 1.01},
    2e7: {1000: 1.30, 10000: 1.02, 100000: 1.09},
    5e7: {1000: 1.25, 10000: {"default": 1.02, ("tangent", "G"): 1.09}, 100000: 1.02},
}
EXPECTED_RVE = {1e6: 100000, 5e6: 10000, 2e7: None, 5e7: 100000}


@pytest.fixture(scope="module")
def table():
    return moduli_table(PLANTED)


@pytest.fixture(scope="module")
def ratios(table):
    return bound_ratio_table(table, n_boot=500, seed=1)


# ----------------------------------------------------------------------------- summaries


def _summary_rows(rng):
    rows = []
    for b in ("walls", "periodic"):
        for conf in (1e6, 5e6):
            for n in (1000, 10000):
                for r in range(3):
                    row = dict(boundary=b, n_grains=n, sigma_c_Pa=conf,
                               mean_stress_Pa=conf * (1 + rng.normal(0, 1e-3)),
                               porosity=0.40 - 0.01 * np.log10(n) + rng.normal(0, 0.004),
                               coordination_number=4.5 + rng.normal(0, 0.1),
                               window_size_m=0.6e-3 * n ** (1 / 3) * (1 + rng.normal(0, 0.01)),
                               unbalanced_force_ratio=abs(rng.normal(1e-3, 1e-4)),
                               steps=int(rng.integers(1000, 50000)), time_step_s=1.3e-8,
                               radius_multiplier=1.0 + rng.random(), lost_atoms=0)
                    for c in ("xx", "yy", "zz", "xy", "xz", "yz"):
                        row[f"stress_{c}_Pa"] = (conf if c[0] == c[1] else 0.0) + rng.normal(0, 1e3)
                    row.update(wall_time_s=rng.random() * 60, lammps_version="22 Jul 2025 - Update 4",
                               realization=r, study="demo")
                    rows.append(row)
    return pd.DataFrame(rows)


def test_summary_table_round_trips_csv(tmp_path):
    original = _summary_rows(np.random.default_rng(3))
    paths = []
    for i in range(len(original)):
        p = tmp_path / f"summary_{i}.csv"
        original.iloc[[i]].to_csv(p, index=False)
        paths.append(p)
    back = summary_table(paths)
    assert list(back.columns) == list(original.columns)
    # Floats are written with repr precision; 1e-13 relative allows the parser's last-bit rounding.
    pd.testing.assert_frame_equal(back, original, check_dtype=False, rtol=1e-13, atol=0)
    assert back["realization"].dtype.kind == "i" and back["n_grains"].dtype.kind == "i"


def test_summary_table_rejects_bad_input(tmp_path):
    rows = _summary_rows(np.random.default_rng(4))
    two = tmp_path / "two.csv"
    rows.iloc[:2].to_csv(two, index=False)
    with pytest.raises(ValueError, match="exactly one row"):
        summary_table([two])
    with pytest.raises(ValueError, match="empty"):
        summary_table([])
    lacking = tmp_path / "lacking.csv"
    rows.iloc[[0]].drop(columns=["porosity"]).to_csv(lacking, index=False)
    with pytest.raises(ValueError, match="porosity"):
        summary_table([lacking])
    with pytest.raises(ValueError, match="does not exist"):
        summary_table([tmp_path / "missing.csv"])


def test_ensemble_statistics_matches_direct_computation():
    s = _summary_rows(np.random.default_rng(5))
    s = pd.concat([s, s.iloc[[0]].assign(n_grains=500)], ignore_index=True)  # a one-realization ensemble
    stats = ensemble_statistics(s)
    assert len(stats) == 2 * 2 * 2 + 1
    g = s[(s.boundary == "periodic") & (s.sigma_c_Pa == 5e6) & (s.n_grains == 10000)]
    row = stats[(stats.boundary == "periodic") & (stats.sigma_c_Pa == 5e6) & (stats.n_grains == 10000)].iloc[0]
    assert row["count"] == 3
    for q in ("porosity", "window_size_m", "coordination_number"):
        x = g[q].to_numpy()
        # Same arithmetic in a different order: equal to a few ulp.
        assert row[f"{q}_mean"] == pytest.approx(x.mean(), rel=1e-12)
        assert row[f"{q}_std"] == pytest.approx(x.std(ddof=1), rel=1e-12)
    single = stats[stats.n_grains == 500].iloc[0]
    assert single["count"] == 1 and np.isnan(single["porosity_std"])
    assert single["porosity_mean"] == s.iloc[0]["porosity"]


# ----------------------------------------------------------------------------- outliers


def _clean_group(n_rows, center):
    # Evenly spaced normal quantiles: a sample with no outlier by construction.
    z = st.norm.ppf((np.arange(n_rows) + 0.5) / n_rows)
    return center * (1.0 + 0.02 * z), z


def test_mark_outliers_flags_and_reports_planted_outliers():
    n_rows = 15
    rows = []
    for b in ("KUBC", "SUBC"):
        for kind in ("secant", "tangent"):
            for r in range(n_rows):
                rows.append(dict(n=1000, realization=r, confinement_Pa=1e6, boundary=b, kind=kind,
                                 window=6e-3, porosity=0.38))
    t = pd.DataFrame(rows)
    for m, c in zip(MODULI, (2e8, 1.5e8, 1.2e8)):
        for key, g in t.groupby(["boundary", "kind"]):
            t.loc[g.index, m] = _clean_group(n_rows, c)[0]
    _, z = _clean_group(n_rows, 1.0)
    # Precondition: the clean sample does not trigger the test (G below G_c).
    assert np.max(np.abs(z - z.mean())) / z.std(ddof=1) < grubbs_critical(n_rows, 0.05)
    sel = (t.boundary == "KUBC") & (t.kind == "secant")
    a = t.index[sel & (t.realization == 4)][0]    # E outlier
    b = t.index[sel & (t.realization == 9)][0]    # G outlier, same group
    c = t.index[(t.boundary == "SUBC") & (t.kind == "tangent") & (t.realization == 2)][0]  # E and K outliers
    t.loc[a, "E"] = 2e8 * 1.5
    t.loc[b, "G"] = 1.5e8 * 0.6
    t.loc[c, "E"] = 2e8 * 1.4
    t.loc[c, "K"] = 1.2e8 * 1.4
    before = t.copy()

    marked, removed = mark_outliers(t)
    pd.testing.assert_frame_equal(t, before)                       # input untouched
    assert set(marked.index[~marked["kept"]]) == {a, b, c}
    got = {(int(r.row), r.modulus, r.value) for r in removed.itertuples()}
    assert got == {(a, "E", 3e8), (b, "G", 0.9e8), (c, "E", 2.8e8), (c, "K", 1.68e8)}
    rec = removed[(removed.row == a)].iloc[0]
    assert (rec.boundary, rec.kind, rec.realization, rec.group_count) == ("KUBC", "secant", 4, n_rows)
    g = t.loc[sel, "E"].to_numpy()
    assert rec.group_mean == pytest.approx(g.mean(), rel=1e-12)
    # The identical untouched groups (KUBC tangent, SUBC secant) keep every row.
    assert marked.loc[(t.boundary == "SUBC") & (t.kind == "secant"), "kept"].all()

    # Downstream ratios exclude exactly the removed rows.
    r = bound_ratio_table(marked, n_boot=200)
    e = r[(r.kind == "secant") & (r.modulus == "E")].iloc[0]
    kept = marked[marked.kept & (marked.kind == "secant")]
    direct = kept.loc[kept.boundary == "KUBC", "E"].mean() / kept.loc[kept.boundary == "SUBC", "E"].mean()
    assert e["ratio"] == pytest.approx(direct, rel=1e-12)
    assert (e["n_upper"], e["n_lower"]) == (n_rows - 2, n_rows)


def test_bad_moduli_table_raises():
    t = moduli_table({1e6: {1000: 1.2}}, realizations=4)
    nan = t.copy()
    nan.loc[3, "G"] = np.nan
    with pytest.raises(ValueError, match="'G'"):
        mark_outliers(nan)
    wrong = t.copy()
    wrong.loc[0, "boundary"] = "MUBC"
    with pytest.raises(ValueError, match="boundary"):
        bound_ratio_table(wrong)
    with pytest.raises(ValueError, match="lacks columns"):
        weibull_fit_table(t.drop(columns=["kind"]))


# ----------------------------------------------------------------------------- Weibull


def test_weibull_fit_table_groups_and_recovers_parameters():
    rng = np.random.default_rng(11)
    shape, scale = 6.0, 3e8
    rows = []
    for b in ("KUBC", "SUBC"):
        size = 1000 if b == "KUBC" else 2  # the SUBC ensemble is too small to fit
        x = scale * rng.weibull(shape, size)
        for r, v in enumerate(x):
            rows.append(dict(n=1000, realization=r, confinement_Pa=5e6, boundary=b, kind="secant",
                             E=v, G=v / 2.5, K=v / 1.5, window=6e-3, porosity=0.38))
    t = pd.DataFrame(rows)
    fits = weibull_fit_table(t)
    assert len(fits) == 2 * 3
    k = fits[(fits.boundary == "KUBC") & (fits.modulus == "G")].iloc[0]
    direct = weibull_fit(t.loc[t.boundary == "KUBC", "G"].to_numpy())
    assert (k["shape"], k["scale_Pa"], k["ks_pvalue"]) == (direct.shape, direct.scale, direct.ks_pvalue)
    # ML shape estimate has a relative standard error of about 0.78/sqrt(1000) = 2.5 %;
    # 10 % is four standard errors. Scale: G = E / 2.5, so its scale is scale / 2.5.
    assert k["shape"] == pytest.approx(shape, rel=0.10)
    assert k["scale_Pa"] == pytest.approx(scale / 2.5, rel=0.02)
    small = fits[fits.boundary == "SUBC"]
    assert (~small["fitted"]).all() and small["shape"].isna().all()
    assert small["note"].str.contains("at least 3").all()


# ----------------------------------------------------------------------------- ratios and RVE


def test_ratio_table_recovers_planted_ratios(table, ratios):
    assert len(ratios) == sum(len(v) for v in PLANTED.values()) * 2 * 3
    for r in ratios.itertuples():
        want = planted_ratio(PLANTED, r.confinement_Pa, r.n, r.kind, r.modulus)
        # KUBC = SUBC x ratio x pair noise (s.d. 0.002 per realization, 20 realizations):
        # the ratio of means is within ~0.1 % of the planted one; 0.5 % leaves margin.
        assert r.ratio == pytest.approx(want, rel=5e-3)
        assert r.ci_low < r.ratio < r.ci_high
        assert (r.n_upper, r.n_lower) == (20, 20)
        g = table[(table.confinement_Pa == r.confinement_Pa) & (table.n == r.n) & (table.kind == r.kind)]
        assert r.window == pytest.approx(g["window"].mean(), rel=1e-12)
    # Bootstrap half-width versus the delta-method standard error of a ratio of two
    # independent means, from each group's own sample spreads (ddof=0, as the bootstrap
    # resamples the empirical distribution): half-width ~ 1.96 SE. 500 resamples put
    # about 5 % noise on the percentiles; 0.8 .. 1.25 leaves margin for that and the
    # curvature of the ratio.
    for r in ratios.itertuples():
        g = table[(table.confinement_Pa == r.confinement_Pa) & (table.n == r.n) & (table.kind == r.kind)]
        u, lo = (g.loc[g.boundary == b, r.modulus].to_numpy() for b in ("KUBC", "SUBC"))
        se = r.ratio * np.sqrt((u.std() / u.mean()) ** 2 / u.size + (lo.std() / lo.mean()) ** 2 / lo.size)
        assert 0.8 < (r.ci_high - r.ci_low) / 2 / (1.96 * se) < 1.25


def test_rve_table_agrees_with_planted_threshold(table, ratios):
    rv = rve_table(ratios, delta=0.05)
    assert list(rv["confinement_Pa"]) == sorted(PLANTED)
    for row in rv.itertuples():
        want = EXPECTED_RVE[row.confinement_Pa]
        assert row.n_max == 100000
        if want is None:
            assert not row.reached and row.status == "not reached"
            assert pd.isna(row.rve_n) and pd.isna(row.window_mm)
            continue
        assert row.reached and row.rve_n == want
        g = table[(table.confinement_Pa == row.confinement_Pa) & (table.n == want)]
        assert row.window_mm == pytest.approx(1e3 * g["window"].mean(), rel=1e-12)
        # The optimistic end needs only touching intervals, so it is never larger.
        assert row.rve_n_low <= row.rve_n
        if not pd.isna(row.rve_n_high):
            assert row.rve_n_high >= row.rve_n
        assert row.status.startswith(f"n = {want}")
    # A tighter tolerance cannot make the RVE smaller; at delta = 0.015 only 5 MPa
    # (1.01 at 1e5) still converges.
    tight = rve_table(ratios, delta=0.015).set_index("confinement_Pa")
    assert tight.loc[5e6, "rve_n"] == 100000
    assert not tight.loc[[1e6, 2e7, 5e7], "reached"].any()
    # Passing the moduli table forms the same ratio table first.
    direct = rve_table(table, delta=0.05, n_boot=500, seed=1)
    pd.testing.assert_frame_equal(direct, rv)


def test_violations_listed_exactly_for_planted_rows(table):
    assert len(kubc_subc_violations(table)) == 0  # planted ratios >= 1.01 >> pair noise
    t = table.copy()
    planted = [(1000, 1e6, "secant", 3, "E", 0.9), (10000, 5e6, "tangent", 5, "K", 0.95),
               (10000, 5e6, "tangent", 5, "G", 0.8)]
    expect = set()
    for n, conf, kind, r, m, f in planted:
        sel = (t.n == n) & (t.confinement_Pa == conf) & (t.kind == kind) & (t.realization == r)
        sub = t.index[sel & (t.boundary == "SUBC")][0]
        up = t.index[sel & (t.boundary == "KUBC")][0]
        t.loc[up, m] = f * t.loc[sub, m]
        expect.add((n, conf, kind, r, m, t.loc[up, m], t.loc[sub, m]))
    v = kubc_subc_violations(t)
    got = {(r.n, r.confinement_Pa, r.kind, r.realization, r.modulus, r.KUBC, r.SUBC) for r in v.itertuples()}
    assert got == expect
    assert np.allclose(v["ratio"], v["KUBC"] / v["SUBC"], rtol=1e-15)
    assert (v["ratio"] < 1).all()


def test_rve_table_reads_the_dissertation_rve_through_the_window_law(ratios):
    """The fixture's windows are w = 0.6 mm n^(1/3) with 1 % log-normal scatter per realization:
    the law recovers c and the exponent, and the reference RVE maps through it both ways."""
    rv = rve_table(ratios, delta=0.05, reference={"n_grains": 5e6, "window_m": 0.033})
    for row in rv.itertuples():
        # group means of 20 realizations at 1 % scatter: c within 0.3 % (about 3 standard errors
        # of the mean of log w over the sizes); the free exponent over two decades of n within
        # 0.003 (the same error spread over ln(100) = 4.6)
        assert row.window_law_c_mm == pytest.approx(0.6, rel=3e-3)
        assert row.window_law_exponent == pytest.approx(1 / 3, abs=3e-3)
        assert row.reference_n_window_mm == pytest.approx(0.6 * 5e6 ** (1 / 3), rel=3e-3)
        # the grain count of a 33 mm window goes with the cube of c: three times its error
        assert row.reference_window_n == pytest.approx((33.0 / 0.6) ** 3, rel=1e-2)
    # without a reference the law is still reported, the reference columns are not
    plain = rve_table(ratios, delta=0.05)
    assert "window_law_c_mm" in plain.columns and "reference_window_n" not in plain.columns
