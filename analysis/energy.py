"""Energy books of a granular cell (dissertation ch. 5, "Ensemble Thermomechanical Statistics"):
boundary work, stored elastic energy of the contacts, kinetic energy, and dissipation by
Cundall damping, by the viscous (restitution) contact damping, by the tangential contact
(friction plus tangential damping) and, with grain crushing, by the replacement of broken
grains (``dissipated_crushing_J``: the elastic and kinetic energy the broken grains held minus
what their fragments carry once inserted).

Sign conventions (the project's, :mod:`dem.measure`): stresses and strains are tension
positive, so the work done *on* the cell by its boundary is
``W = integral of V sum_i sigma_i d(ln L_i)`` (positive when a compressed cell, sigma_i < 0,
is shortened).
Every dissipation is positive when energy leaves the mechanical books.

The books close when ``W = dU_normal + dU_tangential + dK + D_cundall + D_viscous_normal +
D_tangential + D_crushing`` (changes from the start of the books).  Which quantity measures what is stated
at each function; :mod:`dem.paths` (``PeriodicPath(..., energy_every=...)``) samples the rates
and integrates them.  The book columns, rates and closure live in :mod:`dem.energy_books` and the
contact law's energies in :mod:`dem.contact` (the simulation needs them); this module adds the
boundary work of a history, the energy recovered on unloading, and the figures.

Pure numpy: per-contact arrays have shape (M,) or (M,3) (M contacts), per-grain arrays (N,) or
(N,3); SI units (m, N, J, W).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

# the books, rates and closure the simulation samples, and the contact law's energies: their
# home is the simulation library; their names are available here too for post-processing
from dem.contact import (effective_radius, hertz_effective_modulus, hertz_force,  # noqa: F401
                         hertz_normal_energy, mindlin_effective_shear_modulus, mindlin_tangential_stiffness,
                         restitution_damping_coefficient, tangential_elastic_energy)
from dem.energy_books import (BOOK_COLUMNS, CRUSHING_COLUMN, SPLIT_TANGENTIAL, book_columns,  # noqa: F401
                              closure, contact_powers, contact_relative_velocity, cundall_power)


# ------------------------------------------------------------------ books

def boundary_work(history: pd.DataFrame) -> np.ndarray:
    """Boundary work (J, cumulative, one value per history row, 0 at the first) from the
    cell's records: sum over record intervals of V sigma_i d ln L_i for the normal
    components (the cell is loaded along its axes, so shear components do no work).

    Uses ``stress_xx_Pa``.. (tension positive), ``log_strain_x``.. and ``volume_m3``.  The
    stress of a row is the average over the steps since the previous row (dem.paths), so each
    interval uses that average stress times the interval's strain increment and the mean of
    the end volumes (trapezoidal in V; exact for a stress constant over the interval).
    """
    need = [f"stress_{a}{a}_Pa" for a in "xyz"] + [f"log_strain_{a}" for a in "xyz"] + ["volume_m3"]
    missing = [c for c in need if c not in history]
    if missing:
        raise ValueError(f"history lacks column(s) {missing}")
    sigma = history[[f"stress_{a}{a}_Pa" for a in "xyz"]].to_numpy(float)
    strain = history[[f"log_strain_{a}" for a in "xyz"]].to_numpy(float)
    vol = history["volume_m3"].to_numpy(float)
    d = np.diff(strain, axis=0)
    dw = 0.5 * (vol[1:] + vol[:-1]) * np.sum(sigma[1:] * d, axis=1)
    return np.concatenate([[0.0], np.cumsum(dw)])


def recovered_energy(history: pd.DataFrame, stage_prefix: str = "unload") -> pd.DataFrame:
    """Energy recovered on every unloading stage: one row per stage named ``<prefix>...``
    with the work given back by the cell (``recovered_work_J`` = -change of work over the
    stage, J), the drop of stored elastic energy (J) and their ratio to the stored energy at
    the start of the stage (``recovered_fraction``)."""
    need = ("stage", "work_J", "stored_normal_J", "stored_tangential_J")
    missing = [c for c in need if c not in history]
    if missing:
        raise ValueError(f"history lacks column(s) {missing}")
    rows = []
    stages = history["stage"].astype(str)
    for name in dict.fromkeys(stages[stages.str.startswith(stage_prefix)]):
        pos = np.flatnonzero(stages.to_numpy() == name)
        before = pos[0] - 1 if pos[0] > 0 else pos[0]
        first, last = history.iloc[before], history.iloc[pos[-1]]
        stored0 = first["stored_normal_J"] + first["stored_tangential_J"]
        stored1 = last["stored_normal_J"] + last["stored_tangential_J"]
        recovered = -(last["work_J"] - first["work_J"])
        rows.append({"stage": name, "recovered_work_J": float(recovered), "stored_start_J": float(stored0),
                     "stored_drop_J": float(stored0 - stored1),
                     "recovered_fraction": float(recovered / stored0) if stored0 > 0 else float("nan")})
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ figures

_LABELS = {"work_J": "boundary work W", "stored_normal_J": "stored, Hertz normal",
           "stored_tangential_J": "stored, tangential", "kinetic_J": "kinetic",
           "dissipated_cundall_J": "dissipated, Cundall damping",
           "dissipated_viscous_normal_J": "dissipated, normal viscous",
           "dissipated_tangential_J": "dissipated, tangential (friction + damping)",
           CRUSHING_COLUMN: "dissipated, crushing (replaced grains)"}


def plot_energy_books(history: pd.DataFrame, strain: str = "volumetric_strain", ax=None, scale: float = 1.0):
    """Every book term (:func:`book_columns`, changes from the first row) and their sum against
    ``strain`` (a history column, e.g. ``volumetric_strain`` or ``shear_axial_strain``); ``scale`` multiplies
    the energies (e.g. 1e6 for uJ).  Returns the figure."""
    if strain not in history:
        raise ValueError(f"history lacks the strain column '{strain}'")
    from analysis.figures import axes_or_new

    ax = axes_or_new(ax, (5.0, 3.6))
    x = history[strain].to_numpy(float)
    total = np.zeros(len(history))
    for c in book_columns(history):
        if c not in history:
            raise ValueError(f"history lacks column '{c}'")
        y = (history[c] - history[c].iloc[0]).to_numpy(float)
        if c != "work_J":
            total += y
        ax.plot(x, y * scale, lw=2.2 if c == "work_J" else 1.2, label=_LABELS[c])
    ax.plot(x, total * scale, "k--", lw=1.0, label="stored + kinetic + dissipated")
    ax.set_xlabel(strain)
    ax.set_ylabel("energy (J)" if scale == 1.0 else f"energy (x{scale:g} J)")
    ax.legend(fontsize="x-small")
    return ax.figure


def plot_recovered_energy(history: pd.DataFrame, strain: str = "volumetric_strain", ax=None, scale: float = 1.0):
    """Work against strain with the unloading stages highlighted and the stored elastic energy
    (normal + tangential) beside it: the recovered energy of an unload is the drop of the
    work curve over the stage (:func:`recovered_energy` tabulates it).  Returns the figure."""
    for c in (strain, "stage", "work_J", "stored_normal_J", "stored_tangential_J"):
        if c not in history:
            raise ValueError(f"history lacks column '{c}'")
    from analysis.figures import axes_or_new

    ax = axes_or_new(ax, (5.0, 3.6))
    x = history[strain].to_numpy(float)
    work = (history["work_J"] - history["work_J"].iloc[0]).to_numpy(float) * scale
    stored = (history["stored_normal_J"] + history["stored_tangential_J"]).to_numpy(float) * scale
    ax.plot(x, work, color="C0", lw=1.2, label="boundary work W")
    ax.plot(x, stored, color="C1", lw=1.2, label="stored elastic energy")
    unload = history["stage"].astype(str).str.startswith("unload").to_numpy()
    ax.plot(np.where(unload, x, np.nan), np.where(unload, work, np.nan), color="C3", lw=2.4,
            label="unloading (recovered)")
    ax.set_xlabel(strain)
    ax.set_ylabel("energy (J)" if scale == 1.0 else f"energy (x{scale:g} J)")
    ax.legend(fontsize="x-small")
    return ax.figure


def energy_figures(history: pd.DataFrame, out_dir, strain: str = "volumetric_strain", dpi: float = 150) -> list:
    """Write the books figure and the recovered-energy figure of one history as PNG files
    (``energy_books.png``, ``energy_recovered.png``) in ``out_dir``; returns the paths."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from analysis.figures import save_figure

    return [save_figure(fig, out / name, dpi) for name, fig in
            (("energy_books.png", plot_energy_books(history, strain)),
             ("energy_recovered.png", plot_recovered_energy(history, strain)))]


