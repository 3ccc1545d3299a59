"""Ensemble curves of the finite-strain paths (dissertation ch. 5, "Ensemble Averaged Finite
Strain Response"): every realization's path history is interpolated onto a common strain grid,
and the ensemble mean and spread (standard deviation, 5-95 % band) are formed point by point.

Inputs are the history tables of :class:`dem.paths.PeriodicPath` (one per realization, or one
concatenated table with a ``realization`` column).  Strain measures of the output tables are
the engineering ones :mod:`analysis.calibrate` reads:

* isotropic: ``volumetric_strain`` = 1 - V/V0 (V0: the cell of the first history row, the
  confined state), ``mean_stress_Pa``, ``reference_mean_stress_Pa`` (the mean stress of that
  first row; one value per curve); the loading branch only (rows of the ``load_*`` stages
  where the strain exceeds every earlier strain, so unload-reload loops are left out);
* CTC: ``confinement_Pa``, ``axial_strain`` = 1 - L/L_conf and ``volumetric_strain`` =
  1 - V/V_conf from the start of axial loading (the history's log strains
  ``shear_axial_strain``/``shear_volumetric_strain`` converted), ``q_Pa``.

The mean tables carry the mean in the calibration's column (``mean_stress_Pa``, ``q_Pa``,
``volumetric_strain``) and the spread in ``<column>_std``, ``<column>_p05``, ``<column>_p95``,
plus ``n_realizations``; per-realization tables have a ``realization`` column.
"""
from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

SPREAD_SUFFIXES = ("_std", "_p05", "_p95")


def _split(histories) -> list[tuple[int, pd.DataFrame]]:
    """(realization, history) pairs from a DataFrame with a ``realization`` column, a dict
    realization -> DataFrame, or a list of DataFrames (numbered in order)."""
    if isinstance(histories, pd.DataFrame):
        if "realization" not in histories:
            raise ValueError("a single history table needs a 'realization' column")
        return [(int(r), g.reset_index(drop=True)) for r, g in histories.groupby("realization", sort=True)]
    if isinstance(histories, dict):
        return [(int(r), pd.DataFrame(h)) for r, h in sorted(histories.items())]
    out = list(histories)
    if not out:
        raise ValueError("histories is empty")
    return [(int(h["realization"].iloc[0]) if "realization" in h else k, pd.DataFrame(h))
            for k, h in enumerate(out)]


def _require(frame: pd.DataFrame, columns, what: str) -> None:
    missing = [c for c in columns if c not in frame]
    if missing:
        raise ValueError(f"{what} lacks column(s) {missing}")


