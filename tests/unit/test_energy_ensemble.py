"""Energy books over the realizations of an ensemble (analysis.energy.ensemble_energy_table) on
hand-built audited histories whose books are known."""
import numpy as np
import pandas as pd
import pytest

from analysis.energy import BOOK_COLUMNS, audit_points, ensemble_energy_table, plot_ensemble_energy


def _isotropic(work_end, offset=0.0, crushing=None):
    """Three rows: start, end of load_1 (stage end), end of unload_1.  Books close exactly:
    work goes to stored normal energy (60 %) and tangential dissipation (40 %)."""
    work = np.array([0.0, work_end, 0.5 * work_end]) + offset  # books start at an offset: changes count
    h = pd.DataFrame({"stage": ["load_1", "load_1", "unload_1"], "stage_end": [False, True, True],
                      "mean_stress_Pa": [1e6, 2e6, 1e6]})
    for b in BOOK_COLUMNS:
        h[b] = offset
    h["work_J"] = work
    h["stored_normal_J"] = offset + 0.6 * (work - offset)
    h["dissipated_tangential_J"] = offset + 0.4 * (work - offset)
    if crushing is not None:  # a crushing term that the other books leave open
        h["dissipated_crushing_J"] = [0.0, crushing, crushing]
    return h


def _ctc(work_per_strain):
    strain = np.linspace(0.0, 0.04, 9)
    h = pd.DataFrame({"stage": ["isotropic"] + ["shear"] * 9, "stage_end": [True] + [False] * 9,
                      "mean_stress_Pa": 5e6, "shear_axial_strain": np.r_[np.nan, strain]})
    for b in BOOK_COLUMNS:
        h[b] = 0.0
    h["work_J"] = np.r_[0.0, work_per_strain * strain]
    h["dissipated_tangential_J"] = h["work_J"]
    return h


def test_mean_and_spread_of_each_book_over_realizations():
    t = ensemble_energy_table({("isotropic", None, 100, 0): _isotropic(2.0, offset=5.0),
                               ("isotropic", None, 100, 1): _isotropic(4.0)})
    load = t[t["point"] == "load_1"].iloc[0]
    assert load["realizations"] == 2
    # books are changes from the first row: 2 and 4 (the offset of realization 0 drops out)
    assert load["work_J_mean"] == pytest.approx(3.0, rel=1e-12)
    assert load["work_J_std"] == pytest.approx(np.std([2.0, 4.0], ddof=1), rel=1e-12)
    assert load["stored_normal_J_mean"] == pytest.approx(0.6 * 3.0, rel=1e-12)
    unload = t[t["point"] == "unload_1"].iloc[0]
    assert unload["work_J_mean"] == pytest.approx(1.5, rel=1e-12)
    # the hand-built books close exactly: the residual is round-off
    assert abs(load["relative_residual_mean"]) < 1e-12
    assert list(t["point"]) == ["load_1", "unload_1"]  # path order, not alphabetical


def test_crushing_term_enters_the_closure():
    # the crushing book 0.5 J is not balanced by the work: the residual is -0.5 J
    t = ensemble_energy_table({("isotropic_crushing", None, 100, 0): _isotropic(2.0, crushing=0.5)})
    load = t[t["point"] == "load_1"].iloc[0]
    assert load["dissipated_crushing_J_mean"] == pytest.approx(0.5)
    assert load["residual_J_mean"] == pytest.approx(-0.5, rel=1e-12)
    assert np.isnan(load["work_J_std"])  # one realization: no spread


def test_ctc_points_and_figure():
    h = _ctc(100.0)
    points = audit_points(h)
    assert list(points["point"]) == ["isotropic", "shear_25", "shear_50", "shear_75", "shear_100"]
    np.testing.assert_allclose(points["shear_axial_strain"].iloc[1:], [0.01, 0.02, 0.03, 0.04], rtol=1e-12)
    t = ensemble_energy_table({("ctc", 5e6, 100, 0): h, ("ctc", 5e6, 100, 1): _ctc(300.0),
                               ("isotropic", None, 100, 0): _isotropic(2.0)})
    end = t[(t["scene"] == "ctc") & (t["point"] == "shear_100")].iloc[0]
    assert end["confinement_Pa"] == 5e6
    assert end["work_J_mean"] == pytest.approx(0.5 * (4.0 + 12.0), rel=1e-12)
    fig = plot_ensemble_energy(t)
    assert len([a for a in fig.axes if a.get_visible()]) == 2  # one panel per scene x confinement x n
    work = fig.axes[0].containers[0]
    assert work.lines[0].get_ydata()[-1] == pytest.approx(8.0e3)  # mJ


def test_unaudited_history_is_refused_with_its_run():
    h = _isotropic(2.0).drop(columns="work_J")
    with pytest.raises(ValueError, match=r"isotropic n100 r3.*work_J"):
        ensemble_energy_table({("isotropic", None, 100, 3): h})
