"""Tables, knees and Pareto figures of the accuracy-versus-time study (see dem.accuracy).

The study runs as one job per knob value (dem.accuracy's rule entry points write one
measurement each); :func:`gather_study` makes the table, the defaults and the figures from
them.

A row is a dict with at least ``value`` (the knob setting), ``cpu_s`` (CPU time of the run, s)
and ``error`` (relative error against the tightest setting, dimensionless); ``is_default``
marks the scene's current value.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dem.provenance import figure_metadata
from dem.state import atomic_path
from dem.tables import write_table as dem_write_table

TABLE_FIRST = ["knob", "value", "scene", "cpu_s", "wall_s", "steps", "is_default", "is_tightest", "error"]

KNOB_UNITS = {
    "numerics.dt_safety": "fraction of the Rayleigh time",
    "numerics.inertial_number": "-",
    "numerics.mass_scaling_quantile": "radius quantile",
    "numerics.damping": "Cundall coefficient",
    "numerics.boundary_skin": "fraction of d_mean",
    "numerics.boundary_every": "steps",
    "boundary_settings.alpha_radius_factor": "sqrt(alpha) / mean radius",
    "equilibrium.unbalanced_force_tolerance": "-",
    "equilibrium.stress_tolerance": "-",
    "property_bins.youngs_modulus": "bins",
    "property_bins.friction": "bins",
    "crushing.d_min": "m",
    "ensemble.n_realizations": "realizations",
}


def _check_rows(rows, error_key: str):
    if not rows:
        raise ValueError("rows must be a non-empty list of dicts")
    for r in rows:
        for key in ("value", "cpu_s", error_key):
            if key not in r:
                raise ValueError(f"every row needs '{key}'; got keys {sorted(r)}")
        if not (math.isfinite(float(r["cpu_s"])) and math.isfinite(float(r[error_key]))):
            raise ValueError(f"row with value {r['value']!r}: cpu_s and {error_key} must be finite")


def choose_knee(rows: list[dict], tolerance: float = 0.01, error_key: str = "error") -> dict:
    """The knee of an error-versus-cost curve: the cheapest row whose error is within tolerance.

    Rule: among the rows with ``error <= tolerance + min(error)`` (the tightest row has the
    smallest error, 0 for a knob and the narrowest interval for the ensemble size), return the
    one with the smallest ``cpu_s``; ties go to the smaller error.  tolerance: relative error
    (dimensionless, >= 0), e.g. 0.01 for 1 %.
    """
    _check_rows(rows, error_key)
    if not (tolerance >= 0 and math.isfinite(tolerance)):
        raise ValueError(f"tolerance must be a finite number >= 0, got {tolerance!r}")
    floor = min(float(r[error_key]) for r in rows)
    ok = [r for r in rows if float(r[error_key]) <= floor + tolerance]
    return min(ok, key=lambda r: (float(r["cpu_s"]), float(r[error_key])))


def defaults_rows(knees, tolerance: float) -> list[dict]:
    """One row per knob: current default, knee (:func:`choose_knee`), tightest, with errors and CPU s.

    knees: iterable of (knob, rows, default value or None).
    """
    out = []
    for knob, rows, default in knees:
        knee = choose_knee(rows, tolerance)
        tight = next((r for r in rows if r.get("is_tightest")), None)
        cur = next((r for r in rows if default is not None and r["value"] == default), None)
        out.append({"knob": knob, "default": default, "knee": knee["value"], "knee_tolerance": tolerance,
                    "knee_error": knee["error"], "knee_cpu_s": knee["cpu_s"],
                    "default_error": cur["error"] if cur else math.nan,
                    "default_cpu_s": cur["cpu_s"] if cur else math.nan,
                    "tightest": tight["value"] if tight else None,
                    "tightest_cpu_s": tight["cpu_s"] if tight else math.nan,
                    "knee_matches_default": default is not None and knee["value"] == default})
    return out


def write_table(rows: list[dict], path) -> Path:
    """All rows to one CSV (columns TABLE_FIRST first, then metrics and errors as they come)."""
    import pandas as pd
    if not rows:
        raise ValueError("rows must be non-empty")
    df = pd.DataFrame(rows)
    cols = [c for c in TABLE_FIRST if c in df] + [c for c in df if c not in TABLE_FIRST]
    return dem_write_table(path, df[cols])


def draw_pareto(ax, rows: list[dict], knob: str, error_key: str = "error", error_label: str | None = None,
                tolerance: float | None = None, spread: float | None = None):
    """Draw error against CPU time on ``ax``: one labelled point per row, the default boxed.

    tolerance: knee tolerance (dashed line); spread: realization spread (dotted line, the noise
    floor of a one-realization comparison).  Returns the Line2D of the runs (its data are the
    (cpu_s, error) points, one per row).
    """
    _check_rows(rows, error_key)
    cpu = np.array([float(r["cpu_s"]) for r in rows])
    err = np.array([float(r[error_key]) for r in rows])
    (runs,) = ax.plot(cpu, err, "o", color="C0", label="runs")
    for r, x, y in zip(rows, cpu, err):
        ax.annotate(f"{r['value']:g}" if isinstance(r["value"], (int, float)) else str(r["value"]), (x, y),
                    textcoords="offset points", xytext=(4, 4), fontsize=8)
    d = [i for i, r in enumerate(rows) if r.get("is_default")]
    if d:
        ax.plot(cpu[d], err[d], "s", mfc="none", mec="C3", ms=12, label="current default")
    if tolerance is not None:
        ax.axhline(tolerance, color="0.5", lw=0.8, ls="--", label="knee tolerance")
    if spread is not None:
        ax.axhline(spread, color="C2", lw=0.8, ls=":", label="realization spread")
    positive = err[err > 0]
    # log axes where the data allow; the tightest value (error exactly 0) needs symlog
    if positive.size and np.all(err > 0):
        ax.set_yscale("log")
    elif positive.size:
        ax.set_yscale("symlog", linthresh=float(positive.min()))
    if np.all(cpu > 0) and cpu.max() / cpu.min() > 10:
        ax.set_xscale("log")
    ax.set_xlabel("CPU time (s)")
    unit = KNOB_UNITS.get(knob, "")
    ax.set_ylabel(error_label or "max relative error vs tightest (-)")
    ax.set_title(f"{knob}" + (f" [{unit}]" if unit else ""), fontsize=9)
    ax.legend(fontsize=7)
    return runs


def pareto_figure(rows: list[dict], knob: str, path, error_key: str = "error", error_label: str | None = None,
                  tolerance: float | None = None, spread: float | None = None) -> Path:
    """Pareto figure of one knob (:func:`draw_pareto`) written as a PNG to ``path``; returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 3.8))
    try:
        draw_pareto(ax, rows, knob, error_key, error_label, tolerance, spread)
        fig.tight_layout()
        path = Path(path)
        with atomic_path(path) as tmp:  # the one atomic writer (dem.state)
            fig.savefig(tmp, format="png", dpi=110, metadata=figure_metadata())
    finally:
        plt.close(fig)
    return path