def monotone_branch(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points where x exceeds every earlier x (a monotone loading branch of a path that
    may wind back); returns strictly increasing x and the matching y."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.zeros(len(x), dtype=bool)
    best = -np.inf
    for i, v in enumerate(x):
        if v > best:
            keep[i], best = True, v
    return x[keep], y[keep]


def isotropic_loading_curve(history: pd.DataFrame) -> pd.DataFrame:
    """Loading branch of one isotropic history: ``volumetric_strain`` (1 - V/V0) and
    ``mean_stress_Pa``, strictly increasing in strain, with ``reference_mean_stress_Pa``: the
    mean stress of the first history row, the state V0 belongs to (the confined realization),
    so a continuum model can be driven from the same state (:mod:`analysis.calibrate`)."""
    _require(history, ("stage", "volume_m3", "mean_stress_Pa"), "isotropic history")
    v0 = float(history["volume_m3"].iloc[0])
    load = history[history["stage"].astype(str).str.startswith("load")]
    if load.empty:
        raise ValueError("isotropic history has no 'load_*' rows")
    ev = 1.0 - load["volume_m3"].to_numpy(float) / v0
    x, y = monotone_branch(ev, load["mean_stress_Pa"].to_numpy(float))
    return pd.DataFrame({"volumetric_strain": x, "mean_stress_Pa": y,
                         "reference_mean_stress_Pa": float(history["mean_stress_Pa"].iloc[0])})


def ctc_shear_curve(history: pd.DataFrame, confinement_Pa: float) -> pd.DataFrame:
    """Axial-loading part of one CTC history: ``confinement_Pa``, ``axial_strain``
    (1 - L/L_conf), ``q_Pa`` and ``volumetric_strain`` (1 - V/V_conf), increasing axial strain."""
    _require(history, ("stage", "shear_axial_strain", "shear_volumetric_strain", "q_Pa"), "CTC history")
    if not (np.isfinite(confinement_Pa) and confinement_Pa > 0):
        raise ValueError(f"confinement_Pa must be a positive stress (Pa), got {confinement_Pa!r}")
    shear = history[history["stage"] == "shear"]
    if shear.empty:
        raise ValueError("CTC history has no 'shear' rows")
    ea = 1.0 - np.exp(-shear["shear_axial_strain"].to_numpy(float))
    ev = 1.0 - np.exp(-shear["shear_volumetric_strain"].to_numpy(float))
    x, keep_q = monotone_branch(ea, shear["q_Pa"].to_numpy(float))
    _, keep_v = monotone_branch(ea, ev)
    return pd.DataFrame({"confinement_Pa": float(confinement_Pa), "axial_strain": x, "q_Pa": keep_q,
                         "volumetric_strain": keep_v})


def common_grid(curves: Iterable[pd.DataFrame], x: str, n_points: int, start: float | None = None) -> np.ndarray:
    """Strain grid of ``n_points`` from ``start`` (default: the largest first strain of the
    curves) to the smallest last strain, so that every realization covers it (no extrapolation)."""
    curves = list(curves)
    if n_points < 2:
        raise ValueError(f"n_points must be at least 2, got {n_points}")
    lo = max(float(c[x].iloc[0]) for c in curves) if start is None else float(start)
    hi = min(float(c[x].iloc[-1]) for c in curves)
    if not hi > lo:
        raise ValueError(f"the realizations share no range of '{x}' (from {lo:.4g} to {hi:.4g})")
    return np.linspace(lo, hi, int(n_points))


def ensemble_on_grid(curves: list[pd.DataFrame], x: str, ys, grid: np.ndarray,
                     realizations=None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Interpolate every curve's ``ys`` columns onto ``grid`` (linear in x) and form the
    ensemble statistics.  Returns (mean table, per-realization table): the mean table has
    ``x``, each y as its mean, ``<y>_std`` (ddof 1; 0 with one realization), ``<y>_p05``,
    ``<y>_p95`` and ``n_realizations``; the per-realization table has ``realization``, x, ys."""
    grid = np.asarray(grid, float)
    ys = list(ys)
    if realizations is None:
        realizations = range(len(curves))
    values = {y: [] for y in ys}
    per = []
    for r, c in zip(realizations, curves):
        cx = c[x].to_numpy(float)
        if grid[0] < cx[0] - 1e-15 or grid[-1] > cx[-1] + 1e-15:
            raise ValueError(f"realization {r} covers '{x}' in [{cx[0]:.4g}, {cx[-1]:.4g}] only; "
                             f"the grid spans [{grid[0]:.4g}, {grid[-1]:.4g}]")
        row = pd.DataFrame({"realization": int(r), x: grid})
        for y in ys:
            v = np.interp(grid, cx, c[y].to_numpy(float))
            values[y].append(v)
            row[y] = v
        per.append(row)
    if not per:
        raise ValueError("no curves given")
    mean = pd.DataFrame({x: grid})
    for y in ys:
        a = np.vstack(values[y])
        mean[y] = a.mean(axis=0)
        mean[f"{y}_std"] = a.std(axis=0, ddof=1) if len(a) > 1 else 0.0
        mean[f"{y}_p05"] = np.percentile(a, 5.0, axis=0)
        mean[f"{y}_p95"] = np.percentile(a, 95.0, axis=0)
    mean["n_realizations"] = len(per)
    return mean, pd.concat(per, ignore_index=True)


def isotropic_ensemble(histories, n_points: int = 101) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Ensemble of isotropic loading branches: (mean table, per-realization table) on a common
    grid of ``volumetric_strain`` (1 - V/V0) with ``mean_stress_Pa`` and its spread."""
    pairs = _split(histories)
    curves = [isotropic_loading_curve(h) for _, h in pairs]
    grid = common_grid(curves, "volumetric_strain", n_points)
    mean, per = ensemble_on_grid(curves, "volumetric_strain", ["mean_stress_Pa"], grid, [r for r, _ in pairs])
    # the reference state of each curve travels with it: the realization's own for its rows,
    # the ensemble mean for the mean curve
    refs = {r: float(c["reference_mean_stress_Pa"].iloc[0]) for (r, _), c in zip(pairs, curves)}
    mean["reference_mean_stress_Pa"] = float(np.mean(list(refs.values())))
    per["reference_mean_stress_Pa"] = per["realization"].map(refs).astype(float)
    return mean, per


def ctc_ensemble(histories, confinement_Pa: float, n_points: int = 101) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Ensemble of the CTC curves at one confinement: (mean table, per-realization table) on a
    grid of ``axial_strain`` from 0 with ``q_Pa`` and ``volumetric_strain`` and their spread."""
    pairs = _split(histories)
    curves = [ctc_shear_curve(h, confinement_Pa) for _, h in pairs]
    grid = common_grid(curves, "axial_strain", n_points, start=max(0.0, max(float(c["axial_strain"].iloc[0]) for c in curves)))
    mean, per = ensemble_on_grid(curves, "axial_strain", ["q_Pa", "volumetric_strain"], grid, [r for r, _ in pairs])
    mean.insert(0, "confinement_Pa", float(confinement_Pa))
    per.insert(1, "confinement_Pa", float(confinement_Pa))
    return mean, per


def write_ensemble_tables(mean: pd.DataFrame, per_realization: pd.DataFrame, mean_path, per_path) -> tuple[Path, Path]:
    """Write the two tables as CSV (dem.tables.write_table: parents created, atomic, with
    provenance sidecars); returns the paths."""
    from dem.tables import write_table
    return write_table(mean_path, mean), write_table(per_path, per_realization)


def plot_ensemble_curve(table: pd.DataFrame, x: str, y: str, per_realization: pd.DataFrame | None = None,
                        ax=None, scale: float = 1.0, label: str | None = None, xlabel: str | None = None,
                        ylabel: str | None = None):
    """Mean curve with its 5-95 % band (and +-1 std as a darker band) on ``ax`` (a new figure
    when None); thin lines for the realizations when ``per_realization`` is given.  ``scale``
    multiplies y (e.g. 1e-6 for MPa).  Returns the figure."""
    _require(table, (x, y, f"{y}_std", f"{y}_p05", f"{y}_p95"), "ensemble table")
    from analysis.figures import axes_or_new

    ax = axes_or_new(ax, (4.0, 3.2))
    fig = ax.figure
    gx = table[x].to_numpy(float)
    m = table[y].to_numpy(float) * scale
    s = table[f"{y}_std"].to_numpy(float) * scale
    line, = ax.plot(gx, m, lw=1.8, label=label or "ensemble mean")
    color = line.get_color()
    ax.fill_between(gx, table[f"{y}_p05"].to_numpy(float) * scale, table[f"{y}_p95"].to_numpy(float) * scale,
                    color=color, alpha=0.18, lw=0, label="5-95 %")
    ax.fill_between(gx, m - s, m + s, color=color, alpha=0.3, lw=0, label="mean +- std")
    if per_realization is not None:
        for _, g in per_realization.groupby("realization"):
            ax.plot(g[x], g[y] * scale, color=color, lw=0.4, alpha=0.5)
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(ylabel or y)
    ax.legend(fontsize="small")
    return fig
