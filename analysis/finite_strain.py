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


# ------------------------------------------------------------------ crushing: the volume split
# Fragments cut at d_min fill only part of their parent (dem.fragmentation, Apollonian packing),
# and grains at the comminution limit leave the DEM as dust: the DEM's solid volume falls as
# grains crush, and so part of the cell's measured ln(V0/V) is solid that left the model, not
# pores that closed.  The split below books that part as intra-granular pore space (the
# dissertation's double porosity, ch. 5 Figs 5.37-5.38), beside the pores released by the
# scene's crushing.internal_porosity.

#: columns :func:`crushing_volume_split` adds to a history (strains ln-based, dimensionless)
VOLUME_SPLIT_COLUMNS = ("volume_start_m3", "replacement_loss_m3", "released_pore_volume_m3",
                        "pore_compaction_strain", "replacement_loss_strain", "released_pore_strain",
                        "inter_granular_porosity", "intra_granular_porosity")


def crushing_volume_split(history: pd.DataFrame) -> pd.DataFrame:
    """Split the measured volumetric strain ln(V0/V) of a crushing path into pore compaction,
    replacement loss and released intra-granular pores, at every history row.

    history: a crushing path history (:mod:`dem.paths`, N rows) with ``volume_m3`` (cell V,
    m^3), ``volumetric_strain`` (ln(V0/V), V0 the confined cell of the restart),
    ``porosity`` (1 - sphere volume / V) and ``solid_volume_m3`` (V_s: sphere volumes times one
    minus each grain's internal porosity).  Volumes at row k against the first row (0):

    * L = V_s(0) - V_s: the **replacement loss**, solid of the broken grains that their
      fragments do not carry (unfilled Apollonian interstices, dust);
    * R = V_i(0) - V_i, V_i = sphere volume - V_s: the intra-granular pores of intact grains
      that fracture released (scene ``crushing.internal_porosity``; 0 without);
    * V_hat = V + L + R: the cell had every grain kept its sphere volume, so
      V_hat - (sphere volume at 0) = V - sphere volume: the pore space between the spheres.

    ln(V0/V) = ln(V0/V_hat) + ln((V + L + R)/(V + L)) + ln((V + L)/V):
    ``pore_compaction_strain`` (the pores between the spheres closing at constant solid),
    ``released_pore_strain`` and ``replacement_loss_strain``; the three sum to the history's
    ``volumetric_strain`` to round-off.  Porosities: the unfilled part of the broken grains is
    booked as intra-granular pore space, so
    ``intra_granular_porosity`` = (V_i + L) / V and ``inter_granular_porosity`` =
    ``porosity`` - L / V; they sum to the history's ``total_porosity`` = 1 - V_s / V.

    Returns a copy of ``history`` with :data:`VOLUME_SPLIT_COLUMNS` added (volumes m^3).
    """
    need = ("volume_m3", "volumetric_strain", "porosity", "solid_volume_m3")
    missing = [c for c in need if c not in history]
    if missing:
        raise ValueError(f"history lacks column(s) {missing} (the volume split needs a crushing path history)")
    if history.empty:
        raise ValueError("history is empty")
    volume = history["volume_m3"].to_numpy(float)
    sphere = (1.0 - history["porosity"].to_numpy(float)) * volume
    solid = history["solid_volume_m3"].to_numpy(float)
    intra_intact = sphere - solid
    loss = solid[0] - solid
    released = intra_intact[0] - intra_intact
    # V0 of the history's own strain measure (the restart's cell), so the parts sum to it
    v0 = float(volume[0] * np.exp(history["volumetric_strain"].iloc[0]))
    v_hat = volume + loss + released
    return history.assign(
        volume_start_m3=v0, replacement_loss_m3=loss, released_pore_volume_m3=released,
        pore_compaction_strain=np.log(v0 / v_hat),
        released_pore_strain=np.log(v_hat / (volume + loss)),
        replacement_loss_strain=np.log1p(loss / volume),
        inter_granular_porosity=history["porosity"].to_numpy(float) - loss / volume,
        intra_granular_porosity=(intra_intact + loss) / volume)


