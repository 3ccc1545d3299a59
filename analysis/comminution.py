"""Comminution of the ensembles: PSD evolution, Wasserstein distances, crushed mass.

Reads the PSD snapshot files of isotropic crush-up runs (one HDF5 per realization, one group
per pressure level with ``diameter`` (m) and ``mass`` (kg) of every grain present and the
attributes ``target_pressure_Pa``, ``crushed_mass_fraction``), and builds the dissertation's
comminution results: ensemble cumulative PSDs against the initial Weibull fit (Figs 5.8-5.13),
the normalized Wasserstein table between ensembles of different n (Table 5.2), and the
crushed-mass fraction and grain count against pressure.
"""
from __future__ import annotations

from itertools import combinations
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from analysis.figures import _colors, _figure, save_figure
from analysis.psd import mass_cdf, mass_median, wasserstein_percent, weibull_fit, weibull_mass_cdf


def read_snapshots(path, n: int, realization: int) -> list[dict]:
    """Loading-stage snapshots of one run: dicts with n, realization, level (Pa), diameter, mass,
    crushed-mass fraction."""
    out = []
    with h5py.File(path, "r") as h5:
        for name in sorted(h5.keys()):
            g = h5[name]
            if not str(g.attrs.get("stage", "load")).startswith("load"):
                continue  # unload and reload points do not add a pressure level
            out.append({"n": n, "realization": realization, "stage": str(g.attrs.get("stage", "")),
                        "level_Pa": float(g.attrs["target_pressure_Pa"]),
                        "crushed_mass_fraction": float(g.attrs.get("crushed_mass_fraction", 0.0)),
                        "diameter": g["diameter"][()], "mass": g["mass"][()]})
    return out


def pool_by_level(snapshots: list[dict]) -> dict:
    """(n, level) -> pooled (diameter, mass) of all realizations at that level (last snapshot wins
    when a run recorded a level twice, e.g. on unload-reload)."""
    latest = {}
    for s in snapshots:
        latest[(s["n"], s["realization"], s["level_Pa"])] = s
    pooled: dict = {}
    for (n, _, level), s in latest.items():
        d, m = pooled.get((n, level), (np.empty(0), np.empty(0)))
        pooled[(n, level)] = (np.concatenate([d, s["diameter"]]), np.concatenate([m, s["mass"]]))
    return pooled


def crushing_table(snapshots: list[dict]) -> pd.DataFrame:
    """One row per n x level: ensemble mean and std of crushed-mass fraction and grain count."""
    rows = [{"n": s["n"], "realization": s["realization"], "level_Pa": s["level_Pa"],
             "crushed_mass_fraction": s["crushed_mass_fraction"], "n_grains": len(s["diameter"]),
             "mass_median_diameter_m": mass_median(s["diameter"], s["mass"])} for s in snapshots]
    t = pd.DataFrame(rows).drop_duplicates(["n", "realization", "level_Pa"], keep="last")
    return (t.groupby(["n", "level_Pa"])
            .agg(realizations=("realization", "nunique"),
                 crushed_mass_fraction_mean=("crushed_mass_fraction", "mean"),
                 crushed_mass_fraction_std=("crushed_mass_fraction", "std"),
                 n_grains_mean=("n_grains", "mean"),
                 mass_median_diameter_m=("mass_median_diameter_m", "mean"))
            .reset_index())


def wasserstein_table(pooled: dict, reference_diameter: float) -> pd.DataFrame:
    """Table 5.2: W1 between the mass-weighted diameter distributions of every pair of ensemble
    sizes at each level, divided by ``reference_diameter`` (the initial mass-median), in per cent."""
    levels = sorted({level for _, level in pooled})
    sizes = sorted({n for n, _ in pooled})
    rows = []
    for level in levels:
        for a, b in combinations(sizes, 2):
            if (a, level) in pooled and (b, level) in pooled:
                (da, ma), (db, mb) = pooled[(a, level)], pooled[(b, level)]
                rows.append({"level_Pa": level, "n_a": a, "n_b": b,
                             "wasserstein_percent": wasserstein_percent(da, db, reference_diameter,
                                                                        masses_a=ma, masses_b=mb)})
    return pd.DataFrame(rows, columns=["level_Pa", "n_a", "n_b", "wasserstein_percent"])


