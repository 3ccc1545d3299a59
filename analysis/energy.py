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
and integrates them.

Pure numpy: per-contact arrays have shape (M,) or (M,3) (M contacts), per-grain arrays (N,) or
(N,3); SI units (m, N, J, W).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

#: history columns of the books (J), in the order of the closure
BOOK_COLUMNS = ("work_J", "stored_normal_J", "stored_tangential_J", "kinetic_J",
                "dissipated_cundall_J", "dissipated_viscous_normal_J", "dissipated_tangential_J")
#: the crushing term (J): in the books when present (dem.paths writes it, 0 without crushing;
#: histories written before it existed come from runs without crushing, so it is optional)
CRUSHING_COLUMN = "dissipated_crushing_J"


def book_columns(books) -> tuple:
    """The book columns of a history table or dict: :data:`BOOK_COLUMNS`, plus
    :data:`CRUSHING_COLUMN` when it holds one."""
    return BOOK_COLUMNS + ((CRUSHING_COLUMN,) if CRUSHING_COLUMN in books else ())


# ------------------------------------------------------------------ contact energies

def hertz_effective_modulus(pair_youngs: np.ndarray, poisson: float) -> np.ndarray:
    """E* (Pa) of a contact whose pair model was given Young's modulus ``pair_youngs`` (the
    ``pair_coeff I J hertz/material`` value, Pa) and Poisson ratio ``poisson``:
    E* = E_IJ / (2 (1 - nu^2)), the convention of the engine's pair model."""
    return np.asarray(pair_youngs, float) / (2.0 * (1.0 - poisson ** 2))


def mindlin_effective_shear_modulus(pair_youngs: np.ndarray, poisson: float) -> np.ndarray:
    """G* (Pa) of the Mindlin tangential model with k_t = NULL for the same pair coefficients:
    G = E_IJ / (2 (1 + nu)), G* = G / (2 (2 - nu))."""
    g = np.asarray(pair_youngs, float) / (2.0 * (1.0 + poisson))
    return g / (2.0 * (2.0 - poisson))


def effective_radius(r_i: np.ndarray, r_j: np.ndarray) -> np.ndarray:
    """R* = R_i R_j / (R_i + R_j), m."""
    r_i, r_j = np.asarray(r_i, float), np.asarray(r_j, float)
    return r_i * r_j / (r_i + r_j)


def hertz_force(overlap: np.ndarray, e_star: np.ndarray, r_star: np.ndarray) -> np.ndarray:
    """Elastic Hertz normal force (4/3) E* sqrt(R*) delta^{3/2} (N); zero for delta <= 0."""
    d = np.clip(np.asarray(overlap, float), 0.0, None)
    return 4.0 / 3.0 * np.asarray(e_star, float) * np.sqrt(r_star) * d ** 1.5


def hertz_normal_energy(overlap: np.ndarray, e_star: np.ndarray, r_star: np.ndarray) -> np.ndarray:
    """Elastic energy of Hertz contacts, (8/15) E* sqrt(R*) delta^{5/2} (J, (M,)), the integral
    of :func:`hertz_force` over the overlap; zero for delta <= 0."""
    d = np.clip(np.asarray(overlap, float), 0.0, None)
    return 8.0 / 15.0 * np.asarray(e_star, float) * np.sqrt(r_star) * d ** 2.5


def mindlin_tangential_stiffness(overlap: np.ndarray, g_star: np.ndarray, r_star: np.ndarray) -> np.ndarray:
    """Mindlin tangential stiffness k_t = 8 G* a with contact radius a = sqrt(R* delta) (N/m)."""
    d = np.clip(np.asarray(overlap, float), 0.0, None)
    return 8.0 * np.asarray(g_star, float) * np.sqrt(np.asarray(r_star, float) * d)


