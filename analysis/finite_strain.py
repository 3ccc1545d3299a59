"""The finite-strain stage's ensemble tables and figures (rule entry points).

Ensemble curves (mean and spread on a common strain grid, :mod:`analysis.curves`) of the
isotropic and CTC paths, one pair of tables (mean, per realization) per scene and size, and
per confinement for CTC, in the curve format :mod:`analysis.calibrate` reads; and the energy
books of one audited run per path.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import curves, energy
from analysis.figures import new_figure, save_figure


def _percent(table: pd.DataFrame, column: str) -> pd.DataFrame:
    """A copy of ``table`` with the strain ``column`` in per cent (figures show strains in %)."""
    return table.assign(**{column: 100.0 * table[column]})


def isotropic_curve_tables(history_paths, mean_path, per_path, figure_path, title: str) -> pd.DataFrame:
    """Ensemble isotropic loading curve of one scene and size; returns the mean table."""
    mean, per = curves.isotropic_ensemble([pd.read_csv(p) for p in history_paths])
    curves.write_ensemble_tables(mean, per, mean_path, per_path)
    fig = curves.plot_ensemble_curve(_percent(mean, "volumetric_strain"), "volumetric_strain", "mean_stress_Pa",
                                     per_realization=_percent(per, "volumetric_strain"), scale=1e-6,
                                     xlabel="volumetric strain 1 - V/V0 (%)", ylabel="mean stress (MPa)")
    fig.axes[0].set_title(title)
    save_figure(fig, figure_path)
    return mean


def ctc_curve_tables(history_paths_by_confinement: dict, mean_path, per_path, figure_path, title: str) -> pd.DataFrame:
    """Ensemble CTC curves of one scene and size, all confinements in one table pair."""
    means, pers = [], []
    fig = new_figure(None, (6.0, 4.5))
    ax = fig.add_subplot(111)
    for sigma_c, paths in sorted(history_paths_by_confinement.items()):
        mean, per = curves.ctc_ensemble([pd.read_csv(p) for p in paths], sigma_c)
        means.append(mean)
        pers.append(per)
        curves.plot_ensemble_curve(_percent(mean, "axial_strain"), "axial_strain", "q_Pa", ax=ax, scale=1e-6,
                                   label=f"{sigma_c / 1e6:g} MPa", xlabel="axial strain 1 - L/L_conf (%)",
                                   ylabel="q (MPa)")
    ax.set_title(title)
    ax.legend()
    curves.write_ensemble_tables(pd.concat(means, ignore_index=True), pd.concat(pers, ignore_index=True),
                                 mean_path, per_path)
    save_figure(fig, figure_path)
    return pd.concat(means, ignore_index=True)


def energy_outputs(isotropic_history, ctc_history, out_dir, crushing_history=None) -> list[Path]:
    """Energy books and recovered energy of one audited isotropic and one CTC run, and of one
    audited isotropic run with crushing when given (``out_dir/isotropic_crushing``)."""
    out = Path(out_dir)
    paths = energy.energy_figures(pd.read_csv(isotropic_history), out / "isotropic")
    paths += energy.energy_figures(pd.read_csv(ctc_history), out / "ctc", strain="shear_axial_strain")
    if crushing_history is not None:
        paths += energy.energy_figures(pd.read_csv(crushing_history), out / "isotropic_crushing")
    return paths


#: columns of the double-porosity table, one row per variant and stage end
INTERNAL_POROSITY_COLUMNS = ("stage", "mean_stress_Pa", "volumetric_strain", "porosity", "total_porosity",
                             "crushed_mass_fraction", "n_broken", "n_grains", "mass_closure", "work_J",
                             "dissipated_crushing_J")


def internal_porosity_table(histories: dict) -> pd.DataFrame:
    """The stage ends (equilibrium at each level) of each double-porosity variant.

    histories: {internal porosity phi_int: isotropic crushing history (dem.paths)}.  One row per
    variant and stage end, ``internal_porosity`` first, then :data:`INTERNAL_POROSITY_COLUMNS`
    (those the history holds): mean stress (Pa), volumetric strain ln(V0/V) (the history's
    logarithmic measure), inter-granular ``porosity`` and ``total_porosity`` (with the
    intra-granular pores), crushed mass fraction,
    broken grains, grains, mass closure and, where audited, the work and crushing books (J).
    """
    rows = []
    for phi in sorted(histories):
        h = histories[phi]
        for col in ("stage", "mean_stress_Pa", "volumetric_strain", "total_porosity"):
            if col not in h:
                raise ValueError(f"internal porosity {phi:g}: history lacks column '{col}' (an isotropic crushing path)")
        ends = h[h["stage_end"].fillna(False).astype(bool)] if "stage_end" in h else h.iloc[[-1]]
        cols = [c for c in INTERNAL_POROSITY_COLUMNS if c in h]
        rows.append(ends[cols].assign(internal_porosity=float(phi))[["internal_porosity", *cols]])
    return pd.concat(rows, ignore_index=True)


def plot_internal_porosity(histories: dict):
    """Mean stress (MPa) and total porosity against volumetric strain of each double-porosity
    variant ({phi_int: history}, Figs 5.37-5.38); returns the figure."""
    fig = new_figure(None, (9.0, 3.8))
    left, right = fig.subplots(1, 2)
    for phi in sorted(histories):
        h = histories[phi]
        label = f"internal porosity {phi:g}"
        strain = -100.0 * np.expm1(-h["volumetric_strain"])  # the history's ln(V0/V) as 1 - V/V0, %
        left.plot(strain, h["mean_stress_Pa"] / 1e6, lw=1.2, label=label)
        right.plot(strain, h["total_porosity"], lw=1.2, label=label)
    left.set_xlabel("volumetric strain 1 - V/V0 (%)")
    left.set_ylabel("mean stress (MPa)")
    right.set_xlabel("volumetric strain 1 - V/V0 (%)")
    right.set_ylabel("total porosity (inter- + intra-granular)")
    for ax in (left, right):
        ax.grid(alpha=0.3)
    left.legend(fontsize="small")
    fig.suptitle("Isotropic crush-up: double-porosity variants")
    return fig


def internal_porosity_outputs(values, history_paths, table_path, figure_path) -> pd.DataFrame:
    """Rule entry point: the variants' table (CSV) and figure (PNG); values and history_paths
    are parallel lists.  Returns the table."""
    from dem.tables import write_table

    values, history_paths = list(values), list(history_paths)
    if len(values) != len(history_paths) or not values:
        raise ValueError(f"internal_porosity_outputs: {len(values)} values for {len(history_paths)} histories")
    histories = {float(v): pd.read_csv(p) for v, p in zip(values, history_paths)}
    table = internal_porosity_table(histories)
    write_table(table_path, table)
    save_figure(plot_internal_porosity(histories), figure_path)
    return table