def psd_figure(pooled: dict, initial: tuple, path) -> Path:
    """Ensemble cumulative PSDs (mass passing vs diameter, log x) per n, one curve per level,
    against the Weibull fit of the initial PSD (dissertation Figs 5.8-5.13)."""
    sizes = sorted({n for n, _ in pooled})
    levels = sorted({level for _, level in pooled})
    fig = _figure(None, (5.0 * len(sizes), 4.2))
    axes = fig.subplots(1, len(sizes), squeeze=False)[0]
    shape, scale = weibull_fit(*initial[:1])
    colors = _colors(len(levels))
    for ax, n in zip(axes, sizes):
        d0 = np.sort(initial[0])
        grid = np.geomspace(max(d0.min(), 1e-6) / 3.0, d0.max() * 1.2, 200)
        ax.plot(grid * 1e3, weibull_mass_cdf(grid, shape, scale), "k--", lw=1.2,
                label=f"initial Weibull fit (k={shape:.2f}, λ={scale * 1e3:.3f} mm)")
        for level, color in zip(levels, colors):
            if (n, level) not in pooled:
                continue
            d, m = pooled[(n, level)]
            ds, f = mass_cdf(d, masses=m)
            ax.step(ds * 1e3, f, where="post", color=color, lw=1.0, label=f"{level / 1e6:g} MPa")
        ax.set_xscale("log")
        ax.set_xlabel("grain diameter (mm)")
        ax.set_ylabel("mass fraction passing (-)")
        ax.set_title(f"Ensemble PSD, n = {n}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, path)


def crushing_figure(table: pd.DataFrame, path) -> Path:
    """Crushed-mass fraction and grain count (relative to n) against pressure, per n."""
    fig = _figure(None, (10.0, 4.0))
    ax1, ax2 = fig.subplots(1, 2)
    for n, color in zip(sorted(table.n.unique()), _colors(table.n.nunique())):
        t = table[table.n == n].sort_values("level_Pa")
        ax1.errorbar(t.level_Pa / 1e6, t.crushed_mass_fraction_mean, yerr=t.crushed_mass_fraction_std.fillna(0),
                     marker="o", color=color, capsize=3, label=f"n = {n}")
        ax2.plot(t.level_Pa / 1e6, t.n_grains_mean / n, marker="o", color=color, label=f"n = {n}")
    ax1.set_xlabel("mean stress (MPa)")
    ax1.set_ylabel("crushed mass fraction (-)")
    ax1.set_title("Crushed mass against pressure")
    ax2.set_xlabel("mean stress (MPa)")
    ax2.set_ylabel("grains / initial grains (-)")
    ax2.set_title("Grain count against pressure")
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend()
    return save_figure(fig, path)


def comminution_outputs(psd_paths: list, sizes: list, realizations: list,
                        initial_diameters: np.ndarray, figure_paths: dict) -> dict:
    """Rule entry point: draws the figures ('psd', 'crushing') and returns the tables
    ('crushing', 'wasserstein') for the caller to write.

    psd_paths are ordered as the product of ``sizes`` x ``realizations``; initial_diameters
    (m) are the virgin grains of those realizations (reference PSD and median).
    """
    snapshots = []
    for (n, r), p in zip([(n, r) for n in sizes for r in realizations], psd_paths):
        snapshots += read_snapshots(p, n, r)
    table = crushing_table(snapshots)
    pooled = pool_by_level(snapshots)
    psd_figure(pooled, (np.asarray(initial_diameters),), figure_paths["psd"])
    crushing_figure(table, figure_paths["crushing"])
    return {"crushing": table, "wasserstein": wasserstein_table(pooled, mass_median(initial_diameters))}
