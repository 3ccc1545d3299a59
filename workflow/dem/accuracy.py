"""What accuracy costs in time: one-knob sweeps against the tightest setting, and the cost of
each contact effect per time step.

Knob sweeps.  On one fixed reference realization and scene, one numerical knob is changed
alone (every other field of the scene stays as it is) and the run is repeated for each value
(:func:`measure`; the workflow runs each value as its own job, :func:`knob_sweep` runs a sweep
in one process).  The unchanged scene is the default value of every knob swept on it: it is
run once (``DEFAULT_RUN``) and shared.  SUBC and crushing runs continue one shared start (a
box confinement, a periodic confinement: :func:`make_base`).  Each run records its CPU time
(:func:`run_cpu_seconds`: the CPU time of its process, which runs LAMMPS in-process, times
its MPI ranks), its wall time,
its time steps, and the results that matter:

* confinement (periodic cell or box): mean stress p (Pa), porosity n, coordination number Z;
* SUBC confinement from a box restart: the same, with p the contact-based stress average over
  the alpha-shape volume, and the boundary stress error |p - sigma_c| / sigma_c; with the
  study's ``moduli`` (workflow runs), also E, G, K under KUBC and SUBC and the bound ratios;
* isotropic compression with crushing (d_min): crushed mass fraction, grain count and the
  d50 of the grain-size distribution (by book mass).

The *tightest* setting of each knob is the end of its range that is closest to the exact
answer (``TIGHTEST``: smallest time-step safety factor, inertial number, mass-scaling
quantile, damping, boundary skin, tolerance and d_min; most property bins; the largest
alpha-shape probe, a reference rather than an exact answer, see ``TIGHTEST``).  The error of a
result is its relative difference to the tightest run, |m - m_tight| / |m_tight|; the
primary ``error`` of a row is the largest of those relative errors (so it is exactly 0 at the
tightest value, and a knob cannot hide a wrong porosity behind a right stress).

Ensemble size (:func:`ensemble_rows`, one confinement per realization
:func:`ensemble_measurement`): the width of the 95 % interval of the ensemble-mean
porosity from the first k realizations, against the total CPU time of those k confinements.
Both a percentile bootstrap and a Student-t interval are tabulated; the error of k is the
Student-t width relative to the mean (the bootstrap of 2-4 values has at most k^k distinct
resamples and is far too narrow there).

Realization scatter (:func:`relative_scatter`, :func:`add_scatter`): beside each error of a
knob stands the spread of the same quantity between realizations, s / |mean|, the noise
floor of a one-realization comparison: over the largest ensemble for the confinement metrics,
over ``scatter_realizations`` realizations of the SUBC default run (:func:`scatter_realization`)
for the SUBC metrics and moduli.  ``error_to_scatter`` above 1 says a knob's error on some
quantity is larger than that scatter (the servo-held mean stress left out,
``CONTROLLED_METRICS``).

Moduli (:func:`moduli_measurement`, accuracy field ``moduli``): every SUBC run (the boundary
knobs ``numerics.boundary_*`` and ``boundary_settings.alpha_radius_factor``, swept on the SUBC
scene) is also probed from its own state, seven KUBC and seven SUBC probes as in the
homogenization stage, and its secant E, G, K and bound ratios KUBC / SUBC are metrics like the
others (``error_moduli`` the largest of their errors, ``error_state`` that of p, n, Z).  A
boundary knob is set in the probe scenes too (:func:`probe_scenes_for`).

The table, the knees (the cheapest value whose error is at most the study's
``knee_tolerance``) and the Pareto figures are gathered from the measurements by
:mod:`analysis.accuracy`; this module imports no analysis code.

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

from dem.config import ConfigError, schema_defaults, validate
from dem.run import TASKS_ENV
from dem.scene import Scene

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
    # alpha is a modelling choice, not a discretization: no setting is exact.  The largest
    # probe is the reference because the alpha shape of a compact aggregate converges to its
    # convex hull as alpha grows, while a probe near the grain size enters the surface pores
    # (dem.boundary.alpha, "Default alpha"); the errors of alpha are its sensitivity.
    "boundary_settings.alpha_radius_factor": "max",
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
# what users report from a SUBC state (dem.probes): Young, shear and bulk moduli under KUBC (upper
# bound) and SUBC (lower bound) and their bound ratios KUBC / SUBC (see moduli_measurement)
MODULI_METRICS = ("E_kubc_Pa", "G_kubc_Pa", "K_kubc_Pa", "E_subc_Pa", "G_subc_Pa", "K_subc_Pa",
                  "E_bound_ratio", "G_bound_ratio", "K_bound_ratio")
# knobs that define the micro-boundary's surface: a SUBC run's probes take the same value (the
# probes' boundary is the same alpha-shape tracker); other knobs change the confinement only
BOUNDARY_KNOB_PREFIXES = ("boundary_settings.", "numerics.boundary_")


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


def add_errors(rows: list[dict], metrics, knob: str, values) -> list[dict]:
    """Add ``err_<metric>``, ``error`` and ``is_tightest`` to the rows of one knob (in place).

    rows: one dict per value of ``values`` (key ``value``) with the ``metrics``; the error of a
    metric is |m - m_tight| / |m_tight| against the row of the tightest value (absolute where
    m_tight is 0); ``error`` is the largest of them.  Returns ``rows``.
    """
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
        moduli = [e for m, e in zip(metrics, errs) if m in MODULI_METRICS]
        if moduli:
            # what users report apart from the state it is measured on
            r["error_moduli"] = max(moduli)
            r["error_state"] = max(e for m, e in zip(metrics, errs) if m not in MODULI_METRICS)
        r["is_tightest"] = r["value"] == tight
    return rows


def relative_scatter(measurements: list[dict], metrics) -> dict:
    """Realization scatter of each metric: {metric: s / |mean|} over ``measurements`` (one per
    realization, >= 2), s the sample standard deviation (ddof 1).  Dimensionless, like the
    relative errors of :func:`add_errors`: a knob's error below its metric's scatter is not
    resolved by one realization (a change of any knob sends a packing to another, equally
    likely one; the difference of two such runs has a spread of about sqrt(2) s)."""
    if len(measurements) < 2:
        raise ValueError(f"the realization scatter needs >= 2 measurements, got {len(measurements)}")
    out = {}
    for m in metrics:
        v = np.array([float(x[m]) for x in measurements])
        if not np.all(np.isfinite(v)):
            raise RuntimeError(f"realization scatter: metric '{m}' is not finite in every realization: {v}")
        mean = abs(float(v.mean()))
        out[m] = float(v.std(ddof=1)) / mean if mean > 0 else float(v.std(ddof=1))
    return out


# the servos hold the mean stress at sigma_c to equilibrium.stress_tolerance: its error and its
# scatter both measure that tolerance (ci: a 0.02 % scatter against a 0.1 % error), not the
# knob, so it is tabulated but left out of error_to_scatter
CONTROLLED_METRICS = ("mean_stress_Pa",)


def add_scatter(rows: list[dict], scatter: dict) -> list[dict]:
    """Add ``scatter_<metric>`` (:func:`relative_scatter`) and ``error_to_scatter`` to rows that
    carry ``err_<metric>`` (:func:`add_errors`), in place; returns ``rows``.

    error_to_scatter: the largest err_<metric> / scatter_<metric> over the metrics of
    ``scatter`` but the CONTROLLED_METRICS; above 1, the knob's error on at least one quantity
    is larger than the spread between realizations (a zero scatter gives inf for a nonzero
    error, 0 for none).
    """
    for r in rows:
        ratios = []
        for m, spread in scatter.items():
            r[f"scatter_{m}"] = spread
            if m in CONTROLLED_METRICS:
                continue
            e = r[f"err_{m}"]
            ratios.append(e / spread if spread > 0 else (math.inf if e > 0 else 0.0))
        if ratios:
            r["error_to_scatter"] = max(ratios)
    return rows


def run_cpu_seconds() -> float:
    """CPU seconds of the run so far, over all its MPI ranks: this process's CPU time times the
    ranks the job was given (:data:`dem.run.TASKS_ENV`; 1 when unset).  The ranks advance in
    lock step and the MPI library spins while it waits, so every rank uses about the CPU of
    this one; on one rank it is the process's own CPU time, exactly."""
    return time.process_time() * int(os.environ.get(TASKS_ENV) or 1)


