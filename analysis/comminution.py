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

from analysis.figures import sequential_colors, new_figure, save_figure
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
    fig = new_figure(None, (5.0 * len(sizes), 4.2))
    axes = fig.subplots(1, len(sizes), squeeze=False)[0]
    shape, scale = weibull_fit(*initial[:1])
    colors = sequential_colors(len(levels))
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
    fig = new_figure(None, (10.0, 4.0))
    ax1, ax2 = fig.subplots(1, 2)
    for n, color in zip(sorted(table.n.unique()), sequential_colors(table.n.nunique())):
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


def comminution_outputs(psd_paths: list, runs: list, initial_diameters: np.ndarray, figure_paths: dict) -> dict:
    """Rule entry point: draws the figures ('psd', 'crushing') and returns the tables
    ('crushing', 'wasserstein') for the caller to write.

    psd_paths: one PSD snapshot file per crush-up; runs: its (n, realization), in the same
    order; initial_diameters (m): the virgin grains of those realizations (reference PSD and
    median).
    """
    if len(runs) != len(psd_paths):
        raise ValueError(f"{len(psd_paths)} PSD files for {len(runs)} (n, realization) runs")
    snapshots = []
    for (n, r), p in zip(runs, psd_paths):
        snapshots += read_snapshots(p, int(n), int(r))
    table = crushing_table(snapshots)
    pooled = pool_by_level(snapshots)
    psd_figure(pooled, (np.asarray(initial_diameters),), figure_paths["psd"])
    crushing_figure(table, figure_paths["crushing"])
    return {"crushing": table, "wasserstein": wasserstein_table(pooled, mass_median(initial_diameters))}


# ----------------------------------------------------------------------------- comminuted ensembles
# Ch. 5 "Comminution due to Grain Fragmentation", Figs 5.26-5.35 and Appendix B: ensembles drawn
# from the crushed PSD at a pressure level (dem.cloud.write_comminuted_source_model) go through
# the same confinement and probes as the virgin ones; these functions compare the two.

VIRGIN = "virgin"


def level_psd(psd_paths, level_Pa: float) -> tuple[np.ndarray, np.ndarray]:
    """Every grain of the crush-up runs ``psd_paths`` at the loading stage to ``level_Pa`` (Pa),
    pooled over the runs: (diameters (k,) m, book masses (k,) kg).  A run without that loading
    level is an error that names the file and the levels it has."""
    diameters, masses = [], []
    for path in psd_paths:
        snaps = [s for s in read_snapshots(path, 0, 0) if np.isclose(s["level_Pa"], level_Pa, rtol=1e-9, atol=0)]
        if not snaps:
            have = sorted({s["level_Pa"] for s in read_snapshots(path, 0, 0)})
            raise ValueError(f"{path}: no loading snapshot at {level_Pa:g} Pa (it has {have}); the comminuted "
                             "level must be one of finite_strain.isotropic_levels_Pa")
        diameters.append(snaps[0]["diameter"])
        masses.append(snaps[0]["mass"])
    return np.concatenate(diameters), np.concatenate(masses)


def ensemble_label(level_Pa) -> str:
    """'virgin' for None, else 'comminuted at <level> MPa'."""
    return VIRGIN if level_Pa is None else f"comminuted at {float(level_Pa) / 1e6:g} MPa"