# ------------------------------------------------------------------ ensembles of audited runs

#: fractions of the shortest run's final axial strain at which CTC books are compared
CTC_STRAIN_FRACTIONS = (0.25, 0.5, 0.75, 1.0)


def audit_points(history: pd.DataFrame) -> pd.DataFrame:
    """The rows of one audited history at which an ensemble's books are compared.

    Isotropic paths: every stage end (equilibrium at each load, unload and reload level), named
    by its stage.  CTC paths (a ``shear`` stage): the end of the isotropic stage (``isotropic``)
    and the shear rows nearest :data:`CTC_STRAIN_FRACTIONS` of the run's final
    ``shear_axial_strain`` (``shear_25`` ...); :func:`ensemble_energy_table` matches realizations
    by these names.  Returns the rows with a ``point`` column and ``row`` (position in the history).
    """
    for c in ("stage", *BOOK_COLUMNS):
        if c not in history:
            raise ValueError(f"history lacks column '{c}' (an audited path: energy_every set)")
    stages = history["stage"].astype(str).to_numpy()
    ends = history["stage_end"].fillna(False).astype(bool).to_numpy() if "stage_end" in history else \
        np.r_[stages[1:] != stages[:-1], True]
    shear = np.flatnonzero(stages == "shear")
    picks = []
    for k in np.flatnonzero(ends):
        if stages[k] != "shear":
            picks.append((int(k), stages[k]))
    if shear.size:
        strain = history["shear_axial_strain"].to_numpy(float)[shear]
        for f in CTC_STRAIN_FRACTIONS:
            k = int(shear[np.argmin(np.abs(strain - f * strain[-1]))])
            picks.append((k, f"shear_{round(100 * f)}"))
    rows = history.iloc[[k for k, _ in picks]].copy()
    return rows.assign(point=[p for _, p in picks], row=[k for k, _ in picks])


