"""What accuracy costs in time: one-knob sweeps against the tightest setting, and the cost of
each contact effect per time step.

Knob sweeps (:func:`knob_sweep`).  On one fixed reference realization and scene, one numerical
knob is changed alone (every other field of the scene stays as it is) and the run is repeated
for each value.  Each run records its CPU time (``time.process_time`` of this process, which
runs LAMMPS in-process; serial), its wall time, its time steps, and the results that matter:

* confinement (periodic cell or box): mean stress p (Pa), porosity n, coordination number Z;
* SUBC confinement from a box restart: the same, with p the contact-based stress average over
  the alpha-shape volume, and the boundary stress error |p - sigma_c| / sigma_c;
* isotropic compression with crushing (d_min): crushed mass fraction, grain count and the
  d50 of the grain-size distribution (by book mass).

The *tightest* setting of each knob is the end of its range that is closest to the exact
answer (``TIGHTEST``: smallest time-step safety factor, inertial number, mass-scaling
quantile, damping, boundary skin, tolerance and d_min; most property bins).  The error of a
result is its relative difference to the tightest run, |m - m_tight| / |m_tight|; the
primary ``error`` of a row is the largest of those relative errors (so it is exactly 0 at the
tightest value, and a knob cannot hide a wrong porosity behind a right stress).

Ensemble size (:func:`ensemble_sweep`): the width of the 95 % interval of the ensemble-mean
porosity from the first k realizations, against the total CPU time of those k confinements.
Both a percentile bootstrap and a Student-t interval are tabulated; the error of k is the
Student-t width relative to the mean (the bootstrap of 2-4 values has at most k^k distinct
resamples and is far too narrow there).  The realization spread (:func:`realization_spread`)
is the noise floor of every one-realization knob comparison.

Knee (:func:`analysis.accuracy.choose_knee`): the cheapest value whose error is at most the
study's ``knee_tolerance`` (relative; see that function).

Effects (:func:`effects_cost`): one dense periodic packing is confined once; its final
positions are written to a LAMMPS data file, and every variant (no effects, friction,
friction+rolling, friction+cohesion, friction+Cundall damping, SUBC coupling) is set up from
that file with :func:`dem.engine.setup_commands` in the same process and timed over the same
number of steps at a fixed cell.  The variants start without contact history, so friction
and rolling springs build up during the warm-up steps that precede the timed ones.
"""
from __future__ import annotations

import copy
import math
import os
import time
from pathlib import Path

import numpy as np

from scipy.stats import t as student_t

from dem.config import ConfigError, validate

# Which end of a knob's range is the most accurate: 'min' or 'max'.
TIGHTEST = {
    "numerics.dt_safety": "min",
    "numerics.inertial_number": "min",
    "numerics.mass_scaling_quantile": "min",   # 0 = no added inertia
    "numerics.damping": "min",                 # least non-physical dissipation
    "numerics.gas_rate_factor": "min",
    "numerics.servo_band": "min",
    "numerics.neighbor_skin": "max",           # never changes results (check yes); cost only
    "numerics.check_interval": "min",
    "numerics.boundary_skin": "min",
    "numerics.boundary_every": "min",
    "equilibrium.stress_tolerance": "min",
    "equilibrium.unbalanced_force_tolerance": "min",
    "property_bins.youngs_modulus": "max",
    "property_bins.friction": "max",
    "crushing.d_min": "min",
    "crushing.check_interval": "min",
}

CONFINE_METRICS = ("mean_stress_Pa", "porosity", "coordination_number")
SUBC_METRICS = ("mean_stress_Pa", "porosity", "coordination_number")
CRUSH_METRICS = ("crushed_mass_fraction", "d50_m", "d10_m")


def tightest_value(knob: str, values):
    """The tightest of ``values`` for ``knob`` (see ``TIGHTEST``); ValueError for an unknown knob."""
    if knob not in TIGHTEST:
        raise ValueError(f"knob '{knob}': no tightest end is known; allowed knobs: {sorted(TIGHTEST)}")
    if len(values) == 0:
        raise ValueError(f"knob '{knob}': values must be a non-empty list")
    return min(values) if TIGHTEST[knob] == "min" else max(values)


