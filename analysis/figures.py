"""Figures of the ensemble stages: window size and porosity, moduli statistics, bounds, RVE.

Dissertation ch. 5: ensemble-mean window size and porosity versus n (Figs 5.14-5.15),
histograms of the apparent moduli (Appendix A), ratios of upper to lower bound means versus n
(secant: Voigt/Reuss, tangent: Sachs/Taylor; Figs 5.2-5.7), the RVE size against
confinement (Fig. 5.63) and effective moduli against confinement (Figs 5.64-5.66); plus a
Weibull goodness-of-fit figure for the modulus distributions.

Every figure is drawn with matplotlib's Agg renderer on a `matplotlib.figure.Figure` (no
pyplot state), with labelled axes and units, a legend and a title saying what it shows; the
n axis is logarithmic where n spans a decade or more. For each figure there is a
``plot_*`` function that returns the Figure (so its axes can be inspected) and a
``*new_figure`` function that writes it as PNG (default 150 dpi, exact requested size: no
tight bounding box) and returns the written path. Files are written under a temporary name
and renamed, so an interrupted job leaves no half-written figure.

Tables are those of `analysis.ensemble` (confinement summaries, the moduli table, the ratio
table of `bound_ratio_table`, the RVE table of `rve_table`), as DataFrames or CSV paths.
Axes show moduli and stresses in MPa and lengths in mm; the tables stay in SI units.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from analysis.ensemble import (
    KINDS,
    LOWER,
    UPPER,
    TableLike,
    as_frame,
    check_moduli,
    kept_rows,
    require_columns,
    ensemble_statistics,
    weibull_fit_table,
)
from dem.provenance import figure_metadata
from dem.state import atomic_path

__all__ = [
    "save_figure",
    "plot_window_and_porosity",
    "window_and_porosity_figure",
    "plot_moduli_histogram",
    "moduli_histograms",
    "plot_weibull_fit",
    "weibull_fit_figure",
    "plot_bound_ratios",
    "bound_ratio_figure",
    "plot_rve",
    "rve_figure",
    "plot_effective_moduli",
    "effective_moduli_figure",
]

DPI = 150
_PANEL = (4.0, 3.2)  # default size of one panel, inches
_MODULUS_NAME = {"E": "Young's modulus E", "G": "shear modulus G", "K": "bulk modulus K"}
# Bound pair of each modulus kind, upper/lower: KUBC gives the upper bound, SUBC the lower.
_PAIR = {"secant": ("Voigt", "Reuss"), "tangent": ("Taylor", "Sachs")}
_RATIO_LABEL = {"secant": "Voigt/Reuss", "tangent": "Sachs/Taylor"}
_BOUNDARY_STYLE = {UPPER: dict(marker="^", linestyle="-"), LOWER: dict(marker="v", linestyle="--"),
                   "walls": dict(marker="s", linestyle="-"), "periodic": dict(marker="o", linestyle="--")}


# ----------------------------------------------------------------------------- helpers


def new_figure(figsize, default) -> Figure:
    """A Figure (constrained layout, Agg canvas, no pyplot state) of ``figsize`` inches, or ``default`` when None."""
    size = default if figsize is None else tuple(float(v) for v in figsize)
    if len(size) != 2 or not all(np.isfinite(v) and v > 0 for v in size):
        raise ValueError(f"figsize must be two positive numbers (inches), got {figsize}")
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def axes_or_new(ax, figsize=_PANEL):
    """``ax`` itself, or the axes of a new off-screen figure of ``figsize`` inches (the
    plotting functions that draw into a caller's axes or a figure of their own use it)."""
    return ax if ax is not None else new_figure(figsize, _PANEL).add_subplot()


def _grid_size(rows: int, cols: int) -> tuple[float, float]:
    return (_PANEL[0] * cols, _PANEL[1] * rows + 0.6)


def save_figure(fig: Figure, path: str | PathLike, dpi: float = DPI) -> Path:
    """Write `fig` as PNG to `path` (parents created) at `dpi`; returns the Path.

    The image is exactly figsize x dpi pixels (no tight bounding box); its provenance is in
    the PNG text chunk ``dem_provenance`` (``dem.provenance.read_provenance``)."""
    dpi = float(dpi)
    if not (np.isfinite(dpi) and dpi > 0):
        raise ValueError(f"dpi must be positive, got {dpi}")
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"path must end in .png, got {path}")
    with atomic_path(path) as tmp:  # the project's one atomic writer (dem.state)
        fig.savefig(tmp, format="png", dpi=dpi, metadata=figure_metadata())
    return path