def tangential_elastic_energy(tangential_force: np.ndarray, k_t: np.ndarray) -> np.ndarray:
    """|F_t|^2 / (2 k_t) per contact (J, (M,)); tangential_force (M,3) N, k_t (M,) N/m.
    Contacts with k_t = 0 (no overlap) store nothing."""
    ft2 = np.sum(np.asarray(tangential_force, float) ** 2, axis=-1)
    k_t = np.asarray(k_t, float)
    out = np.zeros_like(ft2)
    ok = k_t > 0
    out[ok] = ft2[ok] / (2.0 * k_t[ok])
    return out


def restitution_damping_coefficient(restitution: float, m_star: np.ndarray, e_star: np.ndarray,
                                    r_star: np.ndarray, overlap: np.ndarray) -> np.ndarray:
    """Normal viscous damping coefficient eta_n (N s/m) of the restitution-based damping of a
    Hertz contact: eta_n = 2 sqrt(5/6) beta sqrt(m* k_n), beta = -ln e / sqrt(ln^2 e + pi^2),
    with the contact stiffness k_n = 2 E* a, a = sqrt(R* delta), and m* the effective mass
    m_i m_j / (m_i + m_j) (kg).  The damping force is -eta_n times the normal relative velocity."""
    if not 0.0 < restitution <= 1.0:
        raise ValueError(f"restitution must lie in (0, 1], got {restitution!r}")
    log_e = np.log(restitution)
    beta = -log_e / np.sqrt(log_e ** 2 + np.pi ** 2)
    a = np.sqrt(np.asarray(r_star, float) * np.clip(np.asarray(overlap, float), 0.0, None))
    k_n = 2.0 * np.asarray(e_star, float) * a
    return 2.0 * np.sqrt(5.0 / 6.0) * beta * np.sqrt(np.asarray(m_star, float) * k_n)


# ------------------------------------------------------------------ rates