def timed(fn):
    """(fn(), CPU seconds of the run over its ranks (:func:`run_cpu_seconds`), wall seconds)
    of one call of ``fn``."""
    c0, w0 = run_cpu_seconds(), time.perf_counter()
    out = fn()
    return out, run_cpu_seconds() - c0, time.perf_counter() - w0


def _quiet(msg):
    pass


# --------------------------------------------------------------------------------------
# One run of the sweep: a measurement.  A measurement is a dict: cpu_s, wall_s, steps and
# the metrics of its kind (``metrics_of``); the rows of the table are made of measurements.
# --------------------------------------------------------------------------------------

def base_kind(scene: dict) -> str | None:
    """Which shared start a run of ``scene`` continues: 'subc' (a box restart), 'crushing' (a
    periodic confinement, restart and state) or None (a confinement from the realization)."""
    scene = Scene.of(scene)
    if scene.boundary == "subc":
        return "subc"
    if "crushing" in scene.effects:
        return "crushing"
    return None


def metrics_of(scene: dict, moduli: bool = False) -> tuple[str, ...]:
    """The metrics compared for runs of ``scene`` (see the module docstring); moduli:
    a SUBC run also measured the MODULI_METRICS (the study field ``moduli``, :func:`with_moduli`)."""
    kind = base_kind(scene)
    metrics = {"subc": SUBC_METRICS, "crushing": CRUSH_METRICS, None: CONFINE_METRICS}[kind]
    return metrics + MODULI_METRICS if moduli and kind == "subc" else metrics


def confine_measurement(realization, material, scene, sigma_c, bins, seed, workdir) -> dict:
    """Confinement of the realization with ``scene`` (periodic or walls) to sigma_c (Pa)."""
    from dem.confine import confine
    result, cpu, wall = timed(lambda: confine(realization, material, scene, sigma_c, bins, seed, workdir,
                                               progress=_quiet))
    s = result.summary
    return {"cpu_s": cpu, "wall_s": wall, "steps": int(s["steps"]), **{m: float(s[m]) for m in CONFINE_METRICS}}