def _n_label(n) -> str:
    """Grain count in the mantissa x 10^k form of the dissertation's figures."""
    n = int(n)
    k = int(np.floor(np.log10(n))) if n > 0 else 0
    m = n / 10**k
    if np.isclose(m, round(m)) and n >= 1000:
        m = int(round(m))
        return f"$10^{{{k}}}$" if m == 1 else f"${m}\\times10^{{{k}}}$"
    return f"{n:,}"


def _mpa(pa) -> str:
    return f"{float(pa) / 1e6:g} MPa"


def _log_if_decades(ax, values, axis: str = "x") -> None:
    """Logarithmic axis when the positive values span a factor of 10 or more."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if v.size and v.max() / v.min() >= 10.0:
        (ax.set_xscale if axis == "x" else ax.set_yscale)("log")


def _offsets(k: int, count: int, log: bool) -> float:
    """Display-only horizontal spread of `count` series sharing x values (factor on log axes)."""
    s = (k - (count - 1) / 2.0) * 0.025
    return 10.0**s if log else 1.0 + s


def sequential_colors(count: int):
    """``count`` colours along viridis (dark to light), one per level of an ordered series."""
    from matplotlib import colormaps
    cmap = colormaps["viridis"]
    return [cmap(v) for v in (np.linspace(0.0, 0.85, count) if count > 1 else [0.0])]


def _interval_bars(ax, x, lo, hi, color) -> None:
    """Vertical bars from lo to hi with caps; drawn as given (a point estimate may lie
    outside a percentile interval, which matplotlib's errorbar cannot show)."""
    ax.vlines(x, lo, hi, color=color, linewidth=1.2)
    ax.plot(x, lo, linestyle="none", marker="_", color=color, markersize=8)
    ax.plot(x, hi, linestyle="none", marker="_", color=color, markersize=8)


# ----------------------------------------------------------------------------- Figs 5.14-5.15


def plot_window_and_porosity(summary: TableLike, figsize=None) -> Figure:
    """Ensemble-mean window size (mm) and porosity versus n, per confinement and boundary.

    `summary` is a confinement summary table (`analysis.ensemble.summary_table`) or its
    `ensemble_statistics`. Two panels; error bars are one sample standard deviation of the
    ensemble (none where the ensemble has one realization). Series sharing an n are spread
    by a few percent along x (display only) so that their bars stay apart.
    """
    s = as_frame(summary, "summary")
    stats = s if "porosity_mean" in s.columns else ensemble_statistics(s)
    fig = new_figure(figsize, _grid_size(1, 2))
    ax_w, ax_p = fig.subplots(1, 2)
    confs = sorted(stats["sigma_c_Pa"].unique())
    colors = dict(zip(confs, sequential_colors(len(confs))))
    series = list(stats.groupby(["sigma_c_Pa", "boundary"], sort=True))
    log = stats["n_grains"].max() / stats["n_grains"].min() >= 10.0
    for k, ((conf, bnd), g) in enumerate(series):
        g = g.sort_values("n_grains")
        x = g["n_grains"].to_numpy(float) * _offsets(k, len(series), log)
        style = dict(color=colors[conf], capsize=3, **_BOUNDARY_STYLE.get(bnd, dict(marker="o")))
        label = f"{_mpa(conf)}, {bnd}"
        ax_w.errorbar(x, 1e3 * g["window_size_m_mean"], yerr=1e3 * g["window_size_m_std"], label=label, **style)
        ax_p.errorbar(x, g["porosity_mean"], yerr=g["porosity_std"], label=label, **style)
    for ax, what, unit in ((ax_w, "Window size", "mm"), (ax_p, "Porosity", "-")):
        _log_if_decades(ax, stats["n_grains"])
        ax.set_xlabel("Number of particles n (-)")
        ax.set_ylabel(f"{what} ({unit})")
        ax.set_title(f"Ensemble-mean {what.lower()}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(title="confinement, boundary", fontsize="small")
    _log_if_decades(ax_w, 1e3 * stats["window_size_m_mean"], "y")
    fig.suptitle("Window size and porosity of confined realizations versus number of particles "
                 "(mean ± 1 s.d.)")
    return fig


def window_and_porosity_figure(summary: TableLike, path: str | PathLike, figsize=None, dpi: float = DPI) -> Path:
    """Write `plot_window_and_porosity` to `path` (PNG); returns the path."""
    return save_figure(plot_window_and_porosity(summary, figsize), path, dpi)


# ----------------------------------------------------------------------------- Appendix A


def _present_kinds(t: pd.DataFrame) -> list[str]:
    return [k for k in KINDS if k in set(t["kind"])]


def plot_moduli_histogram(table: TableLike, n: int, confinement_Pa: float,
                          moduli: Sequence[str] = ("E", "G", "K"), figsize=None) -> Figure:
    """Histograms of the apparent moduli of one ensemble (n grains at one confinement).

    One row of panels per modulus kind present (secant, tangent), one column per modulus;
    each panel overlays KUBC and SUBC on common bins. Only rows kept by the outlier filter
    are counted (all rows when there is no ``kept`` column).
    """
    t = as_frame(table)
    moduli = check_moduli(t, moduli)
    t = kept_rows(t)
    g = t[(t["n"] == n) & np.isclose(t["confinement_Pa"].to_numpy(float), float(confinement_Pa))]
    if len(g) == 0:
        raise ValueError(f"table has no kept rows for n = {n} at confinement_Pa = {confinement_Pa}")
    kinds = _present_kinds(g)
    fig = new_figure(figsize, _grid_size(len(kinds), len(moduli)))
    axes = np.atleast_2d(fig.subplots(len(kinds), len(moduli), squeeze=False))
    for i, kind in enumerate(kinds):
        gk = g[g["kind"] == kind]
        for j, m in enumerate(moduli):
            ax = axes[i, j]
            v_all = gk[m].to_numpy(float) / 1e6
            edges = np.histogram_bin_edges(v_all, bins="auto")
            for b, color in ((UPPER, "C3"), (LOWER, "C0")):
                v = gk.loc[gk["boundary"] == b, m].to_numpy(float) / 1e6
                bound = _PAIR[kind][0 if b == UPPER else 1]
                ax.hist(v, bins=edges, alpha=0.55, color=color, edgecolor=color,
                        label=f"{b} ({bound}), {v.size} realizations")
            ax.set_xlabel(f"{m} (MPa)")
            ax.set_ylabel("Realizations (count)")
            ax.set_title(f"{_MODULUS_NAME.get(m, m)}, {kind}")
            ax.legend(fontsize="small")
    fig.suptitle(f"Apparent moduli of the n = {_n_label(n)} ensemble at {_mpa(confinement_Pa)} confinement")
    return fig


def moduli_histograms(table: TableLike, out_dir: str | PathLike, moduli: Sequence[str] = ("E", "G", "K"),
                      figsize=None, dpi: float = DPI) -> list[Path]:
    """One histogram figure per n and confinement (`plot_moduli_histogram`), written to
    ``out_dir/moduli_histogram_n{n}_{confinement in MPa}MPa.png``; returns the paths."""
    t = as_frame(table)
    check_moduli(t, moduli)
    out_dir = Path(out_dir)
    paths = []
    for (n, conf), _ in kept_rows(t).groupby(["n", "confinement_Pa"], sort=True):
        fig = plot_moduli_histogram(t, int(n), float(conf), moduli, figsize)
        paths.append(save_figure(fig, out_dir / f"moduli_histogram_n{int(n)}_{float(conf) / 1e6:g}MPa.png", dpi))
    return paths


# ----------------------------------------------------------------------------- Weibull


def plot_weibull_fit(table: TableLike, kind: str = "secant", moduli: Sequence[str] = ("E", "G", "K"),
                     figsize=None) -> Figure:
    """Empirical CDF of each modulus distribution against its fitted Weibull CDF.

    For one modulus `kind`: one row of panels per modulus, one column per confinement x
    boundary; each panel holds one ensemble per n (steps: empirical CDF of the kept values;
    line: Weibull CDF with the maximum-likelihood shape and scale of
    `analysis.ensemble.weibull_fit_table`). The legend gives shape k and the KS p-value.
    Ensembles that cannot be fitted (fewer than 3 values) show only their empirical CDF.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    t = as_frame(table)
    moduli = check_moduli(t, moduli)
    t = kept_rows(t)
    t = t[t["kind"] == kind]
    if len(t) == 0:
        raise ValueError(f"table has no kept rows of kind {kind!r}")
    fits = weibull_fit_table(t, moduli).set_index(["n", "confinement_Pa", "boundary", "modulus"])
    cols = [(c, b) for c in sorted(t["confinement_Pa"].unique()) for b in (UPPER, LOWER)
            if ((t["confinement_Pa"] == c) & (t["boundary"] == b)).any()]
    ns = sorted(t["n"].unique())
    colors = dict(zip(ns, sequential_colors(len(ns))))
    fig = new_figure(figsize, _grid_size(len(moduli), len(cols)))
    axes = fig.subplots(len(moduli), len(cols), squeeze=False)
    for i, m in enumerate(moduli):
        for j, (conf, b) in enumerate(cols):
            ax = axes[i, j]
            g = t[(t["confinement_Pa"] == conf) & (t["boundary"] == b)]
            for n in ns:
                x = np.sort(g.loc[g["n"] == n, m].to_numpy(float))
                if x.size == 0:
                    continue
                f = fits.loc[(n, conf, b, m)]
                ecdf = np.arange(1, x.size + 1) / x.size
                ax.step(x / 1e6, ecdf, where="post", color=colors[n], alpha=0.8,
                        label=f"n = {_n_label(n)}: empirical ({x.size})")
                if bool(f["fitted"]):
                    xs = np.linspace(x[0], x[-1], 200)
                    cdf = 1.0 - np.exp(-(xs / f["scale_Pa"]) ** f["shape"])
                    ax.plot(xs / 1e6, cdf, color=colors[n], linestyle="--",
                            label=f"Weibull k = {f['shape']:.3g}, KS p = {f['ks_pvalue']:.2f}")
            ax.set_xlabel(f"{m} (MPa)")
            ax.set_ylabel("Cumulative probability (-)")
            ax.set_ylim(0.0, 1.02)
            ax.set_title(f"{m}, {b}, {_mpa(conf)}")
            ax.legend(fontsize="x-small", loc="lower right")  # a CDF leaves that corner empty
    fig.suptitle(f"Weibull fits of the {kind} apparent moduli: empirical versus fitted CDF")
    return fig


def weibull_fit_figure(table: TableLike, path: str | PathLike, kind: str = "secant",
                       moduli: Sequence[str] = ("E", "G", "K"), figsize=None, dpi: float = DPI) -> Path:
    """Write `plot_weibull_fit` to `path` (PNG); returns the path."""
    return save_figure(plot_weibull_fit(table, kind, moduli, figsize), path, dpi)


# ----------------------------------------------------------------------------- Figs 5.2-5.7


def plot_bound_ratios(ratio_table: TableLike, delta: float = 0.05, figsize=None) -> Figure:
    """Ratios <KUBC>/<SUBC> of ensemble-mean moduli versus n with their bootstrap intervals.

    `ratio_table` is the output of `analysis.ensemble.bound_ratio_table`. One row of panels
    per modulus kind present (secant: Voigt/Reuss, tangent: Sachs/Taylor), one panel per
    modulus; one curve per confinement. Dashed line: 1 + delta (the Hill-condition
    tolerance of the study), dotted line: 1. Bars are the bootstrap intervals of the table,
    drawn as given; curves sharing an n are spread by a few percent along x (display only).
    To draw one confinement or one kind per figure (as Figs 5.2-5.7), filter the table.
    """
    r = as_frame(ratio_table, "ratio_table")
    require_columns(r, ["confinement_Pa", "kind", "n", "modulus", "ratio", "ci_low", "ci_high"], "ratio_table")
    delta = float(delta)
    if not (np.isfinite(delta) and delta > 0):
        raise ValueError(f"delta must be positive, got {delta}")
    kinds = _present_kinds(r)
    if not kinds:
        raise ValueError(f"ratio_table column 'kind' must hold {KINDS}")
    moduli = list(dict.fromkeys(r["modulus"]))
    confs = sorted(r["confinement_Pa"].unique())
    colors = dict(zip(confs, sequential_colors(len(confs))))
    level = float(r["level"].iloc[0]) if "level" in r.columns else None
    log = r["n"].max() / r["n"].min() >= 10.0
    fig = new_figure(figsize, _grid_size(len(kinds), len(moduli)))
    axes = fig.subplots(len(kinds), len(moduli), squeeze=False, sharex=True)
    for i, kind in enumerate(kinds):
        for j, m in enumerate(moduli):
            ax = axes[i, j]
            for k, conf in enumerate(confs):
                g = r[(r["kind"] == kind) & (r["modulus"] == m) & (r["confinement_Pa"] == conf)].sort_values("n")
                if len(g) == 0:
                    continue
                x = g["n"].to_numpy(float) * _offsets(k, len(confs), log)
                ax.plot(x, g["ratio"], marker="o", color=colors[conf], label=_mpa(conf))
                _interval_bars(ax, x, g["ci_low"].to_numpy(float), g["ci_high"].to_numpy(float), colors[conf])
            ax.axhline(1.0 + delta, color="k", linestyle="--", linewidth=1.0, label=f"1 + δ = {1 + delta:g}")
            ax.axhline(1.0, color="0.5", linestyle=":", linewidth=1.0)
            _log_if_decades(ax, r["n"])
            ax.set_xlabel("Number of particles n (-)")
            ax.set_ylabel(f"⟨{m}⟩ {UPPER} / ⟨{m}⟩ {LOWER} (-)")
            ax.set_title(f"{m}: {_RATIO_LABEL[kind]} bounds ({kind} moduli)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(title="confinement", fontsize="small")
    ci = f"bootstrap {100 * level:g} % intervals" if level is not None else "bootstrap intervals"
    fig.suptitle(f"Ratio of upper (KUBC: Voigt, Taylor) to lower (SUBC: Reuss, Sachs) bound ensemble "
                 f"means versus n, {ci}")
    return fig


def bound_ratio_figure(ratio_table: TableLike, path: str | PathLike, delta: float = 0.05,
                       figsize=None, dpi: float = DPI) -> Path:
    """Write `plot_bound_ratios` to `path` (PNG); returns the path."""
    return save_figure(plot_bound_ratios(ratio_table, delta, figsize), path, dpi)


# ----------------------------------------------------------------------------- Fig. 5.63


def plot_rve(rve_table: TableLike, figsize=None) -> Figure:
    """RVE size versus confinement: number of particles (left) and window size (right).

    `rve_table` is the output of `analysis.ensemble.rve_table`. Circles: point estimate,
    bars: the interval n_low .. n_high (an upper end not reached is drawn to the largest n
    studied and marked with an open triangle). Confinements where the RVE is not reached
    are drawn as open triangles at the largest n studied (the RVE is larger than that).
    """
    t = as_frame(rve_table, "rve_table")
    require_columns(t, ["confinement_Pa", "reached", "rve_n", "rve_n_low", "rve_n_high", "window_mm",
                 "window_low_mm", "window_high_mm", "n_max", "window_max_mm"], "rve_table")
    t = t.sort_values("confinement_Pa")
    num = {c: pd.to_numeric(t[c], errors="coerce").astype(float).to_numpy()
           for c in ("rve_n", "rve_n_low", "rve_n_high", "window_mm", "window_low_mm", "window_high_mm", "n_max",
                     "window_max_mm")}
    reached = t["reached"].astype(str).str.lower().isin(["true", "1"]).to_numpy()
    conf = t["confinement_Pa"].to_numpy(float) / 1e6
    delta = float(t["delta"].iloc[0]) if "delta" in t.columns else None
    fig = new_figure(figsize, _grid_size(1, 2))
    ax_n, ax_w = fig.subplots(1, 2)
    ax_n.plot(conf[reached], num["rve_n"][reached], "o-", color="C0", label="RVE size (point estimate)")
    lo = np.where(np.isnan(num["rve_n_low"]), num["rve_n"], num["rve_n_low"])
    open_hi = reached & np.isnan(num["rve_n_high"])
    hi = np.where(np.isnan(num["rve_n_high"]), num["n_max"], num["rve_n_high"])
    if reached.any():
        _interval_bars(ax_n, conf[reached], lo[reached], hi[reached], "C0")
        ax_n.plot([], [], color="C0", label="interval (bootstrap CIs touch .. lie inside 1 ± δ)")
    if open_hi.any():
        ax_n.plot(conf[open_hi], num["n_max"][open_hi], "^", mfc="none", color="C0",
                  label="interval upper end beyond largest n")
    if (~reached).any():
        ax_n.plot(conf[~reached], num["n_max"][~reached], "^", mfc="none", color="C3", markersize=9,
                  linestyle="none", label="not reached (RVE > largest n studied)")
    ax_n.set_ylabel("RVE size, number of particles n (-)")
    _log_if_decades(ax_n, np.concatenate([num["n_max"], num["rve_n"][reached], lo[reached]]), "y")
    if reached.any() and np.isfinite(num["window_mm"][reached]).any():
        ax_w.plot(conf[reached], num["window_mm"][reached], "s-", color="C2", label="RVE window size")
        wlo = np.where(np.isnan(num["window_low_mm"]), num["window_mm"], num["window_low_mm"])
        whi = np.where(np.isnan(num["window_high_mm"]), num["window_max_mm"], num["window_high_mm"])
        _interval_bars(ax_w, conf[reached], wlo[reached], whi[reached], "C2")
        ax_w.plot([], [], color="C2", label="interval (bootstrap CIs touch .. lie inside 1 ± δ)")
    w_open = open_hi & np.isnan(num["window_high_mm"]) & np.isfinite(num["window_max_mm"])
    if w_open.any():
        ax_w.plot(conf[w_open], num["window_max_mm"][w_open], "^", mfc="none", color="C2", linestyle="none",
                  label="interval upper end beyond largest window")
    w_not = ~reached & np.isfinite(num["window_max_mm"])
    if w_not.any():
        ax_w.plot(conf[w_not], num["window_max_mm"][w_not], "^", mfc="none", color="C3", markersize=9,
                  linestyle="none", label="not reached (RVE > largest window studied)")
    if not (reached.any() and np.isfinite(num["window_mm"][reached]).any()):
        ax_w.plot([], [], color="C2", label="RVE window size: not reached or unknown")
    if {"reference_n_window_mm", "reference_window_n"} <= set(t.columns):
        # the dissertation's RVE (5e6 grains, ~3.3 cm at 5 MPa) read through this study's
        # window-size law: its grain count and its window are not the same RVE for this PSD
        ref_w = pd.to_numeric(t["reference_n_window_mm"], errors="coerce").to_numpy(float)
        ref_n = pd.to_numeric(t["reference_window_n"], errors="coerce").to_numpy(float)
        if np.isfinite(ref_n).any():
            ax_n.plot(conf, ref_n, ":", color="0.4", marker="x",
                      label="grains in the dissertation's RVE window (window-size law)")
        if np.isfinite(ref_w).any():
            ax_w.plot(conf, ref_w, ":", color="0.4", marker="x",
                      label="window of the dissertation's RVE grain count (window-size law)")
    ax_w.set_ylabel("RVE window size (mm)")
    for ax in (ax_n, ax_w):
        ax.set_xlabel("Confinement σ_c (MPa)")
        _log_if_decades(ax, conf)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    ax_n.set_title("Particles in the RVE")
    ax_w.set_title("Window size of the RVE")
    tol = f" (all bound ratios within 1 ± {delta:g})" if delta is not None else ""
    fig.suptitle(f"RVE size versus confinement{tol}")
    return fig


def rve_figure(rve_table: TableLike, path: str | PathLike, figsize=None, dpi: float = DPI) -> Path:
    """Write `plot_rve` to `path` (PNG); returns the path."""
    return save_figure(plot_rve(rve_table, figsize), path, dpi)


# ----------------------------------------------------------------------------- Figs 5.64-5.66


def plot_effective_moduli(table: TableLike, n: int | None = None, moduli: Sequence[str] = ("E", "G", "K"),
                          figsize=None) -> Figure:
    """Ensemble-mean apparent moduli versus confinement, per boundary and modulus kind.

    Uses the ensembles of `n` grains (default: the largest n in the table, the one closest
    to the RVE) and the rows kept by the outlier filter. One panel per modulus; error bars
    are one sample standard deviation of the ensemble (none for a single realization).
    """
    t = as_frame(table)
    moduli = check_moduli(t, moduli)
    t = kept_rows(t)
    n = int(t["n"].max()) if n is None else int(n)
    g = t[t["n"] == n]
    if len(g) == 0:
        raise ValueError(f"table has no kept rows with n = {n}; available n: {sorted(t['n'].unique())}")
    stats = g.groupby(["boundary", "kind", "confinement_Pa"], sort=True)[moduli].agg(["mean", "std"])
    fig = new_figure(figsize, _grid_size(1, len(moduli)))
    axes = fig.subplots(1, len(moduli), squeeze=False)[0]
    series = [(b, k) for k in KINDS for b in (UPPER, LOWER) if (b, k) in stats.index.droplevel(2)]
    colors = {(UPPER, "secant"): "C3", (LOWER, "secant"): "C0", (UPPER, "tangent"): "C1", (LOWER, "tangent"): "C2"}
    conf_all = g["confinement_Pa"].to_numpy(float) / 1e6
    for ax, m in zip(axes, moduli):
        for b, k in series:
            s = stats.loc[(b, k)]
            x = s.index.to_numpy(float) / 1e6
            ax.errorbar(x, s[(m, "mean")] / 1e6, yerr=s[(m, "std")] / 1e6, capsize=3, color=colors[(b, k)],
                        label=f"{b} {k} ({_PAIR[k][0 if b == UPPER else 1]})", **_BOUNDARY_STYLE[b])
        _log_if_decades(ax, conf_all)
        ax.set_xlabel("Confinement σ_c (MPa)")
        ax.set_ylabel(f"{m} (MPa)")
        ax.set_title(f"Effective {_MODULUS_NAME.get(m, m)}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle(f"Ensemble-mean apparent moduli versus confinement, n = {_n_label(n)} (mean ± 1 s.d.)")
    return fig


def effective_moduli_figure(table: TableLike, path: str | PathLike, n: int | None = None,
                            moduli: Sequence[str] = ("E", "G", "K"), figsize=None, dpi: float = DPI) -> Path:
    """Write `plot_effective_moduli` to `path` (PNG); returns the path."""
    return save_figure(plot_effective_moduli(table, n, moduli, figsize), path, dpi)


def plot_histories(histories: dict, panels: Sequence[tuple], xlabel: str = "time step",
                   x: str = "step", figsize=None) -> Figure:
    """Time series of several runs on shared panels.

    histories: label -> DataFrame of one run; panels: (column, y label, log y?, transform or None)
    tuples, one panel each, stacked vertically.
    """
    fig = new_figure(figsize, (7.0, 2.4 * len(panels)))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    colors = sequential_colors(len(histories))
    for (label, table), color in zip(histories.items(), colors):
        for ax, (column, ylabel, logy, transform) in zip(axes, panels):
            y = table[column].to_numpy(dtype=float)
            y = transform(y) if transform else y
            ax.plot(table[x], y, color=color, lw=1.0, label=label)
    for ax, (column, ylabel, logy, _) in zip(axes, panels):
        ax.set_ylabel(ylabel)
        if logy:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel(xlabel)
    return fig


def subc_history_figure(history_paths: Sequence, path: str | PathLike, dpi: float = DPI) -> Path:
    """Contact mean stress, relative volume and unbalanced force during SUBC confinement."""
    histories = {}
    for p in history_paths:
        parts = Path(p).parts
        histories[f"{parts[-3]} {parts[-2]} {Path(p).name.split('.')[0]}"] = pd.read_csv(p)
    panels = [("mean_stress_Pa", "contact mean stress (MPa)", False, lambda y: y / 1e6),
              ("volume_m3", "V / V_start (-)", False, lambda y: y / y[0]),
              ("unbalanced_force_ratio", "unbalanced force ratio (-)", True, None)]
    fig = plot_histories(histories, panels)
    fig.axes[0].set_title("SUBC confinement of box-confined realizations")
    return save_figure(fig, path, dpi)


def _run_label(path) -> tuple[str, str]:
    """(scene, 'n<N> r<R>' or '<P>MPa n<N> r<R>') from a results/<study>/paths/... file name."""
    parts = Path(path).parts
    i = parts.index("paths")
    return parts[i + 1], " ".join(list(parts[i + 2:-1]) + [Path(path).name.split(".")[0]])


def path_curves_figure(history_paths: Sequence, path, x: str, y: str, xlabel: str, ylabel: str, title: str,
                       stage: str | None = None, dpi: float = DPI) -> Path:
    """Curves of several path runs, one panel per scene (e.g. with and without crushing).

    x, y: history columns; x is one of the history's logarithmic strains (dem.paths), plotted
    as the engineering strain 1 - exp(-x) in per cent (1 - V/V0 for ``volumetric_strain``, the
    measure of every other figure), y a stress, plotted in MPa; stage: keep only rows of that
    stage (e.g. 'shear' for the axial part of CTC).
    """
    runs: dict = {}
    for p in history_paths:
        scene, label = _run_label(p)
        runs.setdefault(scene, {})[label] = pd.read_csv(p)
    fig = new_figure(None, (5.5 * len(runs), 4.2))
    axes = fig.subplots(1, len(runs), squeeze=False)[0]
    for ax, (scene, tables) in zip(axes, sorted(runs.items())):
        for (label, t), color in zip(sorted(tables.items()), sequential_colors(len(tables))):
            if stage is not None and "stage" in t:
                t = t[t["stage"] == stage]
            ax.plot(-100.0 * np.expm1(-t[x]), t[y] / 1e6, color=color, lw=1.0, label=label)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title}: {scene}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, path, dpi)