def draw_moduli(axes, rows: list[dict], knob: str):
    """What a knob does to the moduli users report: on ``axes`` (two Axes) the secant E, G, K
    under KUBC and SUBC (left, Pa) and the bound ratios KUBC / SUBC (right) against the knob's
    value; where the rows carry ``scatter_<metric>`` the tightest value's result is drawn with a
    band of +- that realization scatter (relative).  Returns {metric: Line2D}."""
    from dem.accuracy import MODULI_METRICS
    order = sorted(range(len(rows)), key=lambda i: float(rows[i]["value"]))
    x = np.array([float(rows[i]["value"]) for i in order])
    tight = next((r for r in rows if r.get("is_tightest")), None)
    lines = {}
    for k, m in enumerate(MODULI_METRICS):
        ax = axes[1] if m.endswith("_bound_ratio") else axes[0]
        y = np.array([float(rows[i][m]) for i in order])
        color = f"C{'EGK'.index(m[0])}"
        style = "-" if ("kubc" in m or m.endswith("_bound_ratio")) else "--"
        (lines[m],) = ax.plot(x, y, style, marker="o", color=color, label=m.replace("_Pa", "").replace("_", " "))
        if tight is not None and f"scatter_{m}" in tight:
            ref, s = float(tight[m]), float(tight[f"scatter_{m}"])
            ax.axhspan(ref * (1 - s), ref * (1 + s), color=color, alpha=0.12, lw=0)
    unit = KNOB_UNITS.get(knob, "")
    for ax in axes:
        ax.set_xlabel(f"{knob}" + (f" [{unit}]" if unit else ""), fontsize=8)
        ax.legend(fontsize=6)
    if np.all(x > 0) and x.max() / x.min() > 4:
        for ax in axes:
            ax.set_xscale("log")
    axes[0].set_ylabel("secant modulus (Pa)")
    axes[1].set_ylabel("bound ratio KUBC / SUBC (-)")
    return lines


