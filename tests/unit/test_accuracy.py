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


def test_realization_scatter_is_the_relative_std_of_each_quantity_of_the_largest_ensemble(tmp_path):
    """The confinement metrics' scatter comes from the largest ensemble only (not the first k)."""
    from analysis.accuracy import study_scatter
    settings = {"ensemble": {"sizes": [2, 3]}}
    ens = [{"porosity": n, "coordination_number": z, "mean_stress_Pa": 1e6} for n, z in ((0.3, 4.0), (0.5, 4.0), (0.4, 4.6))]
    # all three: porosity s 0.1 / 0.4 = 0.25 (the first two alone: 0.141 / 0.4); Z (4, 4, 4.6): 0.3464 / 4.2
    out = study_scatter(settings, {}, {}, ens, [])
    assert out[None]["porosity"] == pytest.approx(0.25) and out[None]["mean_stress_Pa"] == 0.0
    assert out[None]["coordination_number"] == pytest.approx(0.6 / np.sqrt(3) / 4.2)


def _subc_scenes():
    return {name: load_config(ROOT / f"inputs/scenes/{path}.yaml", "scene")
            for name, path in (("periodic", "periodic_confine"), ("box", "box_confine"), ("subc", "subc_confine"),
                               ("kubc_probe", "kubc_probe"), ("subc_probe", "subc_probe"))}


ALPHA = "boundary_settings.alpha_radius_factor"


def _subc_measurement(cpu, **changed):
    """A SUBC run's measurement (the metrics of dem.accuracy.metrics_of(subc, moduli=True))."""
    m = {"cpu_s": cpu, "wall_s": cpu, "steps": 100, "mean_stress_Pa": 1.0e6, "porosity": 0.40,
         "coordination_number": 4.0, "boundary_stress_error": 1e-3, "confine_cpu_s": cpu / 2, "probe_cpu_s": cpu / 2,
         "E_kubc_Pa": 1.0e9, "G_kubc_Pa": 4.0e8, "K_kubc_Pa": 6.0e8, "E_subc_Pa": 5.0e8, "G_subc_Pa": 2.0e8,
         "K_subc_Pa": 3.0e8, "E_bound_ratio": 2.0, "G_bound_ratio": 2.0, "K_bound_ratio": 2.0}
    m.update(changed)
    return m


