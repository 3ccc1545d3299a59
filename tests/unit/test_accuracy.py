"""Accuracy-versus-time study: knob override, knee rule, Pareto figure, a tiny real sweep."""
from pathlib import Path

import numpy as np
import pytest

from analysis.accuracy import choose_knee, draw_pareto, pareto_figure
from dem.accuracy import bootstrap_mean_ci, knob_sweep, override, tightest_value
from dem.config import load_config

ROOT = Path(__file__).resolve().parents[2]
PERIODIC = ROOT / "inputs/scenes/periodic_confine.yaml"
BINS = {"youngs_modulus": 3, "friction": 3}


def _leaves(tree, prefix=""):
    out = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_leaves(v, key + "."))
        else:
            out[key] = v
    return out


@pytest.fixture(scope="module")
def scene():
    return load_config(PERIODIC, "scene")


@pytest.mark.parametrize("knob,value", [("numerics.dt_safety", 0.05),
                                        ("equilibrium.unbalanced_force_tolerance", 1e-3),
                                        ("numerics.mass_scaling_quantile", 0.0)])
def test_override_changes_exactly_one_field(scene, knob, value):
    before = _leaves(scene)
    new_scene, new_bins = override(scene, BINS, knob, value)
    after = _leaves(new_scene)
    assert set(after) == set(before)
    changed = [k for k in before if before[k] != after[k]]
    assert changed == [knob]
    assert after[knob] == value
    assert new_bins == BINS
    assert _leaves(scene) == before  # the base scene is not modified in place


def test_override_property_bins_changes_only_the_bin_count(scene):
    new_scene, new_bins = override(scene, BINS, "property_bins.youngs_modulus", 5)
    assert new_bins == {"youngs_modulus": 5, "friction": 3}
    assert _leaves(new_scene) == _leaves(scene)


def test_override_refuses_unknown_knob_and_invalid_value(scene):
    with pytest.raises(ValueError, match="numerics.dt_safty"):
        override(scene, BINS, "numerics.dt_safty", 0.1)
    with pytest.raises(ValueError, match="property_bins.colour"):
        override(scene, BINS, "property_bins.colour", 2)
    # the scene schema caps dt_safety at 1: the schema check must see the new value
    with pytest.raises(ValueError, match="dt_safety"):
        override(scene, BINS, "numerics.dt_safety", 1.5)
    with pytest.raises(ValueError, match="knob 'numerics.nope'"):
        tightest_value("numerics.nope", [1, 2])


def test_tightest_ends():
    assert tightest_value("numerics.dt_safety", [0.3, 0.05, 0.1]) == 0.05
    assert tightest_value("property_bins.friction", [1, 5, 3]) == 5


def test_choose_knee_cheapest_within_tolerance():
    # errors fall with cost; with a 1 % tolerance the 0.008 row is the cheapest acceptable one
    rows = [{"value": 0.05, "cpu_s": 40.0, "error": 0.0},
            {"value": 0.1, "cpu_s": 20.0, "error": 0.004},
            {"value": 0.2, "cpu_s": 10.0, "error": 0.008},
            {"value": 0.4, "cpu_s": 5.0, "error": 0.05}]
    assert choose_knee(rows, tolerance=0.01)["value"] == 0.2
    assert choose_knee(rows, tolerance=0.1)["value"] == 0.4
    assert choose_knee(rows, tolerance=0.0)["value"] == 0.05
    # the floor is the smallest error (an ensemble's narrowest interval is not 0)
    shifted = [{**r, "error": r["error"] + 0.02} for r in rows]
    assert choose_knee(shifted, tolerance=0.005)["value"] == 0.1
    with pytest.raises(ValueError, match="tolerance"):
        choose_knee(rows, tolerance=-1.0)
    with pytest.raises(ValueError, match="cpu_s"):
        choose_knee([{"value": 1, "error": 0.0}])


def test_pareto_figure_has_one_point_per_row(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [{"value": v, "cpu_s": c, "error": e, "is_default": v == 0.2}
            for v, c, e in [(0.05, 40.0, 0.0), (0.1, 20.0, 0.004), (0.2, 10.0, 0.008)]]
    path = pareto_figure(rows, "numerics.dt_safety", tmp_path / "p.png", tolerance=0.01)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fig, ax = plt.subplots()
    runs = draw_pareto(ax, rows, "numerics.dt_safety")
    x, y = runs.get_data()
    assert len(x) == len(rows)
    assert np.allclose(x, [40.0, 20.0, 10.0]) and np.allclose(y, [0.0, 0.004, 0.008])
    assert "CPU time (s)" == ax.get_xlabel()
    plt.close(fig)


def test_bootstrap_mean_ci_brackets_the_mean_and_shrinks():
    rng = np.random.default_rng(0)
    v = rng.normal(0.4, 0.01, 400)
    lo, hi = bootstrap_mean_ci(v, 1000, 0.95, np.random.default_rng(1))
    assert lo < v.mean() < hi
    # width ~ 2 * 1.96 sigma / sqrt(n) = 2e-3; bootstrap noise at 1000 resamples is a few %, so 20 %
    assert hi - lo == pytest.approx(2 * 1.96 * v.std() / np.sqrt(v.size), rel=0.2)
    with pytest.raises(ValueError):
        bootstrap_mean_ci([0.4], 100, 0.95, np.random.default_rng(1))


def test_tiny_sweep_error_is_zero_at_tightest(scene, tmp_path):
    from dem.material import Material, sample_grains
    material = Material.from_yaml(ROOT / "inputs/materials/eglin_sand.yaml")
    grains = sample_grains(material, np.random.default_rng(3), 60)
    rows = knob_sweep(grains, material, scene, 1.0e6, "numerics.dt_safety", [0.3, 0.2], BINS, 5, tmp_path,
                      progress=lambda m: None)
    assert [r["value"] for r in rows] == [0.3, 0.2]
    tight = [r for r in rows if r["is_tightest"]]
    assert len(tight) == 1 and tight[0]["value"] == 0.2
    assert tight[0]["error"] == 0.0  # compared with itself: exactly zero
    assert all(tight[0][k] == 0.0 for k in ("err_mean_stress_Pa", "err_porosity", "err_coordination_number"))
    other = rows[0]
    assert np.isfinite(other["error"]) and other["error"] >= 0.0
    assert other["error"] == max(other["err_mean_stress_Pa"], other["err_porosity"], other["err_coordination_number"])
    # each run reached the confinement within the scene's stress tolerance
    for r in rows:
        assert abs(r["mean_stress_Pa"] / 1.0e6 - 1.0) < scene["equilibrium"]["stress_tolerance"]
        assert r["cpu_s"] > 0 and r["steps"] > 0
    assert [r["is_default"] for r in rows] == [False, True]  # the scene default is 0.2


def test_realization_spread_is_the_largest_relative_std_of_the_largest_ensemble():
    from dem.accuracy import realization_spread
    rows = [{"value": 2, "porosity": 0.4, "porosity_std": 0.1, "coordination_number": 4.0, "coordination_std": 2.0,
             "mean_stress_Pa": 1e6, "mean_stress_std": 1e5},
            {"value": 8, "porosity": 0.4, "porosity_std": 0.004, "coordination_number": 4.0, "coordination_std": 0.12,
             "mean_stress_Pa": 1e6, "mean_stress_std": 1e3}]
    # largest k only: 0.12 / 4 = 3 % beats 1 % (porosity) and 0.1 % (stress)
    assert realization_spread(rows) == pytest.approx(0.03, rel=1e-12)