def _get(tree: dict, parts: list[str], knob: str):
    node = tree
    for p in parts:
        if not isinstance(node, dict) or p not in node:
            raise ValueError(f"knob '{knob}': field '{p}' does not exist in the scene "
                             f"(a knob must name an existing field, e.g. 'numerics.dt_safety')")
        node = node[p]
    return node


def knob_default(scene: dict, property_bins: dict, knob: str):
    """The current value of ``knob`` in the scene (or in property_bins for 'property_bins.*')."""
    parts = knob.split(".")
    if parts[0] == "property_bins":
        return _get(property_bins, parts[1:], knob)
    return _get(scene, parts, knob)


def override(scene: dict, property_bins: dict, knob: str, value) -> tuple[dict, dict]:
    """Copies of (scene, property_bins) with exactly one field, ``knob``, set to ``value``.

    knob: dotted path of an existing field, e.g. 'numerics.dt_safety',
    'equilibrium.unbalanced_force_tolerance', 'crushing.d_min' (scene) or
    'property_bins.youngs_modulus' (atom-type bins).  The new scene is validated against the
    scene schema.  Raises ValueError naming the knob for an unknown field or a value the
    schema refuses.
    """
    if not isinstance(knob, str) or not knob or "." not in knob:
        raise ValueError(f"knob {knob!r}: expected a dotted field path such as 'numerics.dt_safety'")
    parts = knob.split(".")
    scene, bins = copy.deepcopy(scene), copy.deepcopy(property_bins)
    if parts[0] == "property_bins":
        if len(parts) != 2 or parts[1] not in bins:
            raise ValueError(f"knob '{knob}': property_bins has fields {sorted(bins)}")
        if not (isinstance(value, (int, np.integer)) and value >= 1):
            raise ValueError(f"knob '{knob}': a bin count must be an integer >= 1, got {value!r}")
        bins[parts[1]] = int(value)
        return scene, bins
    parent = _get(scene, parts[:-1], knob)
    if not isinstance(parent, dict) or parts[-1] not in parent:
        raise ValueError(f"knob '{knob}': field '{parts[-1]}' does not exist in the scene "
                         f"(fields of '{'.'.join(parts[:-1])}': {sorted(parent) if isinstance(parent, dict) else []})")
    old = parent[parts[-1]]
    parent[parts[-1]] = type(old)(value) if isinstance(old, (int, float)) and not isinstance(old, bool) else value
    try:
        validate(scene, "scene", f"scene '{scene.get('name')}' with knob '{knob}' = {value!r}")
    except ConfigError as err:
        raise ValueError(str(err)) from err
    return scene, bins


def _add_errors(rows: list[dict], metrics, knob: str, values) -> list[dict]:
    tight = tightest_value(knob, values)
    ref = next(r for r in rows if r["value"] == tight)
    for r in rows:
        errs = []
        for m in metrics:
            scale = abs(ref[m])
            if not (math.isfinite(r[m]) and math.isfinite(ref[m])):
                raise RuntimeError(f"knob '{knob}' = {r['value']!r}: metric '{m}' is not finite")
            e = abs(r[m] - ref[m]) / scale if scale > 0 else abs(r[m] - ref[m])
            r[f"err_{m}"] = e
            errs.append(e)
        if "boundary_stress_error" in r:
            # an error already: compared by absolute difference, not in the relative maximum
            r["err_boundary_stress_error"] = abs(r["boundary_stress_error"] - ref["boundary_stress_error"])
        r["error"] = max(errs)
        r["is_tightest"] = r["value"] == tight
    return rows


def timed(fn):
    """(fn(), CPU seconds of this process, wall seconds) of one call of ``fn``."""
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c0, time.perf_counter() - w0


def _quiet(msg):
    pass


def _confine_row(realization, material, scene, sigma_c, bins, seed, workdir) -> tuple[dict, float, float]:
    from dem.confine import confine
    result, cpu, wall = timed(lambda: confine(realization, material, scene, sigma_c, bins, seed, workdir,
                                               progress=_quiet))
    s = result.summary
    return {"steps": int(s["steps"]), **{m: float(s[m]) for m in CONFINE_METRICS}}, cpu, wall


