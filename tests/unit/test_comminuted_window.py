"""Window size and porosity of comminuted against virgin ensembles (analysis.comminution) on
hand-built confinement summaries whose statistics and window law are known."""
import math

import numpy as np
import pandas as pd
import pytest

from analysis.comminution import (comminuted_comparison_table, comminuted_window_outputs,
                                  comminuted_window_statistics)
from dem.tables import write_table


def _summaries(tmp_path, name, c_m, porosity, sizes=(100, 800), realizations=2):
    """One summary CSV per realization; window c n^(1/3) (+-1 %), porosity +-0.01 about the given."""
    paths = []
    for n in sizes:
        for r in range(realizations):
            sign = 1.0 if r == 0 else -1.0
            row = pd.DataFrame([{"study": "t", "realization": r, "boundary": "walls", "n_grains": n,
                                 "sigma_c_Pa": 5e6, "porosity": porosity + 0.01 * sign,
                                 "coordination_number": 4.0, "window_size_m": c_m * n ** (1 / 3) * (1 + 0.01 * sign)}])
            p = tmp_path / f"{name}_n{n}_r{r}.summary.csv"
            write_table(p, row)
            paths.append(p)
    return paths


def test_statistics_and_law_against_virgin(tmp_path):
    csvs = {None: _summaries(tmp_path, "virgin", 4.0e-4, 0.42), 100e6: _summaries(tmp_path, "comm", 2.0e-4, 0.38)}
    stats = comminuted_window_outputs(csvs, tmp_path / "t.csv", tmp_path / "s.csv", tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 0
    assert len(pd.read_csv(tmp_path / "t.csv")) == 8  # every confined realization
    c = stats[(stats.ensemble == "comminuted at 100 MPa") & (stats.n_grains == 800)].iloc[0]
    v = stats[(stats.ensemble == "virgin") & (stats.n_grains == 800)].iloc[0]
    # symmetric +-1 % about c n^(1/3): the mean is exact, the law's exponent is 1/3 (round-off)
    assert c.window_size_m_mean == pytest.approx(2.0e-4 * 800 ** (1 / 3), rel=1e-12)
    assert c.window_law_c_mm == pytest.approx(0.2, rel=1e-4)  # geometric mean of (1 +- 0.01): 1 - 5e-5
    assert c.window_law_exponent == pytest.approx(1 / 3, rel=1e-9)
    assert c.window_vs_virgin == pytest.approx(0.5, rel=1e-12)
    assert c.porosity_minus_virgin == pytest.approx(-0.04, rel=1e-9)
    assert c.porosity_std == pytest.approx(math.sqrt(2) * 0.01, rel=1e-9)
    assert v.window_vs_virgin == 1.0 and math.isnan(v.comminution_level_Pa)


def test_comminuted_without_virgin_match_is_nan(tmp_path):
    from analysis.ensemble import summary_table
    virgin = summary_table(_summaries(tmp_path, "virgin", 4.0e-4, 0.42, sizes=(100,)))
    comm = summary_table(_summaries(tmp_path, "comm", 2.0e-4, 0.38, sizes=(300,)))
    stats = comminuted_window_statistics({None: virgin, 20e6: comm})
    assert np.isnan(stats.loc[stats.n_grains == 300, "window_vs_virgin"]).all()
    assert np.isnan(stats.window_law_exponent).all()  # one size per ensemble: no free exponent


def test_comparison_table_carries_the_window():
    rows = []
    for level, window in ((None, 1e-3), (100e6, 5e-4)):
        for r in range(3):
            for b, e in (("KUBC", 1.2e9), ("SUBC", 1.0e9)):
                rows.append({"level": level, "n": 100, "realization": r, "confinement_Pa": 5e6, "boundary": b,
                             "kind": "secant", "E": e * (1 + 0.01 * (r - 1)), "G": 0.4 * e, "K": 0.7 * e,
                             "window": window * (1 + 0.01 * (r - 1)), "porosity": 0.4})
    t = pd.DataFrame(rows)
    moduli = {lv: g.drop(columns="level") for lv, g in t.groupby(t["level"].fillna(-1.0))}
    moduli = {None if k == -1.0 else k: g for k, g in moduli.items()}
    table = comminuted_comparison_table(moduli, seed=1, n_boot=100)
    got = table.groupby("ensemble")["window_mean_m"].first()
    assert got["virgin"] == pytest.approx(1e-3, rel=1e-12)
    assert got["comminuted at 100 MPa"] == pytest.approx(5e-4, rel=1e-12)