def subc_base(realization, material, box_scene, sigma_c, bins, seed, workdir, restart_path) -> dict:
    """The box confinement every SUBC run continues: writes the LAMMPS restart ``restart_path``
    and returns the state arrays (with the atom-type tables the SUBC runs need)."""
    from dem.confine import confine
    return confine(realization, material, box_scene, sigma_c, bins, seed, Path(workdir),
                   restart_path=str(restart_path), progress=_quiet).arrays


def subc_measurement(restart, box_state: dict, realization, material, scene, sigma_c, *,
                     probe_scenes=None) -> dict:
    """SUBC confinement at sigma_c (Pa) from the box restart (its CPU time only is counted),
    then, when ``probe_scenes`` ({'kubc', 'subc'}) are given, the moduli of that state
    (:func:`moduli_measurement`); ``cpu_s`` is then the confinement's and the probes' CPU time
    together, ``confine_cpu_s`` the confinement's alone."""
    from dem.engine import AtomTypes
    from dem.micro_run import subc_confine
    # the pair model is issued again after the restart is read (dem.engine.restart_commands):
    # without it a restart can come back with wrong contact forces
    types = AtomTypes.from_state(box_state, material.poisson_ratio, material.restitution)
    solid = 4.0 / 3.0 * math.pi * float(np.sum((0.5 * np.asarray(realization["diameter"])) ** 3))

    def go():
        r, final = subc_confine(restart, scene, sigma_c, material.density, progress=_quiet, types=types)
        try:
            z = r.engine.compute_scalar("coordination")
            confine_cpu = run_cpu_seconds() - c0
            moduli = {} if probe_scenes is None else moduli_measurement(r, probe_scenes, sigma_c, material.density,
                                                                        types)
            return final, z, r.volume(), confine_cpu, moduli
        finally:
            r.close()
    c0 = run_cpu_seconds()
    (final, z, volume, confine_cpu, moduli), cpu, wall = timed(go)
    p = float(final["mean_stress_Pa"])
    return {"cpu_s": cpu, "wall_s": wall, "steps": int(final["step"]), "mean_stress_Pa": p,
            "porosity": 1.0 - solid / volume, "coordination_number": float(z),
            "boundary_stress_error": abs(p - sigma_c) / sigma_c, "confine_cpu_s": confine_cpu, **moduli}


def moduli_measurement(run, probe_scenes: dict, sigma_c: float, density: float, types) -> dict:
    """The moduli users report, from the live SUBC-confined ``run`` (left open): the seven KUBC
    and seven SUBC probes of :func:`dem.probes.run_probes` (the homogenization stage's probe
    set and fit, the state first settled to the probe tolerance), secant E, G, K (Pa) of each
    boundary (isotropic projections of the fitted tensors) and the bound ratios KUBC / SUBC,
    with the probes' CPU time ``probe_cpu_s`` (s).

    probe_scenes: {'kubc': scene, 'subc': scene} (path 'moduli-probe'); the settle before the
    probes holds to the SUBC probe scene's tolerance (the homogenization stage: the KUBC
    scene's).  All seven probes:
    one shear probe alone gives a noise-dominated SUBC G on a few hundred grains (the three
    shear probes of one 400-grain state at 1 MPa gave -200, 400 and 60 MPa; the fit of all
    probes 120 MPa).
    """
    from dem.probes import run_probes
    c0 = run_cpu_seconds()
    # the SUBC probe scene first: run_probes settles (under SUBC) to the first scene's tolerance,
    # and the SUBC scene's 1e-2 is what a SUBC aggregate of a hundred grains reaches (the KUBC
    # scene's 5e-3 was not: 9.7e-3 after 200 000 steps on one); KUBC still probes first
    rows, _ = run_probes(run, [probe_scenes["subc"], probe_scenes["kubc"]], sigma_c, density, progress=_quiet,
                         types=types, written_by="the accuracy SUBC run")
    out = {}
    for row in rows:
        if row["modulus_kind"] == "secant":
            for m in ("E", "G", "K"):
                out[f"{m}_{row['boundary']}_Pa"] = float(row[f"{m}_Pa"])
    for m in ("E", "G", "K"):
        out[f"{m}_bound_ratio"] = out[f"{m}_kubc_Pa"] / out[f"{m}_subc_Pa"]
    out["probe_cpu_s"] = run_cpu_seconds() - c0
    return out


def _mass_quantile(diameter, mass, q: float) -> float:
    """Diameter (m) below which the fraction q of the (book) mass lies."""
    order = np.argsort(diameter)
    cum = np.cumsum(np.asarray(mass, dtype=float)[order])
    return float(np.asarray(diameter)[order][np.searchsorted(cum, q * cum[-1])])