def moduli_figure(rows: list[dict], knob: str, path) -> Path:
    """The moduli figure of one knob (:func:`draw_moduli`) written as a PNG to ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.6))
    try:
        draw_moduli(axes, rows, knob)
        fig.tight_layout()
        path = Path(path)
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110, metadata=figure_metadata())
    finally:
        plt.close(fig)
    return path


def study_scatter(settings: dict, scenes: dict, measurements: dict, ensemble: list[dict], scatter: list[dict]) -> dict:
    """Realization scatter of the study's metrics per kind of run (dem.accuracy.base_kind):
    {None: {metric: s / |mean|} of the confinement metrics over the largest ensemble,
    'subc': the same of the SUBC metrics (and moduli) over the SUBC default run and the
    ``scatter`` runs}; a kind without realizations is left out (dem.accuracy.relative_scatter)."""
    from dem.accuracy import (CONFINE_METRICS, DEFAULT_RUN, ensemble_sizes, metrics_of, relative_scatter,
                              with_moduli)
    out = {}
    sizes = ensemble_sizes(settings)
    if sizes:
        out[None] = relative_scatter(ensemble[:max(sizes)], CONFINE_METRICS)
    if scatter:
        default = measurements.get(("subc", DEFAULT_RUN))
        if default is None:
            raise ValueError("scatter_realizations: the SUBC scatter needs the SUBC default run (a knob swept on "
                             "scene 'subc')")
        out["subc"] = relative_scatter([default, *scatter], metrics_of(scenes["subc"], with_moduli(settings)))
    return out


def gather_study(settings: dict, scenes: dict, measurements: dict, ensemble: list[dict], table_path, defaults_path,
                 figures_dir, scatter: list[dict] = ()) -> dict:
    """The study's table, defaults and Pareto figures from its measurements.

    settings: the study's accuracy block (keys: dem.accuracy.STUDY_KEYS); scenes: name ->
    validated scene dict (as for dem.accuracy.study_plan); measurements: {(scene name, run
    name): measurement dict} for every run of dem.accuracy.plan_runs; ensemble: the
    measurements of ensemble realizations 0 .. max(sizes)-1, in order ([] without an ensemble
    block); scatter: the SUBC default run of scatter realizations 1 .. k-1
    (dem.accuracy.scatter_indices; [] without scatter_realizations).  Writes ``table_path``
    (all rows: errors ``err_<metric>``, scatter ``scatter_<metric>`` and ``error_to_scatter``
    where a scatter is known), ``defaults_path`` (knob, current default, knee, tightest, their
    errors and CPU times, the realization spread and the knee at that spread) and, into
    ``figures_dir``, ``pareto_<knob>.png`` and, for knobs of probed SUBC runs,
    ``moduli_<knob>.png``.  Returns {'table': path, 'defaults': path, 'figures': {name: path}}.
    """
    from dem.accuracy import (add_errors, add_scatter, base_kind, ensemble_rows, ensemble_sizes, knob_row,
                              metrics_of, study_plan, with_moduli)

    tolerance = float(settings.get("knee_tolerance", 0.01))
    moduli = with_moduli(settings)
    scatters = study_scatter(settings, scenes, measurements, ensemble, list(scatter))
    all_rows, knees = [], []  # knees: (knob, rows, default, realization spread or None)
    for plan in study_plan(settings, scenes):
        scene = scenes[plan.scene]
        missing = [v for v in plan.values if (plan.scene, plan.run_name(v)) not in measurements]
        if missing:
            raise ValueError(f"knob '{plan.knob}': no measurement of value(s) {missing} "
                             f"(runs {[plan.run_name(v) for v in missing]} of scene '{plan.scene}')")
        rows = [knob_row(plan.knob, v, scene, measurements[(plan.scene, plan.run_name(v))], plan.default)
                for v in plan.values]
        add_errors(rows, metrics_of(scene, moduli), plan.knob, plan.values)
        spread = scatters.get(base_kind(scene))
        if spread is not None:
            add_scatter(rows, spread)
        all_rows += rows
        knees.append((plan.knob, rows, plan.default, None if spread is None else max(spread.values())))
    sizes = ensemble_sizes(settings)
    if sizes:
        ens = settings["ensemble"]
        default = ens.get("default")
        ens_rows = ensemble_rows(ensemble, sizes, scenes["periodic"].get("name"), int(settings["seed"]),
                                 n_boot=int(ens.get("n_boot", 2000)), level=float(ens.get("level", 0.95)))
        for r in ens_rows:
            r["is_default"] = default is not None and r["value"] == default
        all_rows += ens_rows
        knees.append(("ensemble.n_realizations", ens_rows, default, None))
    table = write_table(all_rows, table_path)
    drows = defaults_rows([k[:3] for k in knees], tolerance)
    for d, (knob, krows, _, spread) in zip(drows, knees):
        # the knee again with the tolerance raised to the realization spread of the knob's
        # quantities: the knee a one-realization comparison can resolve
        d["realization_spread"] = math.nan if spread is None else spread
        d["knee_at_spread"] = d["knee"] if spread is None else choose_knee(krows, max(tolerance, spread))["value"]
    defaults = dem_write_table(defaults_path, drows)
    figures = {}
    for knob, krows, _, spread in knees:
        ensemble_knob = knob == "ensemble.n_realizations"
        name = knob.replace(".", "_")
        figures[f"pareto_{name}"] = pareto_figure(
            krows, knob, Path(figures_dir) / f"pareto_{name}.png", tolerance=tolerance, spread=spread,
            error_label="relative 95 % t-interval width of mean porosity (-)" if ensemble_knob else None)
        if "error_moduli" in krows[0]:
            figures[f"moduli_{name}"] = moduli_figure(krows, knob, Path(figures_dir) / f"moduli_{name}.png")
    return {"table": str(table), "defaults": str(defaults), "figures": {k: str(v) for k, v in figures.items()}}