def knob_sweep(reference_realization: dict, material, base_scene: dict, sigma_c: float, knob: str, values: list,
               property_bins: dict, seed: int, workdir, *, default=None, box_scene: dict | None = None,
               path_level_Pa: float | None = None, progress=print) -> list[dict]:
    """Run ``base_scene`` once per value of ``knob`` (changed alone) and compare with the tightest.

    reference_realization: dict of (N,) arrays (diameter m, youngs_modulus Pa,
    friction_angle_deg, survival_draw) of one realization.  material: dem.material.Material.
    base_scene: validated scene; its ``boundary`` decides the run:

    * 'periodic' or 'walls' (path 'confine'): :func:`dem.confine.confine` to sigma_c (Pa);
    * 'subc': the realization is box-confined once with ``box_scene`` (restart), then
      :func:`dem.micro_run.subc_confine` runs per value (its CPU time only is counted);
    * a periodic scene listing 'crushing': confined once, then per value an isotropic
      compression with crushing to ``path_level_Pa`` (:class:`dem.paths.PeriodicPath`).

    Returns one row per value: knob, value, cpu_s, wall_s, steps, the metrics, ``err_<metric>``
    (relative to the tightest value's run), ``error`` (largest of them), is_default, is_tightest.
    """
    values = list(values)
    if len(values) < 1:
        raise ValueError(f"knob '{knob}': values must be a non-empty list")
    if len(set(values)) != len(values):
        raise ValueError(f"knob '{knob}': values must be distinct, got {values}")
    tightest_value(knob, values)
    default = knob_default(base_scene, property_bins, knob) if default is None else default
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    boundary = base_scene["boundary"]
    crushing = "crushing" in base_scene.get("effects", ())
    rows = []
    if boundary == "subc":
        metrics, runner = SUBC_METRICS, _subc_runner(reference_realization, material, box_scene, sigma_c,
                                                     property_bins, seed, workdir)
    elif crushing:
        if path_level_Pa is None:
            raise ValueError("knob_sweep: a crushing scene needs path_level_Pa (the isotropic stress, Pa)")
        metrics, runner = CRUSH_METRICS, _crush_runner(reference_realization, material, base_scene, sigma_c,
                                                       property_bins, seed, workdir, path_level_Pa)
    else:
        metrics, runner = CONFINE_METRICS, None
    for k, value in enumerate(values):
        scene, bins = override(base_scene, property_bins, knob, value)
        run_dir = workdir / f"{knob.replace('.', '_')}_{k}"
        if runner is None:
            row, cpu, wall = _confine_row(reference_realization, material, scene, sigma_c, bins, seed, run_dir)
        else:
            row, cpu, wall = runner(scene, bins, run_dir)
        row = {"knob": knob, "value": value, "scene": base_scene.get("name"), "cpu_s": cpu, "wall_s": wall,
               **row, "is_default": value == default}
        progress(f"[accuracy] {knob} = {value!r}: cpu {cpu:.2f} s, {row['steps']} steps, "
                 + ", ".join(f"{m} {v:.6g}" for m, v in row.items() if m in metrics or m == "boundary_stress_error"))
        rows.append(row)
    return _add_errors(rows, metrics, knob, values)