def crushing_base(realization, material, scene, sigma_c, bins, seed, workdir, restart_path) -> dict:
    """The periodic confinement (the crushing scene's numerics, no crushing) every crushing
    run continues: writes the restart ``restart_path``, returns the state arrays."""
    from dem.confine import confine
    base = copy.deepcopy(scene)
    base["effects"] = [e for e in base["effects"] if e != "crushing"]
    base["path"] = "confine"
    base.setdefault("numerics", {}).setdefault("initial_solid_fraction", 0.30)
    base["numerics"].setdefault("target_solid_fraction", 0.60)
    return confine(realization, material, base, sigma_c, bins, seed, Path(workdir),
                   restart_path=str(restart_path), progress=_quiet).arrays


def crushing_measurement(restart, state: dict, material, scene, seed, level_Pa) -> dict:
    """Isotropic compression with crushing from the confined state to ``level_Pa`` (Pa)."""
    from dem.paths import PeriodicPath

    def go():
        with PeriodicPath(restart, scene, material, state, seed=seed, progress=_quiet) as path:
            res = path.isotropic([float(level_Pa)])
            return res, path.psd_snapshots[-1]
    (res, snap), cpu, wall = timed(go)
    return {"cpu_s": cpu, "wall_s": wall, "steps": int(res.summary["steps"]),
            "crushed_mass_fraction": float(res.summary["crushed_mass_fraction"]),
            "n_grains": int(res.summary["n_grains"]),
            "d50_m": _mass_quantile(snap["diameter"], snap["mass"], 0.5),
            "d10_m": _mass_quantile(snap["diameter"], snap["mass"], 0.1)}


def make_base(kind: str, realization, material, scenes: dict, sigma_c, bins, seed, workdir, restart_path) -> dict:
    """The shared start of ``kind`` ('subc': scenes['box']; 'crushing': scenes['crushing'])."""
    if kind == "subc":
        if "box" not in scenes:
            raise ValueError("knob sweep: a 'subc' scene needs scenes['box'] (the box confinement it continues)")
        return subc_base(realization, material, scenes["box"], sigma_c, bins, seed, workdir, restart_path)
    if kind == "crushing":
        return crushing_base(realization, material, scenes["crushing"], sigma_c, bins, seed, workdir, restart_path)
    raise ValueError(f"unknown base kind {kind!r}; expected 'subc' or 'crushing'")


def measure(realization, material, scene, sigma_c, bins, seed, workdir, *, base=None,
            path_level_Pa=None, probe_scenes=None) -> dict:
    """One run of ``scene`` (with atom-type ``bins``): a measurement (see ``metrics_of``).

    base: (restart path, state arrays) of the shared start when ``base_kind(scene)`` is not
    None; path_level_Pa: the isotropic stress (Pa) of a crushing scene; probe_scenes
    ({'kubc', 'subc'} probe scenes): the moduli of a SUBC run (:func:`moduli_measurement`;
    ignored for other runs).
    """
    kind = base_kind(scene)
    if kind is None:
        return confine_measurement(realization, material, scene, sigma_c, bins, seed, workdir)
    if base is None:
        raise ValueError(f"scene '{Scene.of(scene).name}': a '{kind}' run needs its base (restart, state)")
    restart, state = base
    if kind == "subc":
        return subc_measurement(restart, state, realization, material, scene, sigma_c, probe_scenes=probe_scenes)
    if path_level_Pa is None:
        raise ValueError("a crushing scene needs path_level_Pa (the isotropic stress, Pa)")
    return crushing_measurement(restart, state, material, scene, seed, path_level_Pa)


def knob_row(knob: str, value, scene: dict, measurement: dict, default) -> dict:
    """The table row of one value of a knob: knob, value, scene name, the measurement, is_default."""
    return {"knob": knob, "value": value, "scene": Scene.of(scene).name, "cpu_s": measurement["cpu_s"],
            "wall_s": measurement["wall_s"],
            **{k: v for k, v in measurement.items() if k not in ("cpu_s", "wall_s")}, "is_default": value == default}


def knob_sweep(reference_realization: dict, material, base_scene: dict, sigma_c: float, knob: str, values: list,
               property_bins: dict, seed: int, workdir, *, default=None, box_scene: dict | None = None,
               path_level_Pa: float | None = None, progress=print) -> list[dict]:
    """Run ``base_scene`` once per value of ``knob`` (changed alone), in this process, and compare
    with the tightest.  (The workflow runs the same measurements as one job each.)

    reference_realization: dict of (N,) arrays (diameter m, youngs_modulus Pa,
    friction_angle_deg, survival_draw) of one realization.  material: dem.material.Material.
    base_scene: validated scene; its ``boundary`` decides the run:

    * 'periodic' or 'walls' (path 'confine'): :func:`dem.confine.confine` to sigma_c (Pa);
    * 'subc': the realization is box-confined once with ``box_scene`` (restart), then
      :func:`dem.micro_run.subc_confine` runs per value (its CPU time only is counted; no
      moduli probes here, the workflow's jobs run them);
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
    kind = base_kind(base_scene)
    base = None
    if kind is not None:
        restart = workdir / "base.restart"
        scenes = {"box": box_scene} if kind == "subc" and box_scene is not None else {}
        if kind == "crushing":
            scenes["crushing"] = base_scene
        base = (restart, make_base(kind, reference_realization, material, scenes, sigma_c, property_bins, seed,
                                   workdir / "base", restart))
    rows = []
    for k, value in enumerate(values):
        scene, bins = override(base_scene, property_bins, knob, value)
        m = measure(reference_realization, material, scene, sigma_c, bins, seed, workdir / f"{knob}_{k}",
                    base=base, path_level_Pa=path_level_Pa)
        row = knob_row(knob, value, base_scene, m, default)
        progress(f"[accuracy] {knob} = {value!r}: cpu {m['cpu_s']:.2f} s, {m['steps']} steps, "
                 + ", ".join(f"{k} {v:.6g}" for k, v in m.items() if k in metrics_of(base_scene)))
        rows.append(row)
    return add_errors(rows, metrics_of(base_scene), knob, values)


def bootstrap_mean_ci(values, n_boot: int, level: float, rng: np.random.Generator) -> tuple[float, float]:
    """Percentile bootstrap interval (low, high) of the mean of ``values`` (1-D, >= 2 finite)."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size < 2 or not np.all(np.isfinite(v)):
        raise ValueError(f"bootstrap_mean_ci: values must be >= 2 finite numbers, got {values!r}")
    means = v[rng.integers(0, v.size, size=(int(n_boot), v.size))].mean(axis=1)
    return (float(np.quantile(means, 0.5 * (1.0 - level))), float(np.quantile(means, 0.5 * (1.0 + level))))