def comminuted_comparison_table(moduli_by_ensemble: dict, seed: int = 0, n_boot: int = 2000) -> pd.DataFrame:
    """Apparent moduli and bound ratios of virgin and comminuted ensembles side by side.

    moduli_by_ensemble: {level_Pa or None (virgin): moduli table} in the format of
    :func:`analysis.homogenization.moduli_table` (one row per realization x boundary x kind).
    Each ensemble is filtered (:func:`analysis.ensemble.mark_outliers`) and its bound ratios
    formed (:func:`analysis.ensemble.bound_ratio_table`) on its own.

    Returns one row per ensemble x confinement x kind x n x modulus: ``ensemble``,
    ``comminution_level_Pa`` (NaN for virgin), ``confinement_Pa``, ``kind``, ``n``,
    ``modulus``, ``KUBC_mean_Pa``, ``KUBC_std_Pa``, ``SUBC_mean_Pa``, ``SUBC_std_Pa`` (over kept
    realizations), ``KUBC_nonpositive``, ``SUBC_nonpositive`` (kept realizations whose apparent
    modulus is <= 0: a probe whose tensor is not positive definite, e.g. a stress probe that made
    the packing slip; they stay in the means, as in the homogenization stage, and are counted
    here so that a mean they dominate is recognised), ``ratio``, ``ci_low``, ``ci_high``, ``level`` (bootstrap coverage),
    ``n_upper``, ``n_lower``, ``porosity_mean``, ``window_mean_m`` (mean window edge of the
    kept realizations' probed states, m; where the moduli tables have ``window``), and ``KUBC_vs_virgin``, ``SUBC_vs_virgin``,
    ``ratio_vs_virgin`` (each over the virgin row of the same confinement, kind, n and modulus;
    NaN where there is none).
    """
    from analysis import ensemble

    keys = ["confinement_Pa", "kind", "n"]
    frames = []
    for level, moduli in moduli_by_ensemble.items():
        marked, _ = ensemble.mark_outliers(moduli)
        ratios = ensemble.bound_ratio_table(marked, seed=seed, n_boot=n_boot)
        kept = marked[marked["kept"]]
        rows = []
        for key, g in kept.groupby(keys + ["boundary"], sort=True):
            for m in ("E", "G", "K"):
                rows.append({**dict(zip(keys + ["boundary"], key)), "modulus": m, "mean": g[m].mean(),
                             "std": g[m].std(ddof=1) if len(g) > 1 else np.nan,
                             "nonpositive": int((g[m] <= 0).sum())})
        stats = pd.DataFrame(rows).pivot_table(index=keys + ["modulus"], columns="boundary",
                                               values=["mean", "std", "nonpositive"], dropna=False)
        stats.columns = [f"{b}_{s}" if s == "nonpositive" else f"{b}_{s}_Pa" for s, b in stats.columns]
        porosity = kept.groupby(keys)["porosity"].mean().rename("porosity_mean")
        t = (ratios.merge(stats.reset_index(), on=keys + ["modulus"], how="left")
             .merge(porosity.reset_index(), on=keys, how="left"))
        if "window" in kept:
            t = t.merge(kept.groupby(keys)["window"].mean().rename("window_mean_m").reset_index(), on=keys,
                        how="left")
        for b in ("KUBC", "SUBC"):
            t[f"{b}_nonpositive"] = t[f"{b}_nonpositive"].fillna(0).astype(int)
        t.insert(0, "comminution_level_Pa", np.nan if level is None else float(level))
        t.insert(0, "ensemble", ensemble_label(level))
        frames.append(t)
    out = pd.concat(frames, ignore_index=True)
    cols = ["ensemble", "comminution_level_Pa", *keys, "modulus", "KUBC_mean_Pa", "KUBC_std_Pa", "SUBC_mean_Pa",
            "SUBC_std_Pa", "KUBC_nonpositive", "SUBC_nonpositive", "ratio", "ci_low", "ci_high", "level", "n_upper",
            "n_lower", "porosity_mean", "window_mean_m"]
    out = out[[c for c in cols if c in out.columns]]
    virgin = out[out["ensemble"] == VIRGIN].set_index(keys + ["modulus"])
    index = pd.MultiIndex.from_frame(out[keys + ["modulus"]])
    for col, name in (("KUBC_mean_Pa", "KUBC_vs_virgin"), ("SUBC_mean_Pa", "SUBC_vs_virgin"),
                      ("ratio", "ratio_vs_virgin")):
        out[name] = out[col].to_numpy(float) / virgin[col].reindex(index).to_numpy(float)
    return out


