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


def test_tiny_sweep_jobs_reproduce_the_one_process_sweep_and_share_the_default(scene, tmp_path):
    """The workflow's one-job-per-value path (rule entry points, JSON measurements) gives the
    same numbers as the sweep in one process, and the unchanged scene (the shared default run)
    is the knob's default value: LAMMPS in one process is deterministic, so both are bit-equal."""
    from dem.accuracy import read_measurement, run_accuracy_run_rule
    from dem.material import Material
    material_path = ROOT / "inputs/materials/eglin_sand.yaml"
    material = Material.from_yaml(material_path)
    settings = {"n_grains": 60, "sigma_c_Pa": 1.0e6, "seed": 5, "property_bins": BINS,
                "knobs": {"numerics.dt_safety": [0.3, 0.2]}}
    from dem.accuracy import reference_realization
    grains = reference_realization(material, settings)
    rows = knob_sweep(grains, material, scene, 1.0e6, "numerics.dt_safety", [0.3, 0.2], BINS, 5, tmp_path / "one",
                      progress=lambda m: None)
    assert [r["value"] for r in rows] == [0.3, 0.2] and [r["is_default"] for r in rows] == [False, True]
    loose, tight = rows
    # a different time step sends the packing to another state: the loose row differs from the
    # tightest (the error is measured against the other run, not against itself)
    assert loose["error"] > 0.0 and not loose["is_tightest"] and tight["is_tightest"]
    assert loose["err_porosity"] == pytest.approx(abs(loose["porosity"] / tight["porosity"] - 1.0), rel=1e-12)
    for knob, value, row in ((None, None, tight), ("numerics.dt_safety", 0.3, loose)):
        out = tmp_path / "jobs" / f"{value}.json"
        run_accuracy_run_rule(settings, material_path, scene, knob, value, None, out, tmp_path / f"{value}.log")
        m = read_measurement(out)
        for key in ("steps", "mean_stress_Pa", "porosity", "coordination_number"):
            assert m[key] == row[key], (knob, key)
        assert not out.with_suffix(".work").exists()  # the run folder is removed


def test_gather_pairs_each_value_with_its_run(scene, tmp_path):
    """Two knobs of one scene share its default run; each other value reads its own run; the
    errors are against the tightest value's run (numbers worked by hand)."""
    import pandas as pd

    from analysis.accuracy import gather_study
    from dem.accuracy import DEFAULT_RUN, plan_runs, study_plan
    settings = {"n_grains": 60, "sigma_c_Pa": 1.0e6, "seed": 5, "property_bins": BINS, "knee_tolerance": 0.05,
                "knobs": {"numerics.dt_safety": [0.1, 0.4], "property_bins.friction": [1, 5]}}
    scenes = {"periodic": scene}
    runs = plan_runs(study_plan(settings, scenes))
    # the defaults (dt_safety 0.2, 3 friction bins) are appended and both are one run
    assert sorted(runs) == sorted([("periodic", DEFAULT_RUN), ("periodic", "numerics.dt_safety=0.1"),
                                   ("periodic", "numerics.dt_safety=0.4"), ("periodic", "property_bins.friction=1"),
                                   ("periodic", "property_bins.friction=5")])

    def m(cpu, p, n, z):
        return {"cpu_s": cpu, "wall_s": cpu, "steps": 100, "mean_stress_Pa": p, "porosity": n,
                "coordination_number": z}
    measurements = {("periodic", DEFAULT_RUN): m(2.0, 1.00e6, 0.40, 4.0),
                    ("periodic", "numerics.dt_safety=0.1"): m(4.0, 1.00e6, 0.41, 4.0),
                    ("periodic", "numerics.dt_safety=0.4"): m(1.0, 1.00e6, 0.451, 4.0),
                    ("periodic", "property_bins.friction=1"): m(1.5, 0.98e6, 0.40, 4.0),
                    ("periodic", "property_bins.friction=5"): m(3.0, 1.00e6, 0.40, 4.4)}
    out = gather_study(settings, scenes, measurements, [], tmp_path / "a.csv", tmp_path / "d.csv", tmp_path / "f")
    table = pd.read_csv(out["table"]).set_index(["knob", "value"])
    dt = table.loc["numerics.dt_safety"]
    # tightest dt 0.1 (porosity 0.41): the default 0.40 is 1/41 off, 0.4 is 0.041/0.41 = 10 % off
    assert dt.loc[0.1, "error"] == 0.0
    assert dt.loc[0.2, "error"] == pytest.approx(0.01 / 0.41, rel=1e-12) and dt.loc[0.2, "is_default"]
    assert dt.loc[0.4, "error"] == pytest.approx(0.1, rel=1e-12)
    fr = table.loc["property_bins.friction"]
    # tightest: 5 bins (Z 4.4); 3 bins (the default run) and 1 bin are 0.4/4.4 and 2 % / 0.4/4.4 off
    assert fr.loc[5, "error"] == 0.0
    assert fr.loc[3, "error"] == pytest.approx(0.4 / 4.4, rel=1e-12) and fr.loc[3, "cpu_s"] == 2.0
    assert fr.loc[1, "err_mean_stress_Pa"] == pytest.approx(0.02, rel=1e-12)
    defaults = pd.read_csv(out["defaults"]).set_index("knob")
    # within 5 % of the tightest: dt 0.2 (2.4 %, 2 s) is cheaper than 0.1; 0.4 (10 %) is out
    assert defaults.loc["numerics.dt_safety", "knee"] == 0.2
    assert defaults.loc["property_bins.friction", "knee"] == 5  # 1 and 3 bins are 9 % off
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == ["pareto_numerics_dt_safety.png",
                                                                 "pareto_property_bins_friction.png"]
    with pytest.raises(ValueError, match="numerics.dt_safety=0.4"):
        gather_study(settings, scenes, {k: v for k, v in measurements.items() if k[1] != "numerics.dt_safety=0.4"},
                     [], tmp_path / "b.csv", tmp_path / "e.csv", tmp_path / "g")


def test_realization_spread_is_the_largest_relative_std_of_the_largest_ensemble():
    from dem.accuracy import realization_spread
    rows = [{"value": 2, "porosity": 0.4, "porosity_std": 0.1, "coordination_number": 4.0, "coordination_std": 2.0,
             "mean_stress_Pa": 1e6, "mean_stress_std": 1e5},
            {"value": 8, "porosity": 0.4, "porosity_std": 0.004, "coordination_number": 4.0, "coordination_std": 0.12,
             "mean_stress_Pa": 1e6, "mean_stress_std": 1e3}]
    # largest k only: 0.12 / 4 = 3 % beats 1 % (porosity) and 0.1 % (stress)
    assert realization_spread(rows) == pytest.approx(0.03, rel=1e-12)