def ensemble_realization(material, n_grains: int, seed: int, index: int) -> dict:
    """Realization ``index`` (0-based) of the ensemble sweep: the index-th draw of ``n_grains``
    grains from one generator seeded with ``seed`` (so each can be made in its own job)."""
    from dem.material import sample_grains
    rng = np.random.default_rng(seed)
    for _ in range(int(index) + 1):
        grains = sample_grains(material, rng, int(n_grains))
    return grains


def ensemble_measurement(material, scene: dict, sigma_c: float, n_grains: int, index: int, property_bins: dict,
                         seed: int, workdir) -> dict:
    """Confinement of ensemble realization ``index`` (placement seed seed + 1 + index)."""
    grains = ensemble_realization(material, n_grains, seed, index)
    return confine_measurement(grains, material, scene, sigma_c, property_bins, seed + 1 + int(index), workdir)


def ensemble_rows(measurements: list[dict], sizes: list[int], scene_name, seed: int, *, n_boot: int = 2000,
                  level: float = 0.95) -> list[dict]:
    """Ensemble size against CPU time, from the confinements of realizations 0 .. max(sizes)-1
    (``measurements``, in order): for each k in sizes the first k give the mean porosity, its
    bootstrap interval (``level``, ``n_boot`` resamples) and the summed CPU time.

    Rows: knob 'ensemble.n_realizations', value k, cpu_s, wall_s, steps (summed), porosity
    (ensemble mean), ci_low, ci_high, ci_width (bootstrap), porosity_std (sample std of the k
    porosities), t_ci_width (Student-t interval, 2 t_{k-1} s / sqrt(k)), coordination_number,
    coordination_std, mean_stress_Pa, mean_stress_std, err_porosity = |mean_k - mean_K| / mean_K,
    error = t_ci_width / mean_K (relative interval width; no finite ensemble has a zero error).
    """
    from scipy.stats import t as student_t
    sizes = sorted(int(k) for k in sizes)
    if sizes[0] < 2:
        raise ValueError(f"ensemble sizes must be >= 2 (a bootstrap interval needs two realizations), got {sizes}")
    if len(measurements) < sizes[-1]:
        raise ValueError(f"ensemble sizes up to {sizes[-1]} need as many realizations, got {len(measurements)}")
    poro = np.array([m["porosity"] for m in measurements])
    coord = np.array([m["coordination_number"] for m in measurements])
    stress = np.array([m["mean_stress_Pa"] for m in measurements])
    boot = np.random.default_rng(seed + 7919)
    full = poro[:sizes[-1]].mean()
    rows = []
    for k in sizes:
        lo, hi = bootstrap_mean_ci(poro[:k], n_boot, level, boot)
        rows.append({"knob": "ensemble.n_realizations", "value": k, "scene": scene_name,
                     "cpu_s": float(sum(m["cpu_s"] for m in measurements[:k])),
                     "wall_s": float(sum(m["wall_s"] for m in measurements[:k])),
                     "steps": int(sum(m["steps"] for m in measurements[:k])), "porosity": float(poro[:k].mean()),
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


# --------------------------------------------------------------------------------------
# The study as jobs: its plan, and one rule entry point per kind of job
# --------------------------------------------------------------------------------------

STUDY_KEYS = {
    "n_grains": "grains in the reference realization",
    "sigma_c_Pa": "confinement (Pa)",
    "seed": "seed of the realization and placements",
    "property_bins": "{youngs_modulus, friction} atom-type bins of the base runs",
    "knobs": "{knob path: [values]} swept one at a time",
    "knob_scene": "optional {knob path: scene name}; default 'subc' for numerics.boundary_* and boundary_settings.* knobs, "
                  "'crushing' for crushing.* knobs, otherwise 'periodic'",
    "ensemble": "optional {n_grains, sizes: [k...], n_boot, level, default (the study's realizations)}",
    "crushing_level_Pa": "isotropic stress of the d_min sweep (Pa), needed with crushing.* knobs",
    "knee_tolerance": "relative error of the knee rule (see analysis.accuracy.choose_knee)",
    "moduli": "whether every SUBC run is also probed (dem.probes.run_probes) for E, G, K and the bound ratios "
              "(default in the study schema)",
    "scatter_realizations": "optional k >= 2: the SUBC default run on k realizations (the reference and k - 1 "
                            "more), whose spread is the realization scatter of the SUBC metrics",
}

#: the default of the accuracy field moduli (workflow/schemas/study.schema.yaml), its one home
DEFAULT_MODULI = bool(schema_defaults({}, "study", "accuracy")["moduli"])

DEFAULT_RUN = "default"


def check_settings(settings: dict) -> None:
    """ValueError naming the key for a missing or unknown key of the study's accuracy block."""
    for key in ("n_grains", "sigma_c_Pa", "seed", "property_bins", "knobs"):
        if key not in settings:
            raise ValueError(f"accuracy settings: missing key '{key}' ({STUDY_KEYS[key]})")
    unknown = set(settings) - set(STUDY_KEYS)
    if unknown:
        raise ValueError(f"accuracy settings: unknown key(s) {sorted(unknown)}; allowed: {sorted(STUDY_KEYS)}")


def with_moduli(settings: dict) -> bool:
    """Whether the study's SUBC runs measure the moduli (accuracy field ``moduli``)."""
    return bool(settings.get("moduli", DEFAULT_MODULI))


def is_boundary_knob(knob: str) -> bool:
    """Whether ``knob`` sets the micro-boundary's surface (BOUNDARY_KNOB_PREFIXES)."""
    return knob.startswith(BOUNDARY_KNOB_PREFIXES)


def scene_for(knob: str, settings: dict) -> str:
    """Name of the scene (a key of the study's accuracy scenes) a knob is swept on."""
    explicit = (settings.get("knob_scene") or {}).get(knob)
    if explicit:
        return explicit
    if is_boundary_knob(knob):
        return "subc"
    if knob.startswith("crushing."):
        return "crushing"
    return "periodic"


def value_token(value) -> str:
    """File-name text of a knob value: repr of the number (round-trips: float(repr(x)) == x)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"knob value {value!r}: a number is expected")
    return repr(int(value)) if isinstance(value, (int, np.integer)) else repr(float(value))


class KnobPlan:
    """The values of one knob and the run each comes from.

    knob: dotted field path; scene: name of the scene it is swept on; default: the scene's
    (or property_bins') current value; values: the swept values, the default appended when
    the list lacks it (it is always measured, to be marked on the curve).  The default value
    of every knob of one scene is the same run (the unchanged scene): ``run_name`` gives it the
    name ``DEFAULT_RUN``; any other value runs under '<knob>=<value_token>'.
    """

    def __init__(self, knob: str, scene: str, default, values):
        self.knob, self.scene, self.default = knob, scene, default
        self.values = list(values)
        if default not in self.values:
            self.values.append(default)
        if len(set(self.values)) != len(self.values):
            raise ValueError(f"knob '{knob}': values must be distinct, got {self.values}")
        tightest_value(knob, self.values)

    def run_name(self, value) -> str:
        return DEFAULT_RUN if value == self.default else f"{self.knob}={value_token(value)}"


def study_plan(settings: dict, scenes: dict) -> list[KnobPlan]:
    """One KnobPlan per knob of ``settings`` (the study's accuracy block), in its order.

    scenes: name -> validated scene dict ('periodic' required; 'box' and 'subc' for SUBC
    knobs, 'crushing' for crushing.* knobs).  Raises ValueError naming the key or knob.
    """
    check_settings(settings)
    if "periodic" not in scenes:
        raise ValueError("scenes: 'periodic' is required")
    bins = dict(settings["property_bins"])
    plans = []
    for knob, values in settings["knobs"].items():
        name = scene_for(knob, settings)
        if name not in scenes:
            raise ValueError(f"knob '{knob}' runs scene '{name}', which scenes does not give")
        scene = scenes[name]
        if is_boundary_knob(knob) and base_kind(scene) != "subc":
            # every scene carries boundary_settings (schema defaults), but only a micro-boundary
            # run reads them: elsewhere the sweep would measure nothing
            raise ValueError(f"knob '{knob}' sets the micro-boundary and runs on a SUBC scene; scene '{name}' "
                             f"has boundary '{Scene.of(scene).boundary}' (set knob_scene '{knob}' to 'subc')")
        if base_kind(scene) == "subc" and "box" not in scenes:
            raise ValueError(f"knob '{knob}': scene '{name}' is SUBC and needs scenes['box'] (its box confinement)")
        if base_kind(scene) == "subc" and with_moduli(settings):
            for probe in PROBE_SCENES.values():
                if probe not in scenes:
                    raise ValueError(f"knob '{knob}': the moduli of SUBC scene '{name}' need scenes['{probe}'] "
                                     f"(or moduli: false)")
        if base_kind(scene) == "crushing" and settings.get("crushing_level_Pa") is None:
            raise ValueError(f"knob '{knob}': scene '{name}' crushes and needs crushing_level_Pa ("
                             f"{STUDY_KEYS['crushing_level_Pa']})")
        plans.append(KnobPlan(knob, name, knob_default(scene, bins, knob), values))
    if scatter_indices(settings) and not any(p.scene == "subc" for p in plans):
        raise ValueError("scatter_realizations: the SUBC scatter is the spread of the SUBC default run, which runs "
                         "only with a knob swept on scene 'subc' (e.g. boundary_settings.alpha_radius_factor)")
    return plans


#: {probe boundary: name of its scene among the study's accuracy scenes}
PROBE_SCENES = {"kubc": "kubc_probe", "subc": "subc_probe"}


def probe_scenes_for(scenes: dict, knob, value) -> dict:
    """{'kubc', 'subc'}: the probe scenes of a SUBC run of ``knob`` = ``value`` (knob None: the
    default run): a boundary knob (:func:`is_boundary_knob`) is set in them too, other knobs
    leave them as they are."""
    out = {}
    for boundary, name in PROBE_SCENES.items():
        scene = scenes[name]
        if knob is not None and is_boundary_knob(knob):
            scene, _ = override(scene, {}, knob, value)
        out[boundary] = scene
    return out


def plan_runs(plans: list[KnobPlan]) -> dict:
    """{(scene name, run name): (knob or None, value or None)}: every distinct run of the plan,
    the default of each scene once (knob None)."""
    runs = {}
    for p in plans:
        for v in p.values:
            name = p.run_name(v)
            runs[(p.scene, name)] = (None, None) if name == DEFAULT_RUN else (p.knob, v)
    return runs


def ensemble_sizes(settings: dict) -> list[int]:
    """Sorted ensemble sizes of the sweep, the study's own realization count (default) included;
    [] without an ensemble block."""
    ens = settings.get("ensemble")
    if not ens:
        return []
    default = ens.get("default")
    return sorted(set(int(k) for k in ens["sizes"]) | ({int(default)} if default is not None else set()))


def reference_realization(material, settings: dict) -> dict:
    """The one realization every knob is swept on (``n_grains`` grains, generator ``seed``)."""
    from dem.material import sample_grains
    return sample_grains(material, np.random.default_rng(int(settings["seed"])), int(settings["n_grains"]))


def _work_folder(output) -> Path:
    return Path(output).with_suffix(".work")


def _clear(workdir: Path) -> None:
    """Remove a run's work folder, on rank 0 only: under MPI another rank may still be on its
    way out of the last collective LAMMPS command that wrote there."""
    import shutil

    from dem.state import mpi_rank
    if mpi_rank() == 0:
        shutil.rmtree(workdir, ignore_errors=True)


def write_measurement(path, measurement: dict) -> None:
    """One measurement as JSON (floats written by repr: they read back bit for bit)."""
    import json

    from dem.state import write_text
    write_text(path, json.dumps(measurement, indent=1) + "\n")


def read_measurement(path) -> dict:
    import json
    return json.loads(Path(path).read_text())


def run_accuracy_base_rule(settings: dict, material_path, scenes: dict, kind: str, restart_path, state_path,
                           log_path) -> None:
    """Rule accuracy_base: the shared start ('subc' or 'crushing') of the reference realization.

    Writes the LAMMPS restart and the state (HDF5: the arrays of the confined state)."""
    from dem.material import Material
    from dem.provenance import logging_to
    from dem.state import atomic_path, write_state

    with logging_to(log_path):
        material = Material.from_yaml(material_path)
        realization = reference_realization(material, settings)
        seed, sigma_c, bins = int(settings["seed"]), float(settings["sigma_c_Pa"]), dict(settings["property_bins"])
        workdir = _work_folder(state_path)
        with atomic_path(restart_path) as restart_tmp:
            arrays = make_base(kind, realization, material, scenes, sigma_c, bins, seed, workdir, restart_tmp)
        write_state(state_path, arrays, {"accuracy_base": kind, "seed": seed, "sigma_c_Pa": sigma_c})
        _clear(workdir)
        print(f"[accuracy] base '{kind}' done: {len(arrays['radius'])} grains")


def run_accuracy_run_rule(settings: dict, material_path, scene: dict, knob, value, base, output, log_path,
                          probe_scenes: dict | None = None) -> None:
    """Rule accuracy_run: one measurement, ``scene`` with ``knob`` set to ``value`` (knob None:
    the scene as it is, the default run shared by every knob of that scene).

    base: None or (restart path, state HDF5 path) of the shared start; probe_scenes: None or
    {'kubc_probe', 'subc_probe'} scenes, the moduli of a SUBC run (a boundary knob is set in
    them too, :func:`probe_scenes_for`).  Writes ``output`` (JSON)."""
    from dem.material import Material
    from dem.provenance import logging_to
    from dem.state import read_state

    with logging_to(log_path):
        material = Material.from_yaml(material_path)
        realization = reference_realization(material, settings)
        seed, sigma_c, bins = int(settings["seed"]), float(settings["sigma_c_Pa"]), dict(settings["property_bins"])
        probes = None if probe_scenes is None else probe_scenes_for(probe_scenes, knob, value)
        if knob is not None:
            scene, bins = override(scene, bins, knob, value)
        loaded = None if base is None else (str(base[0]), read_state(base[1])[0])
        workdir = _work_folder(output)
        m = measure(realization, material, scene, sigma_c, bins, seed, workdir, base=loaded,
                    path_level_Pa=settings.get("crushing_level_Pa"), probe_scenes=probes)
        write_measurement(output, m)
        _clear(workdir)
        print(f"[accuracy] {'default run' if knob is None else f'{knob} = {value!r}'}: cpu {m['cpu_s']:.2f} s, {m['steps']} steps, "
              + ", ".join(f"{k} {v:.6g}" for k, v in m.items() if k in metrics_of(scene, probes is not None)))


def scatter_realization(material, settings: dict, index: int) -> tuple[dict, int]:
    """(grains, placement seed) of realization ``index`` of the SUBC scatter: 0 is the
    reference realization with the study seed (its run is the SUBC default run), i >= 1 the
    i-th draw of dem.accuracy.ensemble_realization with ``n_grains`` grains and placement seed
    seed + 1 + i (the ensemble block's convention)."""
    seed = int(settings["seed"])
    if int(index) == 0:
        return reference_realization(material, settings), seed
    return ensemble_realization(material, int(settings["n_grains"]), seed, int(index)), seed + 1 + int(index)


def run_accuracy_scatter_rule(settings: dict, material_path, scenes: dict, index: int, output, log_path) -> None:
    """Rule accuracy_scatter_run: the SUBC default run (box confinement, SUBC confinement and,
    with the study's ``moduli``, the probes) of scatter realization ``index`` >= 1
    (:func:`scatter_realization`).  scenes: 'box', 'subc', 'kubc_probe', 'subc_probe'.
    Writes ``output`` (JSON)."""
    from dem.material import Material
    from dem.provenance import logging_to

    if int(index) < 1:
        raise ValueError(f"scatter realization {index}: 0 is the SUBC default run itself; indices start at 1")
    with logging_to(log_path):
        material = Material.from_yaml(material_path)
        grains, seed = scatter_realization(material, settings, index)
        sigma_c, bins = float(settings["sigma_c_Pa"]), dict(settings["property_bins"])
        workdir = _work_folder(output)
        workdir.mkdir(parents=True, exist_ok=True)
        restart = workdir / "box.restart"
        state = subc_base(grains, material, scenes["box"], sigma_c, bins, seed, workdir / "box", restart)
        probes = probe_scenes_for(scenes, None, None) if with_moduli(settings) else None
        m = measure(grains, material, scenes["subc"], sigma_c, bins, seed, workdir, base=(str(restart), state),
                    probe_scenes=probes)
        write_measurement(output, m)
        _clear(workdir)
        print(f"[accuracy] SUBC scatter realization {index}: cpu {m['cpu_s']:.2f} s, "
              + ", ".join(f"{k} {v:.6g}" for k, v in m.items() if k in metrics_of(scenes["subc"], probes is not None)))


def scatter_indices(settings: dict) -> list[int]:
    """Indices of the SUBC scatter jobs (1 .. scatter_realizations - 1; realization 0 is the
    SUBC default run); [] without ``scatter_realizations``."""
    return list(range(1, int(settings.get("scatter_realizations") or 0)))


def run_accuracy_ensemble_rule(settings: dict, material_path, scene: dict, index: int, output, log_path) -> None:
    """Rule accuracy_ensemble_run: the confinement of ensemble realization ``index``; writes JSON."""
    from dem.material import Material
    from dem.provenance import logging_to

    with logging_to(log_path):
        material = Material.from_yaml(material_path)
        ens = settings["ensemble"]
        workdir = _work_folder(output)
        m = ensemble_measurement(material, scene, float(settings["sigma_c_Pa"]),
                                 int(ens.get("n_grains", settings["n_grains"])), int(index),
                                 dict(settings["property_bins"]), int(settings["seed"]), workdir)
        write_measurement(output, m)
        _clear(workdir)
        print(f"[accuracy] ensemble realization {index}: cpu {m['cpu_s']:.2f} s, porosity {m['porosity']:.5f}")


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
    from dem.boundary import Periodic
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
    n = Scene.of(scene).numerics
    densities, r_dt = mass_scaling(radii, material.density, n.mass_scaling_quantile)
    dt = rayleigh_time_step(r_dt, material.density, float(types.youngs_modulus.max()), material.poisson_ratio,
                            n.dt_safety)
    bounds = np.asarray(a["box"], dtype=float)
    data = workdir / "packing.data"
    write_data_file(data, positions, radii, atype, densities, bounds, types.n_types)
    skin = n.neighbor_skin * 2.0 * float(radii.mean())
    rows, live = [], []  # live: (row, advance function, closer) of every model that set up
    try:
        for label, effects in EFFECT_VARIANTS.items():
            cmds = setup_commands(Periodic(), bounds, str(data), types, effects, n, dt, skin, cohesion, rolling)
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
            subc_effects = Scene.of(subc_scene).effects
            row = {"variant": "subc_coupling+" + "+".join(subc_effects),
                   "effects": "+".join(subc_effects), "status": "ok"}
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