def test_gather_gives_moduli_errors_and_the_realization_scatter_beside_them(tmp_path):
    """Errors of the moduli and bound ratios of an alpha sweep against the largest alpha, and the
    scatter of each quantity between realizations beside them (numbers worked by hand)."""
    import pandas as pd

    from analysis.accuracy import gather_study
    from dem.accuracy import DEFAULT_RUN
    scenes = _subc_scenes()
    settings = {"n_grains": 60, "sigma_c_Pa": 1.0e6, "seed": 5, "property_bins": BINS, "knee_tolerance": 0.05,
                "knobs": {"numerics.dt_safety": [0.1], ALPHA: [2.0, 8.0]}, "scatter_realizations": 3,
                "ensemble": {"sizes": [2, 3], "n_boot": 50}}

    def periodic(cpu, n):
        return {"cpu_s": cpu, "wall_s": cpu, "steps": 100, "mean_stress_Pa": 1.0e6, "porosity": n,
                "coordination_number": 4.0}
    measurements = {
        ("periodic", DEFAULT_RUN): periodic(2.0, 0.40), ("periodic", "numerics.dt_safety=0.1"): periodic(4.0, 0.41),
        # alpha 8 is the reference; the default 4 has a softer SUBC shear modulus (G ratio 1.6:
        # 20 % off), alpha 2 a softer SUBC bulk modulus (K ratio 3: 50 % off) and a looser packing
        ("subc", f"{ALPHA}=8.0"): _subc_measurement(30.0),
        ("subc", DEFAULT_RUN): _subc_measurement(20.0, G_subc_Pa=2.4e8, G_bound_ratio=1.6),
        ("subc", f"{ALPHA}=2.0"): _subc_measurement(10.0, K_subc_Pa=2.4e8, K_bound_ratio=3.0, porosity=0.42)}
    # realizations 1 and 2 of the SUBC default run: with realization 0 (the default run) the
    # G_subc values 2.4, 1.8, 1.2 (x1e8) spread by s / mean = 0.6 / 1.8 = 1/3, the G ratios 1.6,
    # 2.0, 2.4 by 0.4 / 2 = 0.2, K_subc 3.0, 2.7, 3.3 by 0.1, K ratio 2.0, 2.2, 1.8 by 0.1,
    # porosity 0.40, 0.39, 0.41 by 0.025; every other quantity is the same in all three
    scatter = [_subc_measurement(20.0, G_subc_Pa=1.8e8, G_bound_ratio=2.0, K_subc_Pa=2.7e8, K_bound_ratio=2.2,
                                 porosity=0.39),
               _subc_measurement(20.0, G_subc_Pa=1.2e8, G_bound_ratio=2.4, K_subc_Pa=3.3e8, K_bound_ratio=1.8,
                                 porosity=0.41)]
    ensemble = [periodic(1.0, n) for n in (0.39, 0.40, 0.41)]  # porosity spread 0.01 / 0.40 = 0.025
    out = gather_study(settings, scenes, measurements, ensemble, tmp_path / "a.csv", tmp_path / "d.csv",
                       tmp_path / "f", scatter)
    table = pd.read_csv(out["table"]).set_index(["knob", "value"])
    alpha = table.loc[ALPHA]
    default, small, tight = alpha.loc[4.0], alpha.loc[2.0], alpha.loc[8.0]
    assert tight["is_tightest"] and tight["error"] == 0.0 and tight["error_to_scatter"] == 0.0
    assert default["err_G_subc_Pa"] == pytest.approx(0.2) and default["err_G_bound_ratio"] == pytest.approx(0.2)
    assert default["error_moduli"] == pytest.approx(0.2) and default["error_state"] == 0.0
    assert default["scatter_G_subc_Pa"] == pytest.approx(1.0 / 3.0) and default["scatter_G_bound_ratio"] == pytest.approx(0.2)
    # the default's 20 % on the G ratio is as large as that ratio's realization scatter: not resolved
    assert default["error_to_scatter"] == pytest.approx(1.0)
    assert small["err_K_bound_ratio"] == pytest.approx(0.5) and small["error_state"] == pytest.approx(0.05)
    assert small["scatter_K_bound_ratio"] == pytest.approx(0.1) and small["scatter_porosity"] == pytest.approx(0.025)
    # alpha 2: K ratio 50 % off against a 10 % scatter, porosity 5 % against 2.5 %
    assert small["error_to_scatter"] == pytest.approx(5.0)
    assert small["scatter_E_kubc_Pa"] == 0.0 and small["err_E_kubc_Pa"] == 0.0
    # periodic knobs: the ensemble's porosity spread; the default dt is 0.01 / 0.41 off
    dt = table.loc["numerics.dt_safety"]
    assert dt.loc[0.2, "scatter_porosity"] == pytest.approx(0.025)
    assert dt.loc[0.2, "error_to_scatter"] == pytest.approx((0.01 / 0.41) / 0.025)
    defaults = pd.read_csv(out["defaults"]).set_index("knob")
    # at the 5 % tolerance only alpha 8 qualifies; at the SUBC spread (1/3, G_subc) the default
    # 4 (20 %, 20 s) is the cheapest within it, alpha 2 (50 %) is not
    assert defaults.loc[ALPHA, "knee"] == 8.0 and defaults.loc[ALPHA, "knee_at_spread"] == 4.0
    assert defaults.loc[ALPHA, "realization_spread"] == pytest.approx(1.0 / 3.0)
    assert defaults.loc["numerics.dt_safety", "realization_spread"] == pytest.approx(0.025)
    assert (tmp_path / "f" / "moduli_boundary_settings_alpha_radius_factor.png").exists()
    assert not (tmp_path / "f" / "moduli_numerics_dt_safety.png").exists()


