"""Figures of the HEP stage: single-element curves, objective contours, Pareto front, histograms.

Dissertation ch. 6: isotropic and axial-loading response of the library fit (Figs 6.2-6.8),
objective contours of pairwise bulk sweeps (Figs 6.9-6.13), per-realization histograms of the
bulk constants with Weibull fits (Figs 6.14-6.22), and the NSGA-II Pareto front of the
deviatoric fit over all confinements.

Every figure is drawn with matplotlib's Agg renderer on a ``matplotlib.figure.Figure`` (no
pyplot state), with labelled axes and units.  ``plot_*`` returns the Figure; ``*_figure(s)``
writes PNG files (temporary name, then rename) and returns their paths.  Inputs are the
tables written by :mod:`analysis.calibrate` (DataFrames or CSV paths, SI units); axes show
stresses and moduli in MPa, strains in per cent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from analysis import hep
from analysis.figures import save_figure

__all__ = [
    "save_figure",
    "plot_isotropic",
    "isotropic_figure",
    "plot_ctc",
    "ctc_figures",
    "plot_sweep",
    "sweep_figures",
    "plot_pareto_front",
    "pareto_figure",
    "plot_parameter_histogram",
    "parameter_histograms",
    "plot_ga_history",
    "ga_history_figure",
]

DPI = 150
_DIMENSIONLESS = {"USUBC", "USUB2", "VCURL"}


def _frame(table) -> pd.DataFrame:
    if isinstance(table, pd.DataFrame):
        return table
    return pd.read_csv(Path(table))


def _need(df: pd.DataFrame, cols: Sequence[str], name: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"{name} lacks columns {missing}")


def _figure(figsize=(6.0, 4.5)) -> Figure:
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _display(name: str, values):
    """Values of a Table 6.1 constant in display units and the axis label."""
    v = np.asarray(values, float)
    if name in _DIMENSIONLESS:
        return v, f"{name} (-)"
    if name == "BSUB0":
        return v * 1e11, f"{name} (1/Mbar)"
    return v * 1e-6, f"{name} (MPa)"


# ----------------------------------------------------------------------------- curves


def plot_isotropic(table, title: str = "Isotropic compression") -> Figure:
    """Mean stress [MPa] against volumetric strain [%]; columns ``volumetric_strain`` and
    ``mean_stress_Pa`` (curve), optional ``library_Pa`` and ``fit_Pa`` (HEP responses) and
    ``reference_mean_stress_Pa`` (the state the strain counts from)."""
    df = _frame(table)
    _need(df, ("volumetric_strain", "mean_stress_Pa"), "table")
    fig = _figure()
    ax = fig.add_subplot()
    ev = 100 * df["volumetric_strain"].to_numpy(float)
    ax.plot(ev, 1e-6 * df["mean_stress_Pa"], "k-", lw=1.5, label="curve")
    shown = df[[c for c in ("mean_stress_Pa", "fit_Pa") if c in df.columns]].to_numpy(float)
    top, bottom = float(np.nanmax(shown)), float(np.nanmin(shown))
    clipped = False
    for col, style, lab in (("library_Pa", "C0--", "HEP library fit"), ("fit_Pa", "C3-", "HEP calibrated")):
        if col in df.columns:
            if col == "library_Pa" and np.nanmax(df[col].to_numpy(float)) > 3.0 * top > 0:
                clipped, lab = True, lab + " (leaves the axes)"
            ax.plot(ev, 1e-6 * df[col], style, lw=1.2, label=lab)
    if clipped:  # a library far off the curve would flatten the curve and the fit
        ax.set_ylim(1e-6 * min(0.0, 1.3 * bottom), 1.3e-6 * top)
    ref = float(df["reference_mean_stress_Pa"].iloc[0]) if "reference_mean_stress_Pa" in df.columns else 0.0
    # DEM curves count V0 at the confined state; say so on the axis
    ax.set_xlabel("volumetric strain 1 - V/V0 (%)" if ref == 0.0
                  else f"volumetric strain 1 - V/V0, V0 at p = {ref / 1e6:.3g} MPa (%)")
    ax.set_ylabel("mean stress p (MPa)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def isotropic_figure(table, path, title: str = "Isotropic compression") -> Path:
    """Write :func:`plot_isotropic` to ``path``."""
    return save_figure(plot_isotropic(table, title), path)


def plot_ctc(table, confinement_Pa: float, title: str | None = None) -> Figure:
    """q [MPa] (and volumetric strain when present) against axial strain [%] at one confinement.

    Columns ``confinement_Pa``, ``axial_strain``, ``q_Pa``; optional ``q_fit_Pa`` and
    ``volumetric_strain``.
    """
    df = _frame(table)
    _need(df, ("confinement_Pa", "axial_strain", "q_Pa"), "table")
    g = df[np.isclose(df["confinement_Pa"], confinement_Pa)]
    if g.empty:
        raise ValueError(f"confinement_Pa {confinement_Pa} not in the table")
    has_ev = "volumetric_strain" in g.columns
    fig = _figure((6.0, 6.5) if has_ev else (6.0, 4.5))
    ax = fig.add_subplot(211 if has_ev else 111)
    ea = 100 * g["axial_strain"].to_numpy(float)
    ax.plot(ea, 1e-6 * g["q_Pa"], "k-", lw=1.5, label="curve")
    if "q_fit_Pa" in g.columns:
        ax.plot(ea, 1e-6 * g["q_fit_Pa"], "C3--", lw=1.2, label="HEP fit")
    ax.set_xlabel("axial strain 1 - L/L_conf (%)")
    ax.set_ylabel("stress difference q (MPa)")
    ax.set_title(title or f"Axial loading at {confinement_Pa / 1e6:g} MPa confinement")
    ax.grid(alpha=0.3)
    ax.legend()
    if has_ev:
        ax2 = fig.add_subplot(212)
        ax2.plot(ea, 100 * g["volumetric_strain"], "k-", lw=1.2)
        ax2.set_xlabel("axial strain 1 - L/L_conf (%)")
        ax2.set_ylabel("volumetric strain 1 - V/V_conf (%)")
        ax2.grid(alpha=0.3)
    fig.subplots_adjust(hspace=0.35)
    return fig


def ctc_figures(table, out_dir, prefix: str = "ctc") -> list[Path]:
    """One figure per confinement (Figs 6.3-6.8): ``<prefix>_<confinement MPa>MPa.png``."""
    df = _frame(table)
    _need(df, ("confinement_Pa",), "table")
    out = []
    for c in sorted(df["confinement_Pa"].unique()):
        out.append(save_figure(plot_ctc(df, float(c)), Path(out_dir) / f"{prefix}_{c / 1e6:g}MPa.png"))
    return out


# ----------------------------------------------------------------------------- calibration


def plot_sweep(sweeps, x_name: str, y_name: str, optima=None) -> Figure:
    """Filled contours of log10(loss) over a pairwise sweep (Figs 6.9-6.13), pair optimum marked.

    ``sweeps``: columns x_name, y_name, x, y, loss (SI); ``optima`` the same with one row per pair.
    """
    df = _frame(sweeps)
    _need(df, ("x_name", "y_name", "x", "y", "loss"), "sweeps")
    g = df[(df["x_name"] == x_name) & (df["y_name"] == y_name)]
    if g.empty:
        raise ValueError(f"no sweep for the pair ({x_name}, {y_name})")
    xs = np.unique(g["x"].to_numpy(float))
    ys = np.unique(g["y"].to_numpy(float))
    Z = g.pivot_table(index="y", columns="x", values="loss").reindex(index=ys, columns=xs).to_numpy(float)
    Zl = np.log10(np.maximum(Z, 1e-16))
    X, xl = _display(x_name, xs)
    Y, yl = _display(y_name, ys)
    fig = _figure()
    ax = fig.add_subplot()
    if np.ptp(Zl) > 0:
        cs = ax.contourf(X, Y, Zl, levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax, label="log10 relative L2 error (-)")
    else:
        ax.text(0.5, 0.5, f"flat objective: {Z.flat[0]:.3g}", transform=ax.transAxes, ha="center")
    if optima is not None:
        o = _frame(optima)
        o = o[(o["x_name"] == x_name) & (o["y_name"] == y_name)]
        if not o.empty:
            ox, _ = _display(x_name, o["x"].to_numpy(float))
            oy, _ = _display(y_name, o["y"].to_numpy(float))
            ax.plot(ox, oy, "r*", ms=12, label="SOGA optimum")
            ax.legend()
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(f"Objective contours: {x_name} vs {y_name}")
    return fig


def sweep_figures(sweeps, out_dir, optima=None) -> list[Path]:
    """One contour figure per swept pair: ``sweep_<X>_<Y>.png``."""
    df = _frame(sweeps)
    out = []
    for (a, b), _ in df.groupby(["x_name", "y_name"], sort=False):
        out.append(save_figure(plot_sweep(df, a, b, optima), Path(out_dir) / f"sweep_{a}_{b}.png"))
    return out


def plot_pareto_front(front) -> Figure:
    """NSGA-II front: objectives of the lowest and highest confinement (left) and all objectives
    as parallel coordinates (right); the compromise choice is highlighted."""
    df = _frame(front)
    fcols = [c for c in df.columns if c.startswith("f_")]
    if len(fcols) < 2:
        raise ValueError("front needs at least two objective columns f_<confinement_Pa>")
    F = df[fcols].to_numpy(float)
    comp = df["is_compromise"].to_numpy(bool) if "is_compromise" in df.columns else np.zeros(len(df), bool)
    confs = [float(c[2:]) / 1e6 for c in fcols]
    fig = _figure((11.0, 4.5))
    ax = fig.add_subplot(121)
    ax.scatter(F[:, 0], F[:, -1], c="C0", s=18, label="front")
    if comp.any():
        ax.scatter(F[comp, 0], F[comp, -1], c="C3", marker="*", s=160, label="compromise")
    ax.set_xlabel(f"relative L2 error of q at {confs[0]:g} MPa (-)")
    ax.set_ylabel(f"relative L2 error of q at {confs[-1]:g} MPa (-)")
    ax.set_title("Pareto front (extreme confinements)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax2 = fig.add_subplot(122)
    xs = np.arange(len(fcols))
    for i in range(len(F)):
        ax2.plot(xs, F[i], color="C3" if comp[i] else "0.6", lw=2.0 if comp[i] else 0.8, zorder=3 if comp[i] else 1)
    ax2.set_xticks(xs)
    ax2.set_xticklabels([f"{c:g}" for c in confs])
    ax2.set_xlabel("confinement (MPa)")
    ax2.set_ylabel("relative L2 error of q (-)")
    ax2.set_title("All objectives (compromise in red)")
    ax2.grid(alpha=0.3)
    return fig


def pareto_figure(front, path) -> Path:
    """Write :func:`plot_pareto_front` to ``path``."""
    return save_figure(plot_pareto_front(front), path)


def _param_column(df: pd.DataFrame, name: str) -> str:
    for c in (name, f"{name}_Pa", f"{name}_1perPa"):
        if c in df.columns:
            return c
    raise ValueError(f"table has no column for {name}")


def plot_parameter_histogram(table, name: str, bins: int | str = "auto") -> Figure:
    """Histogram (density) of one constant over realizations, with its Weibull fit when the
    values are positive and not all equal (Figs 6.14-6.22)."""
    df = _frame(table)
    x_si = df[_param_column(df, name)].to_numpy(float)
    x, label = _display(name, x_si)
    fig = _figure()
    ax = fig.add_subplot()
    ax.hist(x, bins=bins, density=True, color="C0", alpha=0.6, edgecolor="k", label=f"{x.size} realizations")
    note = ""
    if x.size >= 3 and np.all(x > 0) and np.ptp(x) > 0:
        from analysis.stats import weibull_fit

        w = weibull_fit(x)
        grid = np.linspace(0.0, x.max() * 1.2, 300)
        k, lam = w.shape, w.scale
        pdf = (k / lam) * (grid / lam) ** (k - 1) * np.exp(-(grid / lam) ** k)
        ax.plot(grid, pdf, "C3-", lw=1.5, label=f"Weibull k = {k:.3g}, lambda = {lam:.3g}")
    else:
        note = " (no Weibull fit: values not all positive or all equal)"
    unit = label[label.rindex("(") + 1:-1]
    ax.set_xlabel(label)
    ax.set_ylabel(f"probability density (1/{unit})" if unit != "-" else "probability density (-)")
    ax.set_title(f"{name} optimized to each realization{note}")
    ax.legend()
    return fig


def parameter_histograms(table, out_dir, names: Sequence[str] | None = None) -> list[Path]:
    """One histogram per constant: ``hist_<NAME>.png`` (default all bulk constants present)."""
    df = _frame(table)
    names = names or [n for n in hep.BULK_NAMES if any(c in df.columns for c in (n, f"{n}_Pa"))]
    return [save_figure(plot_parameter_histogram(df, n), Path(out_dir) / f"hist_{n}.png") for n in names]


def plot_ga_history(history) -> Figure:
    """Best and mean loss per generation of a SOGA run (log scale)."""
    df = _frame(history)
    _need(df, ("generation", "best_loss"), "history")
    fig = _figure()
    ax = fig.add_subplot()
    ax.semilogy(df["generation"], np.maximum(df["best_loss"], 1e-16), "C3-", label="best")
    if "mean_loss" in df.columns:
        ax.semilogy(df["generation"], np.maximum(df["mean_loss"], 1e-16), "C0--", label="population mean")
    ax.set_xlabel("generation (-)")
    ax.set_ylabel("relative L2 error (-)")
    ax.set_title("SOGA convergence")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return fig


def ga_history_figure(history, path) -> Path:
    """Write :func:`plot_ga_history` to ``path``."""
    return save_figure(plot_ga_history(history), path)