#: columns of the volume-split table, beside scene, n and realization
VOLUME_SPLIT_TABLE_COLUMNS = ("stage", "step", "mean_stress_Pa", "volumetric_strain", *VOLUME_SPLIT_COLUMNS,
                              "porosity", "total_porosity", "crushed_mass_fraction", "dust_mass_kg",
                              "unresolved_mass_kg", "solid_volume_m3", "stage_end")


def volume_split_table(histories: dict) -> pd.DataFrame:
    """Every row of every crushing history with its volume split (:func:`crushing_volume_split`).

    histories: {(n, realization): history}.  Returns one row per history row: ``n``,
    ``realization``, then :data:`VOLUME_SPLIT_TABLE_COLUMNS` (those the history holds)."""
    frames = []
    for (n, r), h in sorted(histories.items()):
        try:
            s = crushing_volume_split(h)
        except ValueError as err:
            raise ValueError(f"n{n} r{r}: {err}") from None
        cols = [c for c in VOLUME_SPLIT_TABLE_COLUMNS if c in s]
        frames.append(s[cols].assign(n=int(n), realization=int(r))[["n", "realization", *cols]])
    if not frames:
        raise ValueError("volume_split_table: no histories")
    return pd.concat(frames, ignore_index=True)


def plot_volume_split(table: pd.DataFrame):
    """Left: ln(V0/V) and its parts (pore compaction, replacement loss, released pores) against
    mean stress (MPa, log), ensemble mean over realizations at the stage ends with one standard
    deviation as error bars, one line style per size.  Right: total, inter- and intra-granular
    porosity at the same points.  ``table``: :func:`volume_split_table`.  Returns the figure."""
    ends = table[table["stage_end"].fillna(False).astype(bool)] if "stage_end" in table else table
    ends = ends[ends["stage"].astype(str).str.startswith("load")]
    if ends.empty:
        raise ValueError("volume-split table has no loading stage ends")
    fig = new_figure(None, (10.0, 4.0))
    left, right = fig.subplots(1, 2)
    parts = (("volumetric_strain", "ln V0/V (measured)", "k"), ("pore_compaction_strain", "pore compaction", "C0"),
             ("replacement_loss_strain", "replacement loss", "C3"),
             ("released_pore_strain", "released intra-granular pores", "C2"))
    porosities = (("total_porosity", "total", "k"), ("inter_granular_porosity", "inter-granular", "C0"),
                  ("intra_granular_porosity", "intra-granular (unfilled + intact pores)", "C3"))
    for k, (n, g) in enumerate(ends.groupby("n", sort=True)):
        style = ("-", "--", ":", "-.")[k % 4]
        stats = g.groupby("stage", sort=False).agg(["mean", "std"])
        p = stats[("mean_stress_Pa", "mean")] / 1e6
        for ax, series in ((left, parts), (right, porosities)):
            for col, label, color in series:
                if col not in stats:
                    continue
                ax.errorbar(p, stats[(col, "mean")], yerr=stats[(col, "std")].fillna(0.0), color=color,
                            linestyle=style, marker="o", capsize=3, label=f"{label}, n = {n}")
    left.set_ylabel("volumetric strain (-)")
    left.set_title("ln V0/V = pore compaction + replacement loss + released pores", fontsize="medium")
    right.set_ylabel("porosity (-)")
    right.set_title("Double porosity: total = inter- + intra-granular", fontsize="medium")
    for ax in (left, right):
        ax.set_xscale("log")
        ax.set_xlabel("mean stress (MPa)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="x-small")
    return fig


def volume_split_outputs(runs, history_paths, table_path, figure_path) -> pd.DataFrame:
    """Rule entry point: runs [(n, realization)] and their crushing history paths (parallel
    lists) -> the volume-split table (CSV) and figure (PNG).  Returns the table."""
    from dem.tables import write_table

    runs, history_paths = list(runs), list(history_paths)
    if len(runs) != len(history_paths):
        raise ValueError(f"volume_split_outputs: {len(runs)} runs for {len(history_paths)} histories")
    table = volume_split_table({(int(n), int(r)): pd.read_csv(p) for (n, r), p in zip(runs, history_paths)})
    write_table(table_path, table)
    save_figure(plot_volume_split(table), figure_path)
    return table