def ensemble_energy_table(histories: dict) -> pd.DataFrame:
    """Mean and spread of every energy book over the realizations of audited ensembles.

    histories: {(scene, confinement_Pa or None, n, realization): audited history}.  At each
    :func:`audit_points` point of each history the books are taken as changes from the first
    row (J), with the closure of the rows up to there (:func:`closure`: ``residual_J``,
    ``relative_residual``).  Returns one row per scene x confinement x n x point, in path order:
    ``scene``, ``confinement_Pa`` (NaN for isotropic paths), ``n``, ``point``, ``realizations``
    (how many have that point), and for q in ``mean_stress_Pa``, ``shear_axial_strain`` (CTC),
    the books (:func:`book_columns`), ``residual_J`` and ``relative_residual``: ``q_mean`` and
    ``q_std`` (sample standard deviation over realizations, ddof=1; NaN for one realization).
    """
    if not histories:
        raise ValueError("ensemble_energy_table: no histories")
    rows = []
    for (scene, conf, n, r), h in sorted(histories.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0.0, kv[0][2],
                                                                             kv[0][3])):
        try:
            points = audit_points(h)
        except ValueError as err:
            raise ValueError(f"{scene} n{n} r{r}" + (f" at {conf:g} Pa" if conf else "") + f": {err}") from None
        columns = book_columns(h)
        for order, (_, p) in enumerate(points.iterrows()):
            c = closure(h.iloc[:int(p["row"]) + 1])
            row = {"scene": scene, "confinement_Pa": np.nan if conf is None else float(conf), "n": int(n),
                   "realization": int(r), "point": p["point"], "order": order,
                   "mean_stress_Pa": float(p["mean_stress_Pa"]),
                   "shear_axial_strain": float(p.get("shear_axial_strain", np.nan)),
                   "residual_J": c["residual_J"], "relative_residual": c["relative_residual"]}
            row.update({b: float(p[b] - h[b].iloc[0]) for b in columns})
            rows.append(row)
    per = pd.DataFrame(rows)
    keys = ["scene", "confinement_Pa", "n", "point"]
    quantities = ["mean_stress_Pa", "shear_axial_strain", *[b for b in (*BOOK_COLUMNS, CRUSHING_COLUMN) if b in per],
                  "residual_J", "relative_residual"]
    g = per.groupby(keys, sort=False, dropna=False)
    out = g.agg(order=("order", "min"), realizations=("realization", "nunique")).reset_index()
    stats = g[quantities].agg(["mean", "std"])
    stats.columns = [f"{q}_{s}" for q, s in stats.columns]
    out = out.merge(stats.reset_index(), on=keys, how="left")
    return out.sort_values(["scene", "confinement_Pa", "n", "order"], na_position="first").drop(columns="order") \
        .reset_index(drop=True)


