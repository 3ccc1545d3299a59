"""Double-porosity variants' table and figure (analysis.finite_strain) on synthetic histories."""
import numpy as np
import pandas as pd
import pytest

from analysis.finite_strain import internal_porosity_outputs, internal_porosity_table, plot_internal_porosity


def _history(phi, n=30):
    """An isotropic crushing history: loading to two levels, stage ends flagged."""
    ev = np.linspace(0.0, 0.1 + phi, n)
    p = 5e6 + 1e9 * ev ** 2
    stage = ["load_2e+07"] * (n // 2) + ["load_5e+07"] * (n - n // 2)
    h = pd.DataFrame({"stage": stage, "mean_stress_Pa": p, "volumetric_strain": ev,
                      "porosity": 0.38 - 0.5 * ev, "total_porosity": 0.38 + 0.62 * phi - 0.5 * ev,
                      "crushed_mass_fraction": ev / 2, "n_broken": (ev * 100).astype(int), "n_grains": 250,
                      "mass_closure": 0.0})
    h["stage_end"] = pd.Series([None] * n, dtype=object)
    h.loc[[n // 2 - 1, n - 1], "stage_end"] = True
    return h


def test_table_has_the_stage_ends_of_every_variant():
    histories = {0.2: _history(0.2), 0.0: _history(0.0)}
    table = internal_porosity_table(histories)
    assert list(table.columns[:3]) == ["internal_porosity", "stage", "mean_stress_Pa"]
    assert list(table.internal_porosity) == [0.0, 0.0, 0.2, 0.2]  # ascending, two stage ends each
    assert list(table.stage) == ["load_2e+07", "load_5e+07"] * 2
    last = table[table.internal_porosity == 0.2].iloc[-1]
    assert last.volumetric_strain == pytest.approx(0.3) and last.total_porosity == pytest.approx(0.38 + 0.124 - 0.15)
    assert "work_J" not in table  # columns the histories do not hold are left out
    with pytest.raises(ValueError, match="total_porosity"):
        internal_porosity_table({0.1: _history(0.1).drop(columns="total_porosity")})


def test_figure_and_outputs(tmp_path):
    histories = {0.0: _history(0.0), 0.1: _history(0.1)}
    fig = plot_internal_porosity(histories)
    left, right = fig.get_axes()
    assert len(left.get_lines()) == len(right.get_lines()) == 2
    # the curves are the data: the last stress of each variant in MPa
    assert left.get_lines()[1].get_ydata()[-1] == pytest.approx(histories[0.1].mean_stress_Pa.iloc[-1] / 1e6)
    assert "internal porosity 0.1" in [t.get_text() for t in left.get_legend().get_texts()]
    paths = []
    for phi, h in histories.items():
        paths.append(tmp_path / f"{phi}.csv")
        h.to_csv(paths[-1], index=False)
    table = internal_porosity_outputs(list(histories), paths, tmp_path / "t.csv", tmp_path / "f.png")
    assert len(table) == 4 and (tmp_path / "f.png").stat().st_size > 10_000
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "t.csv"), table, check_dtype=False)
    with pytest.raises(ValueError, match="values"):
        internal_porosity_outputs([0.0], paths, tmp_path / "t.csv", tmp_path / "f.png")
