"""Energy books of a granular cell (dissertation ch. 5, "Ensemble Thermomechanical Statistics"):
boundary work, stored elastic energy of the contacts, kinetic energy, and dissipation by
Cundall damping, by the viscous (restitution) contact damping, by the tangential contact
(friction plus tangential damping) and, with grain crushing, by the replacement of broken
grains (``dissipated_crushing_J``: the elastic and kinetic energy the broken grains held minus
what their fragments carry once inserted).

Sign conventions: stresses are compression positive (the project's convention) and strains
compression positive, so the work done *on* the cell by its boundary is
``W = integral of V sum_i sigma_i d(-ln L_i)`` (positive when a compressed cell is shortened).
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
    cell's records: sum over record intervals of V sigma_i (-d ln L_i) for the normal
    components (the cell is loaded along its axes, so shear components do no work).

    Uses ``stress_xx_Pa``.. (compression positive), ``log_strain_x``.. and ``volume_m3``.  The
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
    dw = 0.5 * (vol[1:] + vol[:-1]) * np.sum(sigma[1:] * (-d), axis=1)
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