def cundall_power(force_damped: np.ndarray, velocity: np.ndarray, gamma: float,
                  torque_damped: np.ndarray | None = None, angular_velocity: np.ndarray | None = None,
                  gamma_angular: float | None = None) -> float:
    """Power (W, >= 0) drawn by Cundall local damping from the grains.

    The damping replaces each force component F_k by F_k - gamma |F_k| sign(v_k), so it works at
    the rate -gamma sum |F_k v_k|.  LAMMPS holds only the damped force f_k; with gamma < 1 its
    sign is that of F_k, and |F_k| = |f_k| / (1 - gamma sign(f_k v_k)).  Torques likewise with
    ``gamma_angular`` (default gamma).  force_damped, velocity, torque_damped,
    angular_velocity: (N,3).  The velocity given here is the one at the sample (the end of a
    step); the fix used the half-step velocity, so the sampled power is exact only where v did
    not change sign within the half step (the sampling error of the audit).
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must lie in [0, 1), got {gamma!r}")

    def one(f, v, g):
        f, v = np.asarray(f, float), np.asarray(v, float)
        undamped = np.abs(f) / (1.0 - g * np.sign(f * v))
        return g * float(np.sum(undamped * np.abs(v)))

    total = one(force_damped, velocity, gamma)
    if torque_damped is not None and angular_velocity is not None:
        total += one(torque_damped, angular_velocity, gamma if gamma_angular is None else gamma_angular)
    return total


def contact_relative_velocity(branch: np.ndarray, radius_i: np.ndarray, radius_j: np.ndarray,
                              v_i: np.ndarray, v_j: np.ndarray, w_i: np.ndarray, w_j: np.ndarray,
                              rate_of_deformation: np.ndarray | None = None) -> np.ndarray:
    """Velocity (m/s, (M,3)) of the contact point of grain i relative to that of grain j.

    branch: x_i - x_j (minimum image), (M,3) m; v, w: (M,3) velocities and spins of the two
    grains; rate_of_deformation: (3,3) 1/s of the cell (fix deform with ``remap x`` keeps the
    affine motion out of the grains' velocities, so it is added here: D (x_i - x_j)).
    Contact points at R_i and R_j from the centres along the branch.
    """
    branch = np.asarray(branch, float)
    dist = np.linalg.norm(branch, axis=1)
    n = branch / dist[:, None]           # from j to i
    vc_i = v_i + np.cross(w_i, -radius_i[:, None] * n)
    vc_j = v_j + np.cross(w_j, radius_j[:, None] * n)
    rel = vc_i - vc_j
    if rate_of_deformation is not None:
        rel = rel + branch @ np.asarray(rate_of_deformation, float).T
    return rel


def contact_powers(branch: np.ndarray, normal_force: np.ndarray, tangential_force: np.ndarray,
                   relative_velocity: np.ndarray, elastic_normal_force: np.ndarray) -> dict:
    """Powers absorbed by the contacts (W), from per-contact forces and relative velocities.

    branch: x_i - x_j (M,3); normal_force: total normal force on i along the branch (N, (M,),
    repulsive positive, elastic plus damping); tangential_force: tangential force on i (M,3) N;
    relative_velocity: contact point of i relative to j (M,3); elastic_normal_force: the Hertz
    part of the normal force (M,).  The contact absorbs -F_i . v_rel (F_i the force on i), split
    into: ``normal_elastic_W`` = F_H delta_dot (rate of Hertz energy), ``viscous_normal_W`` =
    (F_n - F_H) delta_dot (normal damping), ``tangential_W`` = -F_t . v_rel (tangential spring,
    friction and tangential damping), with delta_dot = -n . v_rel the overlap rate.
    """
    n = branch / np.linalg.norm(branch, axis=1)[:, None]
    overlap_rate = -np.einsum("ij,ij->i", n, relative_velocity)
    return {"normal_elastic_W": float(np.sum(elastic_normal_force * overlap_rate)),
            "viscous_normal_W": float(np.sum((normal_force - elastic_normal_force) * overlap_rate)),
            "tangential_W": float(-np.sum(np.einsum("ij,ij->i", tangential_force, relative_velocity)))}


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


#: the tangential dissipation split into friction and tangential damping (see dem.paths.EnergyAudit)
SPLIT_TANGENTIAL = ("sliding_work_J", "viscous_tangential_J")


def closure(books: pd.DataFrame | dict, split_tangential: bool = False) -> dict:
    """Closure of the books between the first and the last row (or of a dict of changes).

    split_tangential: replace ``dissipated_tangential_J`` (tangential contact power minus the
    change of tangential spring energy) by friction ``sliding_work_J`` plus tangential damping
    ``viscous_tangential_J``, so that the tangential spring energy enters the balance too.
    The crushing term enters when the books hold it (:func:`book_columns`).
    Returns the changes of every term (J), ``balance_J`` = stored + kinetic + dissipated
    changes, ``residual_J`` = work - balance, ``relative_residual`` = |residual| / |work|
    (inf when no work was done).
    """
    columns = list(book_columns(books))
    if split_tangential:
        columns = [c for c in columns if c != "dissipated_tangential_J"] + list(SPLIT_TANGENTIAL)
    if isinstance(books, pd.DataFrame):
        missing = [c for c in columns if c not in books]
        if missing:
            raise ValueError(f"books lack column(s) {missing}")
        change = {c: float(books[c].iloc[-1] - books[c].iloc[0]) for c in columns}
    else:
        change = {c: float(books[c]) for c in columns}
    balance = sum(change[c] for c in columns[1:])
    residual = change["work_J"] - balance
    out = dict(change)
    out["balance_J"] = balance
    out["residual_J"] = residual
    out["relative_residual"] = abs(residual) / abs(change["work_J"]) if change["work_J"] != 0 else float("inf")
    return out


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
    ax.set_ylabel("energy" + ("" if scale == 1.0 else f" (x{scale:g} J)") + (" [J]" if scale == 1.0 else ""))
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
    ax.set_ylabel("energy [J]" if scale == 1.0 else f"energy (x{scale:g} J)")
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