def plot_ensemble_energy(table: pd.DataFrame, scale: float = 1e3):
    """Ensemble-mean books with one standard deviation over realizations as error bars, one
    panel per scene x confinement x n of ``table`` (:func:`ensemble_energy_table`), against the
    comparison points in path order; ``scale`` multiplies the energies (default mJ).  The
    stored + kinetic + dissipated sum is the dashed black line.  Returns the figure."""
    from analysis.figures import new_figure

    groups = list(table.groupby(["scene", "confinement_Pa", "n"], sort=False, dropna=False))
    if not groups:
        raise ValueError("ensemble energy table is empty")
    cols = min(3, len(groups))
    nrows = -(-len(groups) // cols)
    fig = new_figure(None, (5.0 * cols, 3.8 * nrows))
    axes = np.atleast_1d(fig.subplots(nrows, cols, squeeze=False)).ravel()
    for ax, ((scene, conf, n), g) in zip(axes, groups):
        x = np.arange(len(g))
        books = [b for b in (*BOOK_COLUMNS, CRUSHING_COLUMN) if f"{b}_mean" in g and g[f"{b}_mean"].notna().any()]
        total = np.zeros(len(g))
        for b in books:
            mean, std = g[f"{b}_mean"].to_numpy(float), g[f"{b}_std"].fillna(0.0).to_numpy(float)
            if b != "work_J":
                total += mean
            ax.errorbar(x, mean * scale, yerr=std * scale, marker="o", capsize=3, lw=2.2 if b == "work_J" else 1.0,
                        label=_LABELS[b])
        ax.plot(x, total * scale, "k--", lw=1.0, label="stored + kinetic + dissipated")
        ax.set_xticks(x, g["point"].astype(str), rotation=45, ha="right", fontsize="x-small")
        where = "" if pd.isna(conf) else f" at {conf / 1e6:g} MPa"
        ax.set_title(f"{scene}{where}, n = {n} ({int(g['realizations'].max())} realizations)", fontsize="small")
        ax.set_ylabel(f"energy ({ {1.0: 'J', 1e3: 'mJ', 1e6: 'uJ'}.get(scale, f'x{scale:g} J') })")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="xx-small")
    for ax in axes[len(groups):]:
        ax.set_visible(False)
    return fig


def ensemble_energy_outputs(keys, history_paths, table_path, figure_path) -> pd.DataFrame:
    """Rule entry point: keys [(scene, confinement_Pa or None, n, realization)] and their
    audited history paths (parallel lists) -> the ensemble books table (CSV) and figure (PNG)."""
    from analysis.figures import save_figure
    from dem.tables import write_table

    keys, history_paths = [tuple(k) for k in keys], list(history_paths)
    if len(keys) != len(history_paths):
        raise ValueError(f"ensemble_energy_outputs: {len(keys)} keys for {len(history_paths)} histories")
    table = ensemble_energy_table({k: pd.read_csv(p) for k, p in zip(keys, history_paths)})
    write_table(table_path, table)
    save_figure(plot_ensemble_energy(table), figure_path)
    return table
