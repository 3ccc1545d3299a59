"""Linear elasticity in Voigt notation: stress and strain vectors, isotropic stiffness and
compliance, isotropic projections of apparent tensors, and the least-squares fit of an
apparent stiffness (compliance) to strain (stress) probes.

The moduli probes (:mod:`dem.probes`, :mod:`dem.periodic_probe`) reduce their results with these;
the bound ratios of :mod:`analysis.bounds` compare the moduli they give.  Pure numpy.

Voigt notation used throughout
------------------------------
Index order (11, 22, 33, 23, 13, 12). Stress vectors hold the tensor components
(s11, s22, s33, s23, s13, s12); strain vectors hold engineering shear strains
(e11, e22, e33, 2 e23, 2 e13, 2 e12). With this choice s = C e and e = S s with S = C^-1, and
for an isotropic solid C44 = G and S44 = 1/G. Stresses and moduli in Pa, compliances in 1/Pa.

Isotropic projections
---------------------
From a stiffness C (Voigt-type average, K_V = C_iijj / 9, G_V = (C_ijij - C_iijj/3) / 10):

    K = [C11 + C22 + C33 + 2 (C12 + C13 + C23)] / 9
    G = [(C11 + C22 + C33) - (C12 + C13 + C23) + 3 (C44 + C55 + C66)] / 15

From a compliance S (Reuss-type average):

    1/K = (S11 + S22 + S33) + 2 (S12 + S13 + S23)
    1/G = [4 (S11 + S22 + S33) - 4 (S12 + S13 + S23) + 3 (S44 + S55 + S66)] / 15

and in both cases E = 9 K G / (3 K + G), nu = (3 K - 2 G) / (2 (3 K + G)). Apparent tensors
from probes are not exactly symmetric; the off-diagonal sums use (C_ij + C_ji)/2, which is the
exact tensor contraction above, so no separate symmetrization is needed. Both projections
are exact for an isotropic tensor.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "tensor_array",
    "voigt_strain",
    "voigt_stress",
    "strain_from_voigt",
    "stress_from_voigt",
    "isotropic_stiffness",
    "isotropic_compliance",
    "IsotropicModuli",
    "isotropic_from_stiffness",
    "isotropic_from_compliance",
    "young_modulus",
    "stiffness_from_strain_probes",
    "compliance_from_stress_probes",
]

_I = (0, 1, 2, 1, 0, 0)
_J = (0, 1, 2, 2, 2, 1)


# ----------------------------------------------------------------------------- Voigt


def tensor_array(a, name: str) -> np.ndarray:
    """``a`` as a finite float array of 3x3 tensors, shape (..., 3, 3); ValueError naming ``name`` otherwise."""
    t = np.asarray(a, dtype=float)
    if t.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name} must be finite")
    return t


def voigt_stress(sigma) -> np.ndarray:
    """(..., 3, 3) stress tensor -> (..., 6) Voigt vector (s11, s22, s33, s23, s13, s12).

    The tensor is symmetrized first ((s + s^T)/2)."""
    s = tensor_array(sigma, "sigma")
    s = 0.5 * (s + np.swapaxes(s, -1, -2))
    return s[..., _I, _J]


def voigt_strain(eps) -> np.ndarray:
    """(..., 3, 3) strain tensor -> (..., 6) Voigt vector with engineering shears (2 e23, ...).

    The tensor is symmetrized first."""
    e = tensor_array(eps, "eps")
    e = 0.5 * (e + np.swapaxes(e, -1, -2))
    v = e[..., _I, _J].copy()
    v[..., 3:] *= 2.0
    return v


def _from_voigt(v, shear_factor: float, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape[-1:] != (6,):
        raise ValueError(f"{name} must have shape (..., 6), got {v.shape}")
    t = np.empty(v.shape[:-1] + (3, 3))
    for k, (i, j) in enumerate(zip(_I, _J)):
        f = 1.0 if k < 3 else shear_factor
        t[..., i, j] = t[..., j, i] = f * v[..., k]
    return t


def stress_from_voigt(v) -> np.ndarray:
    """(..., 6) Voigt stress -> (..., 3, 3) symmetric tensor."""
    return _from_voigt(v, 1.0, "v")


def strain_from_voigt(v) -> np.ndarray:
    """(..., 6) Voigt strain (engineering shears) -> (..., 3, 3) symmetric tensor."""
    return _from_voigt(v, 0.5, "v")


# ----------------------------------------------------------------------------- isotropic


def isotropic_stiffness(K: float, G: float) -> np.ndarray:
    """6x6 Voigt stiffness of an isotropic solid with bulk modulus K and shear modulus G (Pa)."""
    lam = K - 2.0 * G / 3.0
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[[0, 1, 2], [0, 1, 2]] = lam + 2.0 * G
    C[[3, 4, 5], [3, 4, 5]] = G
    return C


def isotropic_compliance(K: float, G: float) -> np.ndarray:
    """6x6 Voigt compliance (1/Pa, engineering shears) of an isotropic solid."""
    E = young_modulus(K, G)
    nu = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G))
    S = np.zeros((6, 6))
    S[:3, :3] = -nu / E
    S[[0, 1, 2], [0, 1, 2]] = 1.0 / E
    S[[3, 4, 5], [3, 4, 5]] = 1.0 / G
    return S


class IsotropicModuli(NamedTuple):
    """Isotropic moduli: bulk K, shear G, Young's E (Pa) and Poisson's ratio nu."""

    K: float
    G: float
    E: float
    nu: float


def young_modulus(K: float, G: float) -> float:
    """E = 9 K G / (3 K + G)."""
    den = 3.0 * K + G
    if den == 0.0:
        raise ValueError("3K + G is zero; Young's modulus is undefined")
    return 9.0 * K * G / den


def _moduli(K: float, G: float) -> IsotropicModuli:
    E = young_modulus(K, G)
    nu = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G))
    return IsotropicModuli(float(K), float(G), float(E), float(nu))


def _six(M, name: str) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.shape != (6, 6):
        raise ValueError(f"{name} must be a 6x6 Voigt matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} must be finite")
    return M


def _sums(M):
    diag = M[0, 0] + M[1, 1] + M[2, 2]
    # (M12 + M13 + M23) of the symmetrized normal block.
    off = 0.5 * (M[:3, :3].sum() - diag)
    shear = M[3, 3] + M[4, 4] + M[5, 5]
    return diag, off, shear


def isotropic_from_stiffness(C) -> IsotropicModuli:
    """Voigt-type isotropic projection of a 6x6 stiffness (module docstring gives formulas)."""
    d, o, s = _sums(_six(C, "C"))
    K = (d + 2.0 * o) / 9.0
    G = (d - o + 3.0 * s) / 15.0
    return _moduli(K, G)


def isotropic_from_compliance(S) -> IsotropicModuli:
    """Reuss-type isotropic projection of a 6x6 compliance (engineering shears)."""
    d, o, s = _sums(_six(S, "S"))
    inv_K = d + 2.0 * o
    inv_G = (4.0 * d - 4.0 * o + 3.0 * s) / 15.0
    if inv_K == 0.0 or inv_G == 0.0:
        raise ValueError("S has a zero bulk or shear compliance; moduli are undefined")
    return _moduli(1.0 / inv_K, 1.0 / inv_G)


# ----------------------------------------------------------------------------- probes


def _probe_matrix(a, name: str, kind: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim == 3 and a.shape[1:] == (3, 3):
        a = voigt_strain(a) if kind == "strain" else voigt_stress(a)
    elif not (a.ndim == 2 and a.shape[1] == 6):
        raise ValueError(f"{name} must have shape (m, 3, 3) tensors or (m, 6) Voigt vectors, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _fit_linear(x, y, xname: str, rcond: float) -> np.ndarray:
    """Least-squares M with y_k = M x_k for rows x_k, y_k (m >= 6, x of rank 6)."""
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"probe counts differ: {x.shape[0]} versus {y.shape[0]}")
    if x.shape[0] < 6:
        raise ValueError(f"at least 6 probes are needed, got {x.shape[0]}")
    sv = np.linalg.svd(x, compute_uv=False)
    if sv[-1] <= rcond * sv[0]:
        raise ValueError(f"{xname} of the probes do not span all 6 Voigt components (rank deficient)")
    M_T, *_ = np.linalg.lstsq(x, y, rcond=None)
    return M_T.T


def stiffness_from_strain_probes(d_strain, d_stress, rcond: float = 1e-10) -> np.ndarray:
    """Apparent stiffness C^d (6x6, Pa) from m >= 6 strain probes (KUBC).

    Parameters
    ----------
    d_strain : (m, 3, 3) prescribed strain increments (or (m, 6) Voigt with engineering
        shears), dimensionless. For secant moduli: from the confined state to the probe end;
        for tangent moduli: the last increment of the probe.
    d_stress : (m, 3, 3) measured stress increments (or (m, 6) Voigt), Pa.

    For six unit-like probes (one Voigt component each) column j of C is the stress increment
    per unit strain of probe j; in general C is the least-squares solution of
    d_stress_k = C d_strain_k, so an extra isotropic probe is used, not ignored.
    """
    e = _probe_matrix(d_strain, "d_strain", "strain")
    s = _probe_matrix(d_stress, "d_stress", "stress")
    return _fit_linear(e, s, "strain increments", rcond)


def compliance_from_stress_probes(d_stress, d_strain, rcond: float = 1e-10) -> np.ndarray:
    """Apparent compliance S^t (6x6, 1/Pa, engineering shears) from m >= 6 stress probes (SUBC).

    d_stress : (m, 3, 3) or (m, 6) prescribed stress increments, Pa.
    d_strain : (m, 3, 3) or (m, 6) measured strain increments, dimensionless.
    Least-squares solution of d_strain_k = S d_stress_k.
    """
    s = _probe_matrix(d_stress, "d_stress", "stress")
    e = _probe_matrix(d_strain, "d_strain", "strain")
    return _fit_linear(s, e, "stress increments", rcond)
