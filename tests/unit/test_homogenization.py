"""Probe rows into the moduli table and through the homogenization outputs."""
import numpy as np
import pandas as pd
import pytest

from analysis.homogenization import homogenization_outputs, moduli_table


def _probe_rows(rng):
    rows = []
    for n, ratio in ((100, 1.6), (1000, 1.2), (10000, 1.03)):
        for r in range(6):
            for boundary, factor in (("kubc", ratio), ("subc", 1.0)):
                for kind in ("secant", "tangent"):
                    e = 1e9 * factor * rng.normal(1.0, 0.005)
                    rows.append({"n_grains": n, "realization": r, "sigma_c_Pa": 5e6, "boundary": boundary,
                                 "modulus_kind": kind, "E_Pa": e, "G_Pa": 0.4 * e, "K_Pa": 0.7 * e,
                                 "window_size_m": 1e-4 * n ** (1 / 3), "porosity": 0.38})
    return pd.DataFrame(rows)


def test_moduli_table_columns_and_labels():
    t = moduli_table(_probe_rows(np.random.default_rng(0)))
    assert set(t.boundary) == {"KUBC", "SUBC"} and set(t.kind) == {"secant", "tangent"}
    assert list(t.columns) == ["n", "realization", "confinement_Pa", "boundary", "kind", "E", "G", "K", "window",
                               "porosity"]


@pytest.mark.slow
def test_homogenization_outputs_find_the_planted_rve(tmp_path):
    probe_csv = tmp_path / "probes.csv"
    _probe_rows(np.random.default_rng(1)).to_csv(probe_csv, index=False)
    names = ("moduli", "removed", "ratios", "rve", "weibull", "violations")
    figs = {k: tmp_path / f"{k}.png" for k in ("ratios", "rve", "effective", "weibull_secant", "weibull_tangent")}
    out = homogenization_outputs([probe_csv], 0.05, 0, {k: tmp_path / f"{k}.csv" for k in names}, figs,
                                 tmp_path / "hist")
    # planted ratios 1.6, 1.2, 1.03: the RVE is reached at n = 10000 (delta 5 %)
    assert int(out["rve"].rve_n.iloc[0]) == 10000
    e = out["ratios"][(out["ratios"].modulus == "E") & (out["ratios"].kind == "secant")].sort_values("n")
    np.testing.assert_allclose(e.ratio, [1.6, 1.2, 1.03], rtol=0.03)
    assert out["violations"].empty
    assert all(p.stat().st_size > 5000 for p in figs.values())
    assert len(list((tmp_path / "hist").glob("*.png"))) == 3
