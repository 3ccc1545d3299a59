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


def gather_study(settings: dict, scenes: dict, measurements: dict, ensemble: list[dict], table_path, defaults_path,
                 figures_dir) -> dict:
    """The study's table, defaults and Pareto figures from its measurements.

    settings: the study's accuracy block (keys: dem.accuracy.STUDY_KEYS); scenes: name ->
    validated scene dict (as for dem.accuracy.study_plan); measurements: {(scene name, run
    name): measurement dict} for every run of dem.accuracy.plan_runs; ensemble: the
    measurements of ensemble realizations 0 .. max(sizes)-1, in order ([] without an ensemble
    block).  Writes ``table_path`` (all rows), ``defaults_path`` (knob, current default, knee,
    tightest, their errors and CPU times) and ``pareto_<knob>.png`` into ``figures_dir``.
    Returns {'table': path, 'defaults': path, 'figures': {knob: path}}.
    """
    from dem.accuracy import (add_errors, ensemble_rows, ensemble_sizes, knob_row, metrics_of,
                              realization_spread, study_plan)

    tolerance = float(settings.get("knee_tolerance", 0.01))
    all_rows, knees = [], []
    for plan in study_plan(settings, scenes):
        scene = scenes[plan.scene]
        missing = [v for v in plan.values if (plan.scene, plan.run_name(v)) not in measurements]
        if missing:
            raise ValueError(f"knob '{plan.knob}': no measurement of value(s) {missing} "
                             f"(runs {[plan.run_name(v) for v in missing]} of scene '{plan.scene}')")
        rows = [knob_row(plan.knob, v, scene, measurements[(plan.scene, plan.run_name(v))], plan.default)
                for v in plan.values]
        all_rows += add_errors(rows, metrics_of(scene), plan.knob, plan.values)
        knees.append((plan.knob, rows, plan.default))
    sizes = ensemble_sizes(settings)
    spread = None
    if sizes:
        ens = settings["ensemble"]
        default = ens.get("default")
        ens_rows = ensemble_rows(ensemble, sizes, scenes["periodic"].get("name"), int(settings["seed"]),
                                 n_boot=int(ens.get("n_boot", 2000)), level=float(ens.get("level", 0.95)))
        for r in ens_rows:
            r["is_default"] = default is not None and r["value"] == default
        all_rows += ens_rows
        knees.append(("ensemble.n_realizations", ens_rows, default))
        spread = realization_spread(ens_rows)
    table = write_table(all_rows, table_path)
    drows = defaults_rows(knees, tolerance)
    if spread is not None:
        # the knee again with the tolerance raised to the realization spread: the knee a
        # one-realization comparison can resolve
        for d, (knob, krows, _) in zip(drows, knees):
            d["realization_spread"] = spread
            d["knee_at_spread"] = choose_knee(krows, max(tolerance, spread))["value"] \
                if knob != "ensemble.n_realizations" else d["knee"]
    defaults = dem_write_table(defaults_path, drows)
    figures = {}
    for knob, krows, _ in knees:
        ensemble_knob = knob == "ensemble.n_realizations"
        figures[knob] = pareto_figure(
            krows, knob, Path(figures_dir) / f"pareto_{knob.replace('.', '_')}.png", tolerance=tolerance,
            spread=None if ensemble_knob else spread,
            error_label="relative 95 % t-interval width of mean porosity (-)" if ensemble_knob else None)
    return {"table": str(table), "defaults": str(defaults), "figures": {k: str(v) for k, v in figures.items()}}