def test_relative_scatter_and_error_to_scatter_edge_cases():
    from dem.accuracy import add_scatter, relative_scatter
    # s of (1, 2, 3) is 1, the mean 2
    assert relative_scatter([{"q": 1.0}, {"q": 2.0}, {"q": 3.0}], ["q"]) == {"q": pytest.approx(0.5)}
    with pytest.raises(ValueError, match=">= 2"):
        relative_scatter([{"q": 1.0}], ["q"])
    rows = add_scatter([{"err_q": 0.0, "err_r": 0.2, "err_mean_stress_Pa": 0.01},
                        {"err_q": 0.1, "err_r": 0.0, "err_mean_stress_Pa": 0.0}],
                       {"q": 0.0, "r": 0.1, "mean_stress_Pa": 1e-4})
    # zero scatter: no error is 0, any error is infinitely above it; the servo-held stress is
    # tabulated but its 100x (a tolerance against a tolerance) does not count
    assert rows[0]["error_to_scatter"] == pytest.approx(2.0) and rows[1]["error_to_scatter"] == np.inf
    assert rows[0]["scatter_mean_stress_Pa"] == 1e-4


def test_alpha_knob_runs_on_subc_and_sets_the_probe_scenes_too():
    from dem.accuracy import probe_scenes_for, scene_for, study_plan
    scenes = _subc_scenes()
    settings = {"n_grains": 60, "sigma_c_Pa": 1.0e6, "seed": 5, "property_bins": BINS, "knobs": {ALPHA: [2.0, 8.0]}}
    (plan,) = study_plan(settings, scenes)
    assert scene_for(ALPHA, settings) == "subc" and plan.default == 4.0 and plan.values == [2.0, 8.0, 4.0]
    assert tightest_value(ALPHA, plan.values) == 8.0  # the largest probe is the reference
    probes = probe_scenes_for(scenes, ALPHA, 8.0)
    assert {b: s["boundary_settings"]["alpha_radius_factor"] for b, s in probes.items()} == {"kubc": 8.0, "subc": 8.0}
    assert scenes["kubc_probe"]["boundary_settings"]["alpha_radius_factor"] == 4.0  # not changed in place
    # a knob of the confinement alone leaves the probes (the measuring instrument) as they are
    assert probe_scenes_for(scenes, "equilibrium.stress_tolerance", 1e-3)["subc"] == scenes["subc_probe"]
    # every scene carries boundary_settings, but a periodic run would not read them
    with pytest.raises(ValueError, match="micro-boundary"):
        study_plan({**settings, "knob_scene": {ALPHA: "periodic"}}, scenes)
    with pytest.raises(ValueError, match="alpha_radius_factor"):
        override(scenes["subc"], BINS, ALPHA, 0.0)  # the schema's exclusive minimum
    with pytest.raises(ValueError, match="scatter_realizations"):
        study_plan({**settings, "knobs": {"numerics.dt_safety": [0.1]}, "scatter_realizations": 3}, scenes)
    with pytest.raises(ValueError, match="kubc_probe"):
        study_plan(settings, {k: v for k, v in scenes.items() if k != "kubc_probe"})
    # without moduli the probe scenes are not needed
    assert study_plan({**settings, "moduli": False}, {k: v for k, v in scenes.items() if k != "kubc_probe"})


def test_a_misspelt_alpha_knob_is_refused_with_the_nearest_name(tmp_path):
    from dem.config import ConfigError, load_study_files
    text = (ROOT / "inputs/studies/ci.yaml").read_text()
    assert f"    {ALPHA}: [8.0]" in text
    path = tmp_path / "study.yaml"
    path.write_text(text.replace(f"    {ALPHA}: [8.0]", "    boundary_settings.alpha_factor: [8.0]"))
    with pytest.raises(ConfigError, match=f"accuracy.knobs.boundary_settings.alpha_factor.*did you mean '{ALPHA}'"):
        load_study_files([path])