def _subc_runner(realization, material, box_scene, sigma_c, bins, seed, workdir):
    """A box restart made once; then one SUBC confinement per scene."""
    from dem.confine import confine
    from dem.micro_run import subc_confine
    if box_scene is None:
        raise ValueError("knob_sweep: a 'subc' scene needs box_scene (the box confinement it continues)")
    from dem.engine import AtomTypes
    restart = Path(workdir) / "box.restart"
    box = confine(realization, material, box_scene, sigma_c, bins, seed, Path(workdir) / "box",
                  restart_path=str(restart), progress=_quiet)
    # the pair model is issued again after the restart is read (dem.engine.restart_commands):
    # without it a restart can come back with wrong contact forces
    types = AtomTypes.from_state(box.arrays, material.poisson_ratio, material.restitution)
    solid = 4.0 / 3.0 * math.pi * float(np.sum((0.5 * np.asarray(realization["diameter"])) ** 3))

    def run(scene, _bins, run_dir):
        def go():
            r, final = subc_confine(restart, scene, sigma_c, material.density, progress=_quiet, types=types)
            try:
                z = r.engine.compute_scalar("coordination")
                return final, z, r.volume()
            finally:
                r.close()
        (final, z, volume), cpu, wall = timed(go)
        p = float(final["mean_stress_Pa"])
        return {"steps": int(final["step"]), "mean_stress_Pa": p, "porosity": 1.0 - solid / volume,
                "coordination_number": float(z), "boundary_stress_error": abs(p - sigma_c) / sigma_c}, cpu, wall
    return run


def _mass_quantile(diameter, mass, q: float) -> float:
    """Diameter (m) below which the fraction q of the (book) mass lies."""
    order = np.argsort(diameter)
    cum = np.cumsum(np.asarray(mass, dtype=float)[order])
    return float(np.asarray(diameter)[order][np.searchsorted(cum, q * cum[-1])])


def _crush_runner(realization, material, scene, sigma_c, bins, seed, workdir, level):
    """A periodic confinement made once (with the scene's numerics); one crushing path per scene."""
    from dem.confine import confine
    from dem.paths import PeriodicPath
    restart = Path(workdir) / "periodic.restart"
    base = copy.deepcopy(scene)
    base["effects"] = [e for e in base["effects"] if e != "crushing"]
    base["path"] = "confine"
    base.setdefault("numerics", {}).setdefault("initial_solid_fraction", 0.30)
    base["numerics"].setdefault("target_solid_fraction", 0.60)
    state = confine(realization, material, base, sigma_c, bins, seed, Path(workdir) / "confine",
                    restart_path=str(restart), progress=_quiet).arrays

    def run(sc, _bins, run_dir):
        def go():
            with PeriodicPath(restart, sc, material, state, seed=seed, progress=_quiet) as path:
                res = path.isotropic([float(level)])
                snap = path.psd_snapshots[-1]
                return res, snap
        (res, snap), cpu, wall = timed(go)
        return {"steps": int(res.summary["steps"]), "crushed_mass_fraction": float(res.summary["crushed_mass_fraction"]),
                "n_grains": int(res.summary["n_grains"]),
                "d50_m": _mass_quantile(snap["diameter"], snap["mass"], 0.5),
                "d10_m": _mass_quantile(snap["diameter"], snap["mass"], 0.1)}, cpu, wall
    return run


