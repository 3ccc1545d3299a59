"""The mechanical energy books of a granular model: the book columns, the powers the energy
audit samples (Cundall damping, contact powers from relative contact velocities) and the
closure of the books (dissertation ch. 5, "Ensemble Thermomechanical Statistics").

The books close when ``W = dU_normal + dU_tangential + dK + D_cundall + D_viscous_normal +
D_tangential + D_crushing`` (changes from the start of the books); every dissipation is positive
when energy leaves the mechanical books.  :class:`dem.paths.EnergyAudit` samples the rates during
a run and writes the closure in its summary; :mod:`analysis.energy` adds the boundary work of a
history, the recovered energy of unloading stages and the figures.  The contact law's energies
and damping coefficients are those of :mod:`dem.contact`.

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


# ------------------------------------------------------------------ closure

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