def comminuted_comparison_figure(table: pd.DataFrame, path, kind: str = "secant") -> Path:
    """Virgin against comminuted ensembles, one column per confinement: the ensemble-mean
    apparent Young's moduli under KUBC (filled) and SUBC (open) with their realization spread
    (top), and the bound ratios <KUBC>/<SUBC> of E, K, G with their bootstrap intervals
    (bottom), against n; one colour per ensemble (``kind`` moduli, secant by default)."""
    t = table[table["kind"] == kind]
    if t.empty:
        raise ValueError(f"comparison table has no '{kind}' rows")
    confs = sorted(t["confinement_Pa"].unique())
    names = list(dict.fromkeys(t.sort_values("comminution_level_Pa", na_position="first")["ensemble"]))
    colors = dict(zip(names, sequential_colors(len(names))))
    log = t["n"].max() / t["n"].min() >= 10.0
    markers = {"E": "o", "K": "s", "G": "^"}
    fig = new_figure(None, (5.0 * len(confs), 8.0))
    axes = fig.subplots(2, len(confs), squeeze=False)
    for col, conf in enumerate(confs):
        top, bottom = axes[0, col], axes[1, col]
        for k, name in enumerate(names):
            shift = 10.0 ** ((k - (len(names) - 1) / 2.0) * 0.03) if log else 1.0 + (k - (len(names) - 1) / 2.0) * 0.03
            g = t[(t["ensemble"] == name) & (t["confinement_Pa"] == conf)].sort_values("n")
            e = g[g["modulus"] == "E"]
            x = e["n"].to_numpy(float) * shift
            for b, face in (("KUBC", colors[name]), ("SUBC", "none")):
                top.errorbar(x, e[f"{b}_mean_Pa"] / 1e9, yerr=e[f"{b}_std_Pa"].fillna(0.0) / 1e9, marker="o",
                             mfc=face, color=colors[name], capsize=3, linestyle="-" if b == "KUBC" else "--",
                             label=f"{name}, {b}")
            for m, marker in markers.items():
                r = g[g["modulus"] == m]
                xr = r["n"].to_numpy(float) * shift
                bottom.plot(xr, r["ratio"], marker=marker, color=colors[name], linestyle="-",
                            label=f"{name}, {m}")
                bottom.vlines(xr, r["ci_low"], r["ci_high"], color=colors[name], linewidth=1.0)
        bottom.axhline(1.0, color="0.5", linestyle=":", linewidth=1.0)
        sizes = sorted(t["n"].unique())
        for ax in (top, bottom):
            if log:
                ax.set_xscale("log")
            else:  # the series are spread by a few per cent around each n (display only)
                ax.set_xlim(0.9 * sizes[0], 1.1 * sizes[-1])
            ax.set_xticks(sizes, [f"{int(n):,}" for n in sizes])
            ax.minorticks_off()
            ax.set_xlabel("Number of particles n (-)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
        top.set_ylabel(f"apparent {kind} Young's modulus E (GPa)")
        top.set_title(f"E at {conf / 1e6:g} MPa: virgin and comminuted")
        bottom.set_ylabel("bound ratio ⟨KUBC⟩ / ⟨SUBC⟩ (-)")
        bottom.set_title(f"Bound ratios at {conf / 1e6:g} MPa ({kind})")
    return save_figure(fig, path)


def tables_by_level(virgin, comminuted, levels_Pa) -> dict:
    """A gathering rule's inputs as the outputs functions take them: {None: the virgin
    ensemble's tables, level (Pa): the tables of the ensembles comminuted at that level}.
    comminuted and levels_Pa: one entry per comminuted table, in the same order."""
    tables = {None: list(virgin)}
    for level, path in zip(levels_Pa, comminuted):
        tables.setdefault(level, []).append(path)
    return tables


def comminuted_comparison_outputs(probe_csvs: dict, seed: int, table_path, figure_path) -> pd.DataFrame:
    """Rule entry point: {level_Pa or None (virgin): probe CSV paths} -> the comparison table
    (written to ``table_path``) and its figure (``figure_path``)."""
    from analysis.homogenization import moduli_table
    from dem.tables import write_table

    moduli = {level: moduli_table(pd.concat([pd.read_csv(p) for p in paths], ignore_index=True))
              for level, paths in probe_csvs.items()}
    table = comminuted_comparison_table(moduli, seed=seed)
    write_table(table_path, table)
    comminuted_comparison_figure(table, figure_path)
    return table


# ----------------------------------------------------------------------------- window size and porosity
# Figs 5.16-5.25 for the comminuted ensembles: the window (mean box edge) and porosity of every
# confined realization, as the virgin ensembles have them (analysis.ensemble.summary_table and
# ensemble_statistics), side by side.


def comminuted_window_statistics(summaries: dict) -> pd.DataFrame:
    """Ensemble means and spreads of window size, porosity and coordination number, virgin and
    comminuted, with the window-size law of each ensemble.

    summaries: {level_Pa or None (virgin): confinement summary table
    (:func:`analysis.ensemble.summary_table`, one row per confined realization)}.  Returns
    :func:`analysis.ensemble.ensemble_statistics` of each ensemble (one row per boundary x
    sigma_c x n_grains) with ``ensemble`` and ``comminution_level_Pa`` (NaN for virgin) first,
    the law w = c n^(1/3) of that ensemble at that boundary and confinement
    (:func:`analysis.ensemble.window_size_law`: ``window_law_c_mm``, ``window_law_exponent``;
    the exponent NaN with one size), and ``window_vs_virgin`` (window mean over the virgin one of the same
    boundary, confinement and n) and ``porosity_minus_virgin``.
    """
    from analysis import ensemble

    if not summaries:
        raise ValueError("comminuted_window_statistics: no summaries")
    frames = []
    for level, summary in summaries.items():
        stats = ensemble.ensemble_statistics(summary)
        laws = []
        for (b, conf), g in stats.groupby(["boundary", "sigma_c_Pa"], sort=False):
            law = ensemble.window_size_law(g["n_grains"].to_numpy(), g["window_size_m_mean"].to_numpy())
            laws.append({"boundary": b, "sigma_c_Pa": conf, **law})
        stats = stats.merge(pd.DataFrame(laws), on=["boundary", "sigma_c_Pa"], how="left")
        stats.insert(0, "comminution_level_Pa", np.nan if level is None else float(level))
        stats.insert(0, "ensemble", ensemble_label(level))
        frames.append(stats)
    out = pd.concat(frames, ignore_index=True)
    keys = ["boundary", "sigma_c_Pa", "n_grains"]
    virgin = out[out["ensemble"] == VIRGIN].set_index(keys)
    index = pd.MultiIndex.from_frame(out[keys])
    out["window_vs_virgin"] = (out["window_size_m_mean"].to_numpy(float)
                               / virgin["window_size_m_mean"].reindex(index).to_numpy(float))
    out["porosity_minus_virgin"] = (out["porosity_mean"].to_numpy(float)
                                    - virgin["porosity_mean"].reindex(index).to_numpy(float))
    return out


def comminuted_window_figure(statistics: pd.DataFrame, path) -> Path:
    """Ensemble-mean window size (mm) and porosity against n, virgin and comminuted (one colour
    per ensemble, one marker per confinement), error bars one sample standard deviation over
    realizations; ``statistics``: :func:`comminuted_window_statistics`."""
    if statistics.empty:
        raise ValueError("window statistics table is empty")
    names = list(dict.fromkeys(statistics.sort_values("comminution_level_Pa", na_position="first")["ensemble"]))
    colors = dict(zip(names, sequential_colors(len(names))))
    confs = sorted(statistics["sigma_c_Pa"].unique())
    markers = dict(zip(confs, "osD^v<>p"))
    log = statistics["n_grains"].max() / statistics["n_grains"].min() >= 10.0
    fig = new_figure(None, (10.0, 4.2))
    ax_w, ax_p = fig.subplots(1, 2)
    series = list(statistics.groupby(["ensemble", "sigma_c_Pa", "boundary"], sort=False))
    for k, ((name, conf, bnd), g) in enumerate(series):
        g = g.sort_values("n_grains")
        spread = (k - (len(series) - 1) / 2.0) * 0.03  # a few per cent along x, display only
        x = g["n_grains"].to_numpy(float) * (10.0 ** spread if log else 1.0 + spread)
        style = dict(color=colors[name], marker=markers[conf], capsize=3, label=f"{name}, {conf / 1e6:g} MPa, {bnd}")
        ax_w.errorbar(x, 1e3 * g["window_size_m_mean"], yerr=1e3 * g["window_size_m_std"].fillna(0.0), **style)
        ax_p.errorbar(x, g["porosity_mean"], yerr=g["porosity_std"].fillna(0.0), **style)
    sizes = sorted(statistics["n_grains"].unique())
    for ax, what, unit in ((ax_w, "window size", "mm"), (ax_p, "porosity", "-")):
        if log:
            ax.set_xscale("log")
        else:
            ax.set_xlim(0.85 * sizes[0], 1.15 * sizes[-1])
        ax.set_xticks(sizes, [f"{int(n):,}" for n in sizes])
        ax.minorticks_off()
        ax.set_xlabel("Number of particles n (-)")
        ax.set_ylabel(f"{what} ({unit})")
        ax.set_title(f"Ensemble-mean {what}: virgin and comminuted", fontsize="medium")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="x-small")
    return save_figure(fig, path)


def comminuted_window_outputs(summary_csvs: dict, table_path, statistics_path, figure_path) -> pd.DataFrame:
    """Rule entry point: {level_Pa or None (virgin): confinement summary CSV paths} -> the table
    of every confined realization with ``ensemble`` and ``comminution_level_Pa`` columns
    (``table_path``), the ensemble statistics (``statistics_path``) and their figure.  Returns
    the statistics."""
    from analysis.ensemble import summary_table
    from dem.tables import write_table

    summaries = {level: summary_table(paths) for level, paths in summary_csvs.items()}
    rows = [t.assign(ensemble=ensemble_label(level), comminution_level_Pa=np.nan if level is None else float(level))
            for level, t in summaries.items()]
    write_table(table_path, pd.concat(rows, ignore_index=True))
    statistics = comminuted_window_statistics(summaries)
    write_table(statistics_path, statistics)
    comminuted_window_figure(statistics, figure_path)
    return statistics