def bootstrap_mean_ci(values, n_boot: int, level: float, rng: np.random.Generator) -> tuple[float, float]:
    """Percentile bootstrap interval (low, high) of the mean of ``values`` (1-D, >= 2 finite)."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size < 2 or not np.all(np.isfinite(v)):
        raise ValueError(f"bootstrap_mean_ci: values must be >= 2 finite numbers, got {values!r}")
    means = v[rng.integers(0, v.size, size=(int(n_boot), v.size))].mean(axis=1)
    return (float(np.quantile(means, 0.5 * (1.0 - level))), float(np.quantile(means, 0.5 * (1.0 + level))))


def ensemble_sweep(material, scene: dict, sigma_c: float, n_grains: int, sizes: list[int], property_bins: dict,
                   seed: int, workdir, *, n_boot: int = 2000, level: float = 0.95, progress=print) -> list[dict]:
    """Ensemble size against CPU time: max(sizes) realizations of ``n_grains`` grains are sampled
    and confined once each; for each k in sizes the first k give the mean porosity, its bootstrap
    interval (``level``, ``n_boot`` resamples) and the summed CPU time.

    Rows: knob 'ensemble.n_realizations', value k, cpu_s, wall_s, steps (summed), porosity
    (ensemble mean), ci_low, ci_high, ci_width (bootstrap), porosity_std (sample std of the k
    porosities), t_ci_width (Student-t interval, 2 t_{k-1} s / sqrt(k)), coordination_number,
    coordination_std, mean_stress_Pa, mean_stress_std, err_porosity = |mean_k - mean_K| / mean_K,
    error = t_ci_width / mean_K (relative interval width; no finite ensemble has a zero error).
    """
    from dem.material import sample_grains
    sizes = sorted(int(k) for k in sizes)
    if sizes[0] < 2:
        raise ValueError(f"ensemble sizes must be >= 2 (a bootstrap interval needs two realizations), got {sizes}")
    rng = np.random.default_rng(seed)
    results = []
    for i in range(sizes[-1]):
        grains = sample_grains(material, rng, int(n_grains))
        row, cpu, wall = _confine_row(grains, material, scene, sigma_c, property_bins, seed + 1 + i,
                                      Path(workdir) / f"ensemble_{i}")
        results.append((row, cpu, wall))
        progress(f"[accuracy] ensemble realization {i}: cpu {cpu:.2f} s, porosity {row['porosity']:.5f}")
    poro = np.array([r[0]["porosity"] for r in results])
    coord = np.array([r[0]["coordination_number"] for r in results])
    stress = np.array([r[0]["mean_stress_Pa"] for r in results])
    boot = np.random.default_rng(seed + 7919)
    full = poro.mean()
    rows = []
    for k in sizes:
        lo, hi = bootstrap_mean_ci(poro[:k], n_boot, level, boot)
        rows.append({"knob": "ensemble.n_realizations", "value": k, "scene": scene.get("name"),
                     "cpu_s": float(sum(r[1] for r in results[:k])), "wall_s": float(sum(r[2] for r in results[:k])),
                     "steps": int(sum(r[0]["steps"] for r in results[:k])), "porosity": float(poro[:k].mean()),
                     "ci_low": lo, "ci_high": hi, "ci_width": hi - lo,
                     "porosity_std": float(poro[:k].std(ddof=1)),
                     "t_ci_width": 2.0 * float(student_t.ppf(0.5 * (1.0 + level), k - 1)) * float(poro[:k].std(ddof=1))
                     / math.sqrt(k),
                     "coordination_number": float(coord[:k].mean()), "coordination_std": float(coord[:k].std(ddof=1)),
                     "mean_stress_Pa": float(stress[:k].mean()), "mean_stress_std": float(stress[:k].std(ddof=1)),
                     "err_porosity": abs(poro[:k].mean() - full) / full,
                     "is_tightest": k == sizes[-1]})
    for r in rows:
        r["error"] = r["t_ci_width"] / full
    return rows


def realization_spread(ensemble_rows: list[dict]) -> float:
    """Largest relative standard deviation between realizations of the confinement metrics
    (porosity, coordination number, mean stress) in the largest ensemble of ensemble_sweep rows.

    A one-realization knob error below it cannot be told apart from the chaos of a packing's
    trajectory (any change of a knob sends one realization to another, equally likely packing).
    """
    big = max(ensemble_rows, key=lambda r: r["value"])
    return max(big["porosity_std"] / big["porosity"], big["coordination_std"] / big["coordination_number"],
               big["mean_stress_std"] / big["mean_stress_Pa"])


# --------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------

STUDY_KEYS = {
    "n_grains": "grains in the reference realization",
    "sigma_c_Pa": "confinement (Pa)",
    "seed": "seed of the realization and placements",
    "property_bins": "{youngs_modulus, friction} atom-type bins of the base runs",
    "knobs": "{knob path: [values]} swept one at a time",
    "knob_scene": "optional {knob path: scene name}; default 'subc' for boundary_* knobs, "
                  "'crushing' for crushing.* knobs, otherwise 'periodic'",
    "ensemble": "optional {n_grains, sizes: [k...], n_boot, level, default (the study's realizations)}",
    "crushing_level_Pa": "isotropic stress of the d_min sweep (Pa), needed with crushing.* knobs",
    "knee_tolerance": "relative error of the knee rule (see analysis.accuracy.choose_knee)",
}


def _scene_for(knob: str, settings: dict) -> str:
    explicit = (settings.get("knob_scene") or {}).get(knob)
    if explicit:
        return explicit
    if knob.startswith("numerics.boundary_"):
        return "subc"
    if knob.startswith("crushing."):
        return "crushing"
    return "periodic"


def _cached(path: Path, values, sweep) -> list[dict]:
    """Rows of one sweep from ``path`` when it holds exactly ``values``; else run ``sweep`` and store them.

    A study interrupted after some knobs resumes at the next knob (a knob is the unit of work).
    The cache lives in the study's work folder; delete it to measure again.
    """
    import pandas as pd
    if path.exists():
        df = pd.read_csv(path)
        if sorted(df["value"].tolist()) == sorted(float(v) for v in values):
            rows = df.to_dict("records")
            for r in rows:  # integer knobs come back as floats from the CSV
                match = [v for v in values if float(v) == r["value"]]
                r["value"] = match[0]
            return rows
    rows = sweep()
    path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(path, index=False)
    return rows


def run_accuracy_study(settings: dict, material_path, scenes: dict, out_dir, progress=print) -> dict:
    """All sweeps of ``settings`` (keys: ``STUDY_KEYS``), with tables and Pareto figures.

    scenes: name -> scene file path or validated scene dict; 'periodic' is required, 'box' and
    'subc' for SUBC knobs, 'crushing' for crushing.* knobs.  Writes into out_dir:
    ``accuracy.csv`` (all rows), ``pareto_<knob>.png`` (one per knob), ``defaults.csv``
    (knob, current default, knee value, tightest value, their errors and CPU times).
    Returns {'table': path, 'defaults': path, 'figures': {knob: path}}.
    """
    import pandas as pd

    from analysis.accuracy import choose_knee, defaults_rows, pareto_figure, write_table
    from dem.config import load_config
    from dem.material import Material, sample_grains

    for key in ("n_grains", "sigma_c_Pa", "seed", "property_bins", "knobs"):
        if key not in settings:
            raise ValueError(f"accuracy settings: missing key '{key}' ({STUDY_KEYS[key]})")
    unknown = set(settings) - set(STUDY_KEYS)
    if unknown:
        raise ValueError(f"accuracy settings: unknown key(s) {sorted(unknown)}; allowed: {sorted(STUDY_KEYS)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    material = Material.from_yaml(material_path)
    loaded = {name: (load_config(s, "scene") if isinstance(s, (str, os.PathLike)) else s)
              for name, s in scenes.items()}
    if "periodic" not in loaded:
        raise ValueError("scenes: 'periodic' is required")
    seed, sigma_c, bins = int(settings["seed"]), float(settings["sigma_c_Pa"]), dict(settings["property_bins"])
    realization = sample_grains(material, np.random.default_rng(seed), int(settings["n_grains"]))
    tolerance = float(settings.get("knee_tolerance", 0.01))
    all_rows, figures, knees = [], {}, []
    work = out / "work"
    for knob, values in settings["knobs"].items():
        name = _scene_for(knob, settings)
        if name not in loaded:
            raise ValueError(f"knob '{knob}' runs scene '{name}', which scenes does not give")
        scene = loaded[name]
        default = knob_default(scene, bins, knob)
        values = list(values)
        if default not in values:  # the default is always measured, to be marked on the curve
            values.append(default)
        rows = _cached(work / f"{knob}.rows.csv", values, lambda: knob_sweep(
            realization, material, scene, sigma_c, knob, values, bins, seed, work / knob, default=default,
            box_scene=loaded.get("box"), path_level_Pa=settings.get("crushing_level_Pa"), progress=progress))
        all_rows += rows
        knees.append((knob, rows, default))
    ens = settings.get("ensemble")
    if ens:
        default = ens.get("default")
        sizes = sorted(set(int(k) for k in ens["sizes"]) | ({int(default)} if default is not None else set()))
        rows = _cached(work / "ensemble.rows.csv", sizes, lambda: ensemble_sweep(
            material, loaded["periodic"], sigma_c, int(ens.get("n_grains", settings["n_grains"])), sizes, bins, seed,
            work / "ensemble", n_boot=int(ens.get("n_boot", 2000)), level=float(ens.get("level", 0.95)),
            progress=progress))
        for r in rows:
            r["is_default"] = default is not None and r["value"] == default
        all_rows += rows
        knees.append(("ensemble.n_realizations", rows, default))
    table = write_table(all_rows, out / "accuracy.csv")
    drows = defaults_rows(knees, tolerance)
    if ens:
        # the knee again with the tolerance raised to the realization spread: the knee a
        # one-realization comparison can resolve
        spread = realization_spread(rows)
        for d, (knob, krows, _) in zip(drows, knees):
            d["realization_spread"] = spread
            d["knee_at_spread"] = choose_knee(krows, max(tolerance, spread))["value"] \
                if knob != "ensemble.n_realizations" else d["knee"]
    defaults = out / "defaults.csv"
    pd.DataFrame(drows).to_csv(defaults, index=False)
    spread = realization_spread(rows) if ens else None
    for knob, krows, _ in knees:
        ensemble = knob == "ensemble.n_realizations"
        figures[knob] = pareto_figure(
            krows, knob, out / f"pareto_{knob.replace('.', '_')}.png", tolerance=tolerance,
            spread=None if ensemble else spread,
            error_label="relative 95 % t-interval width of mean porosity (-)" if ensemble else None)
    return {"table": str(table), "defaults": str(defaults), "figures": {k: str(v) for k, v in figures.items()}}


# --------------------------------------------------------------------------------------
# Effects and their cost
# --------------------------------------------------------------------------------------

EFFECT_VARIANTS = {
    "none": (),
    "friction": ("friction",),
    "friction+rolling": ("friction", "rolling"),
    "friction+cohesion": ("friction", "cohesion"),
    "friction+cundall_damping": ("friction", "cundall_damping"),
}


def effects_cost(material, realization: dict, scene: dict, sigma_c: float, property_bins: dict, seed: int, workdir,
                 *, steps: int, warmup: int, cohesion: dict, rolling: dict, subc_scene: dict | None = None,
                 repeats: int = 3, progress=print) -> list[dict]:
    """Cost per time step of each effect on one dense periodic packing, all in this process.

    The realization is confined once with ``scene`` (periodic) to sigma_c (Pa); its final
    positions and radii go to a data file; each variant of ``EFFECT_VARIANTS`` (and SUBC
    coupling through :class:`dem.micro_run.MicroRun` when ``subc_scene`` is given, with the
    subc scene's effects) is set up from it, run ``warmup`` steps, then timed over ``steps``
    ``repeats`` times (the fastest timing is kept).
    cohesion: {'surface_energy': J/m^2, 'viscoelastic_damping': 1/(s m)}; rolling: {'stiffness', 'damping', 'friction'} (the
    scene fields of the same name).  Rows: variant, effects, n_grains, steps, cpu_s, wall_s,
    us_per_step (wall), atom_steps_per_s (wall), cpu_us_per_step, atom_steps_per_cpu_s,
    relative_to_none (CPU per step over that of 'none'), status
    ('ok', or the first line of LAMMPS' message when it refuses the model; such a row has no
    timings).
    """
    from dem.confine import confine
    from dem.engine import AtomTypes, Engine, mass_scaling, rayleigh_time_step, setup_commands, write_data_file
    from dem.micro_run import MicroRun, isotropic

    if steps < 1 or warmup < 0 or repeats < 1:
        raise ValueError(f"steps and repeats must be >= 1 and warmup >= 0, got {steps}, {repeats}, {warmup}")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    res = confine(realization, material, scene, sigma_c, property_bins, seed, workdir / "confine", progress=_quiet)
    a = res.arrays
    order = np.argsort(a["id"])
    radii, positions, atype = a["radius"][order], a["position"][order], a["type"][order]
    types = AtomTypes(a["type_youngs_modulus"], a["type_friction"], material.poisson_ratio, material.restitution)
    n = scene["numerics"]
    densities, r_dt = mass_scaling(radii, material.density, n["mass_scaling_quantile"])
    dt = rayleigh_time_step(r_dt, material.density, float(types.youngs_modulus.max()), material.poisson_ratio,
                            n["dt_safety"])
    bounds = np.asarray(a["box"], dtype=float)
    data = workdir / "packing.data"
    write_data_file(data, positions, radii, atype, densities, bounds, types.n_types)
    skin = n["neighbor_skin"] * 2.0 * float(radii.mean())
    rows, live = [], []  # live: (row, advance function, closer) of every model that set up
    try:
        for label, effects in EFFECT_VARIANTS.items():
            cmds = setup_commands("periodic", bounds, str(data), types, effects, n, dt, skin, cohesion, rolling)
            engine = Engine(None)
            try:
                engine.run_commands(cmds)
            except Exception as err:  # LAMMPS refuses the model: the row says so
                engine.close()
                rows.append({"variant": label, "effects": "+".join(effects), "n_grains": len(radii),
                             "steps": 0, "status": f"refused by LAMMPS: {str(err).splitlines()[0]}"})
                progress(f"[effects] {label}: {rows[-1]['status']}")
                continue
            engine.run(0)
            row = {"variant": label, "effects": "+".join(effects) or "-", "status": "ok"}
            rows.append(row)
            live.append((row, (lambda e: lambda k: e.run(k, setup=False))(engine), engine))
        if subc_scene is not None:
            run = MicroRun.from_data_file(data, bounds, types, subc_scene, material.density, sigma_c, dt,
                                          stress=isotropic(sigma_c), progress=_quiet)
            row = {"variant": "subc_coupling+" + "+".join(subc_scene["effects"]),
                   "effects": "+".join(subc_scene["effects"]), "status": "ok"}
            rows.append(row)
            live.append((row, run.advance, run))
        for _, advance, _ in live:
            advance(warmup)
        # repeats interleaved over the variants, the fastest kept: a load that other processes
        # put on the machine only ever adds time, and drifts alike over all variants
        timings = {id(row): [] for row, _, _ in live}
        for _ in range(repeats):
            for row, advance, _ in live:
                timings[id(row)].append(timed(lambda: advance(steps))[1:])
        for row, _, model in live:
            natoms = model.natoms if hasattr(model, "natoms") else model.engine.natoms
            if natoms != len(radii):
                raise RuntimeError(f"effects variant '{row['variant']}' lost {len(radii) - natoms} grains")
            cpu = min(t[0] for t in timings[id(row)])
            wall = min(t[1] for t in timings[id(row)])
            row.update({"n_grains": natoms, "steps": steps, "repeats": repeats, "cpu_s": cpu, "wall_s": wall,
                        "us_per_step": 1e6 * wall / steps, "cpu_us_per_step": 1e6 * cpu / steps,
                        "atom_steps_per_s": natoms * steps / wall, "atom_steps_per_cpu_s": natoms * steps / cpu})
            progress(f"[effects] {row['variant']}: {row['us_per_step']:.1f} us/step ({row['status']})")
    finally:
        for _, _, model in live:
            model.close()
    # CPU time of this process: on a shared machine the wall time also counts the time slices
    # other processes take, the CPU time does not
    base = next(r["cpu_us_per_step"] for r in rows if r["variant"] == "none")  # 'none' is never refused
    for r in rows:
        if r["status"].startswith("ok"):
            r["relative_to_none"] = r["cpu_us_per_step"] / base
    return rows


def main(argv=None) -> None:
    """``python -m dem.accuracy SETTINGS.yaml OUT_DIR``: run :func:`run_accuracy_study`.

    SETTINGS.yaml holds ``material`` (card path), ``scenes`` (name -> scene path), and
    ``settings`` (the keys of ``STUDY_KEYS``); relative paths are taken from the current folder.
    """
    import argparse
    import json

    from dem.config import read_yaml
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("settings")
    ap.add_argument("out_dir")
    args = ap.parse_args(argv)
    spec = read_yaml(args.settings)
    for key in ("material", "scenes", "settings"):
        if key not in spec:
            raise ValueError(f"{args.settings}: missing key '{key}'")
    paths = run_accuracy_study(spec["settings"], spec["material"], spec["scenes"], args.out_dir)
    print(json.dumps(paths, indent=1))


if __name__ == "__main__":
    main()
