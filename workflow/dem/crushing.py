"""Grain crushing rules: Weibull strengths with a size effect and the Brazilian criterion.

Dissertation ch. 3, "Weibull Survival Probabilities of Sand Grains" (eqs. 3.30–3.33)
and "Brazilian Criterion of Grain Fracture" (eq. 3.34).

Strength. A grain of diameter D survives a characteristic stress sigma = F / D^2 with
probability P_s = exp[-(D/D0)^3 (sigma/sigma0)^m] (eq. 3.30); sigma0 is the
characteristic stress (37 % survival) of grains of the reference diameter D0, m the
Weibull modulus. A grain's strength is drawn once, from a survival probability P_q
fixed per grain at sampling time: sigma_q = sigma0 [(D0/D_q)^3 (-ln P_q)]^(1/m)
(eq. 3.33), i.e. a two-parameter Weibull variate of shape m and scale
sigma0 (D/D0)^(-3/m) (eq. 3.32, the size effect).

Criterion. The stress in a grain is the Love average over the grain,
sigma_p = (1/V_p) sum_c sym(f_c ⊗ r_c), with f_c the force on the grain at contact c,
r_c the vector from the grain centre to the contact point and V_p = 4/3 pi R_p^3 the
volume of the solid sphere (not a Voronoi or void-including cell volume); a tension-
positive tensor, as every tensor of the project (:mod:`dem.measure`). The criterion
speaks of principal stresses compression positive, as in the dissertation: sigma1 >=
sigma2 >= sigma3 are the eigenvalues of -sigma_p, sigma1 the major (most compressive)
one (:func:`principal_stresses`). The grain breaks
when the Brazilian tensile stress sigma_t = (sigma1 - 3 sigma3) / 2 (eq. 3.34) reaches
its strength.

How sigma_t relates to the characteristic stress F/D^2. Under diametral compression
(two equal, opposite point forces F on the poles, as in the single-grain crushing test
that defines sigma = F/D^2) the Love stress is sigma_zz = -F D / V = -6 F / (pi D^2),
all other components 0, so sigma1 = 6 F/(pi D^2), sigma3 = 0 and

    sigma_t = sigma1 / 2 = (3/pi) F / D^2  ≈ 0.955 F / D^2.

So comparing sigma_t with a strength drawn as a characteristic stress (what eq. 3.33
gives) breaks a grain in diametral compression at F = (pi/3) sigma_q D^2, 4.7 % above
the lab force; ``characteristic_to_tensile`` converts a characteristic stress into the
sigma_t it produces (factor 3/pi) for a caller that wants the lab force reproduced
exactly. The factor is close to the 0.9 of Hiramatsu and Oka's sphere formula.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "DIAMETRAL_LOVE_FACTOR",
    "characteristic_strength",
    "survival_probability",
    "strength_density",
    "draw_survival_probabilities",
    "weibull_strength",
    "characteristic_to_tensile",
    "grain_stress",
    "principal_stresses",
    "brazilian_tensile_stress",
    "tensile_stress_bound",
    "broken_mask",
    "find_broken",
]

# sigma_t / (F / D^2) for a Love-averaged solid sphere under diametral point loads
# (derivation in the module docstring). Pure geometry, not a material number.
DIAMETRAL_LOVE_FACTOR = 3.0 / math.pi


# --------------------------------------------------------------------------- checks
def positive_finite(value, name: str) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a positive finite number."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


def _positive_array(values, name):
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive and finite")
    return arr


def _weibull_params(sigma0, d0, m):
    return positive_finite(sigma0, "sigma0"), positive_finite(d0, "d0"), positive_finite(m, "m")


# ------------------------------------------------------------------------ strengths
def characteristic_strength(diameter, sigma0: float, d0: float, m: float) -> np.ndarray:
    """Characteristic stress of grains of diameter D (eq. 3.32), Pa.

    sigma0(D) = sigma0 (D / D0)^(-3/m): the stress F/D^2 at which 37 % (1/e) of such
    grains survive; it is also the scale of the Weibull distribution of their strengths.

    Parameters: diameter (any shape) m; sigma0 Pa (characteristic stress at D0);
    d0 m (reference diameter); m Weibull modulus (-). Returns an array of the shape of
    ``diameter``.
    """
    sigma0, d0, m = _weibull_params(sigma0, d0, m)
    d = _positive_array(diameter, "diameter")
    return sigma0 * (d / d0) ** (-3.0 / m)


def survival_probability(stress, diameter, sigma0: float, d0: float, m: float) -> np.ndarray:
    """Survival probability of a grain of diameter D under characteristic stress sigma.

    P_s = exp[-(D/D0)^3 (sigma/sigma0)^m] (eq. 3.30). ``stress`` (Pa, >= 0) and
    ``diameter`` (m) broadcast together.
    """
    sigma0, d0, m = _weibull_params(sigma0, d0, m)
    s = np.asarray(stress, dtype=float)
    if not np.all(np.isfinite(s)) or np.any(s < 0.0):
        raise ValueError("stress must be finite and >= 0")
    d = _positive_array(diameter, "diameter")
    return np.exp(-((d / d0) ** 3) * (s / sigma0) ** m)


def strength_density(stress, diameter, sigma0: float, d0: float, m: float) -> np.ndarray:
    """Probability density of grain strength, 1/Pa (eq. 3.31).

    f(sigma; D) = -dP_s/dsigma = m (D/D0)^3 sigma^(m-1) / sigma0^m
    * exp[-(D/D0)^3 (sigma/sigma0)^m]. (Eq. 3.31 is written as dP_s/dsigma; the density
    is its magnitude, since P_s is the complement of the strength CDF.)
    """
    sigma0, d0, m = _weibull_params(sigma0, d0, m)
    s = np.asarray(stress, dtype=float)
    if not np.all(np.isfinite(s)) or np.any(s < 0.0):
        raise ValueError("stress must be finite and >= 0")
    d = _positive_array(diameter, "diameter")
    size = (d / d0) ** 3
    return m * size * s ** (m - 1.0) / sigma0 ** m * np.exp(-size * (s / sigma0) ** m)


def draw_survival_probabilities(rng: np.random.Generator, n: int) -> np.ndarray:
    """n survival probabilities P_q, uniform on (0, 1] (so that -ln P_q is finite).

    Drawn once per grain when a realization is sampled; the strength then follows from
    ``weibull_strength`` and is reproducible from the realization's seed.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    return 1.0 - rng.random(int(n))


def weibull_strength(diameter, survival_probability, sigma0: float, d0: float,
                     m: float) -> np.ndarray:
    """Grain strength sigma_q = sigma0 [(D0/D_q)^3 (-ln P_q)]^(1/m) (eq. 3.33), Pa.

    Parameters
    ----------
    diameter : array, m — grain diameters D_q.
    survival_probability : array in (0, 1] — P_q per grain (broadcasts with diameter).
    sigma0 : float, Pa — characteristic stress at the reference diameter (material card:
        36 MPa for Eglin sand).
    d0 : float, m — reference diameter (1.36 mm).
    m : float — Weibull modulus (2.5).

    Returns the strength as a characteristic stress F/D^2 (see the module docstring for
    its relation to sigma_t).
    """
    sigma0, d0, m = _weibull_params(sigma0, d0, m)
    d = _positive_array(diameter, "diameter")
    p = np.asarray(survival_probability, dtype=float)
    if not np.all(np.isfinite(p)) or np.any(p <= 0.0) or np.any(p > 1.0):
        raise ValueError("survival_probability must lie in (0, 1]")
    return sigma0 * ((d0 / d) ** 3 * (-np.log(p))) ** (1.0 / m)


def characteristic_to_tensile(characteristic_stress) -> np.ndarray:
    """sigma_t (eq. 3.34, Love stress) produced by a diametral load F = sigma D^2, Pa.

    Equals (3/pi) * characteristic_stress; see the module docstring.
    """
    return DIAMETRAL_LOVE_FACTOR * np.asarray(characteristic_stress, dtype=float)


# ------------------------------------------------------------------------- criterion
def _contact_arrays(i, j, force, radii):
    i = np.asarray(i)
    j = np.asarray(j)
    force = np.asarray(force, dtype=float)
    radii = np.asarray(radii, dtype=float)
    if radii.ndim != 1 or not np.all(np.isfinite(radii)) or np.any(radii <= 0):
        raise ValueError("radii must be a 1-D array of positive finite values (N,)")
    nc = i.shape[0] if i.ndim == 1 else -1
    if i.ndim != 1 or j.shape != (nc,):
        raise ValueError("i and j must be 1-D integer arrays of equal length (nc,)")
    if nc and (not np.issubdtype(i.dtype, np.integer) or not np.issubdtype(j.dtype, np.integer)):
        raise ValueError("i and j must be integer arrays")
    i = i.astype(np.int64, copy=False)
    j = j.astype(np.int64, copy=False)
    n = radii.size
    if nc and (i.min() < 0 or j.min() < 0 or i.max() >= n or j.max() >= n):
        raise ValueError(f"i and j must index radii (0 <= index < {n})")
    if nc and np.any(i == j):
        raise ValueError("a contact must join two different grains (i != j)")
    if force.shape != (nc, 3) or not np.all(np.isfinite(force)):
        raise ValueError(f"force must be a finite (nc, 3) array, got shape {force.shape}")
    return i, j, force, radii


def _accumulate(index, values, n):
    """Sum rows of ``values`` (nc, ...) into n bins by ``index`` (one flat bincount)."""
    flat = values.reshape(values.shape[0], -1)
    width = flat.shape[1]
    bins = (index[:, None] * width + np.arange(width)).ravel()
    out = np.bincount(bins, weights=flat.ravel(), minlength=n * width)
    return out.reshape((n,) + values.shape[1:])


def grain_stress(i, j, force, branch, radii, overlap=None) -> np.ndarray:
    """Love stress of every grain from a contact list, tension positive, Pa.

    sigma_p = (1/V_p) sum_{c in p} sym(f_c ⊗ r_c), V_p = 4/3 pi R_p^3 (solid sphere).

    Parameters
    ----------
    i, j : (nc,) int arrays — the two grains of each contact (indices into ``radii``).
    force : (nc, 3) array, N — force on grain i from grain j (normal + tangential);
        grain j receives its opposite.
    branch : (nc, 3) array, m — x_j - x_i, from the centre of i to the centre of j
        (periodic images already resolved). Note LAMMPS ``compute pair/local`` reports
        x_i - x_j: negate it.
    radii : (N,) array, m.
    overlap : (nc,) array, m, optional — R_i + R_j - |branch|; computed when omitted.
        The contact point is taken on the line of centres at R_i - overlap/2 from i
        (and R_j - overlap/2 from j), the middle of the overlap.

    Returns
    -------
    (N, 3, 3) array of symmetric stress tensors; grains without contacts get zeros.
    The symmetric part is taken because only it has principal stresses; the
    antisymmetric part is the unbalanced contact torque, zero at equilibrium.
    """
    i, j, force, radii = _contact_arrays(i, j, force, radii)
    nc = i.size
    branch = np.asarray(branch, dtype=float)
    if branch.shape != (nc, 3) or not np.all(np.isfinite(branch)):
        raise ValueError(f"branch must be a finite (nc, 3) array, got shape {branch.shape}")
    length = np.linalg.norm(branch, axis=1)
    if nc and np.any(length <= 0.0):
        raise ValueError("branch vectors must be non-zero")
    if overlap is None:
        overlap = radii[i] + radii[j] - length
    else:
        overlap = np.asarray(overlap, dtype=float)
        if overlap.shape != (nc,) or not np.all(np.isfinite(overlap)):
            raise ValueError(f"overlap must be a finite (nc,) array, got shape {overlap.shape}")
    unit = branch / length[:, None] if nc else branch
    # Grain i: contact point at +unit (R_i - overlap/2), force f.
    # Grain j: contact point at -unit (R_j - overlap/2), force -f; the two signs cancel.
    fn = np.einsum("ca,cb->cab", force, unit)
    n = radii.size
    arm = np.concatenate([radii[i] - 0.5 * overlap, radii[j] - 0.5 * overlap])
    moment = _accumulate(np.concatenate([i, j]), np.concatenate([fn, fn]) * arm[:, None, None], n)
    volume = 4.0 / 3.0 * math.pi * radii ** 3
    sym = 0.5 * (moment + np.swapaxes(moment, 1, 2))
    return sym / volume[:, None, None]


def principal_stresses(stress, *, vectors: bool = False):
    """Principal stresses, compression positive, in decreasing order sigma1 >= sigma2 >= sigma3
    (the eigenvalues of -stress: sigma1 the most compressive, as the dissertation orders them).

    Parameters: stress (N, 3, 3) symmetric (or (3, 3)), tension positive, Pa.
    Returns (N, 3) principal values; with ``vectors=True`` also (N, 3, 3) unit
    eigenvectors, column k belonging to value k (column 0: the major principal
    direction, along which the fragments' fracture axis is set).
    """
    s = np.asarray(stress, dtype=float)
    if s.shape[-2:] != (3, 3) or not np.all(np.isfinite(s)):
        raise ValueError(f"stress must be a finite (..., 3, 3) array, got shape {s.shape}")
    # the criterion's principal stresses are compressions: those of -stress (negation is exact)
    if vectors:
        w, v = np.linalg.eigh(-s)
        return w[..., ::-1], v[..., ::-1]
    return np.linalg.eigvalsh(-s)[..., ::-1]


def brazilian_tensile_stress(stress) -> np.ndarray:
    """sigma_t = (sigma1 - 3 sigma3) / 2 (eq. 3.34) of the compression-positive principal
    stresses (:func:`principal_stresses`), Pa; positive when it loads the grain toward splitting.

    Parameters: stress (N, 3, 3), tension positive. Returns (N,).
    """
    w = principal_stresses(stress)
    return 0.5 * (w[..., 0] - 3.0 * w[..., 2])


def tensile_stress_bound(i, j, force, radii) -> np.ndarray:
    """Cheap upper bound of sigma_t per grain, Pa, without the contact geometry.

    B_p = (1/V_p) sum_c |f_c| R_p bounds the spectral norm of the Love stress
    (|f ⊗ r| = |f| |r| and |r_c| <= R_p; symmetrizing does not raise the norm), hence
    |sigma1|, |sigma3| <= B_p and sigma_t = (sigma1 - 3 sigma3)/2 <= 2 B_p. Returns
    2 B_p (N,). Grains with 2 B_p below their strength cannot break, so their
    eigen-decomposition can be skipped.
    """
    i, j, force, radii = _contact_arrays(i, j, force, radii)
    mag = np.linalg.norm(force, axis=1)
    n = radii.size
    total = np.bincount(i, weights=mag, minlength=n) + np.bincount(j, weights=mag, minlength=n)
    volume = 4.0 / 3.0 * math.pi * radii ** 3
    return 2.0 * total * radii / volume


def broken_mask(stress, strength) -> np.ndarray:
    """Grains whose Brazilian tensile stress has reached their strength.

    Parameters: stress (N, 3, 3) tension positive, Pa; strength (N,) Pa, in the
    units of sigma_t (pass ``characteristic_to_tensile(sigma_q)`` to reproduce the lab
    force, or sigma_q itself to compare directly as eq. 3.34 is stated).
    Returns a bool (N,) array, True where sigma_t >= strength.
    """
    s = np.asarray(stress, dtype=float)
    strength = np.asarray(strength, dtype=float)
    if strength.shape != s.shape[:-2]:
        raise ValueError(f"strength must have shape {s.shape[:-2]}, got {strength.shape}")
    if not np.all(np.isfinite(strength)) or np.any(strength < 0):
        raise ValueError("strength must be finite and >= 0")
    return brazilian_tensile_stress(s) >= strength


def find_broken(i, j, force, branch, radii, strength, overlap=None):
    """Broken grains from a contact list, with the bound used to skip safe grains.

    Only grains whose ``tensile_stress_bound`` reaches their strength get a stress
    tensor and an eigen-decomposition; the answer equals
    ``broken_mask(grain_stress(...), strength)``.

    Returns
    -------
    broken : (N,) bool array.
    major_direction : (nb, 3) array — unit major principal direction of each broken
        grain (in the order of ``np.flatnonzero(broken)``), for ``rotate_packing``.
    n_checked : int — how many grains needed the full check.
    """
    i, j, force, radii = _contact_arrays(i, j, force, radii)
    strength = np.asarray(strength, dtype=float)
    if strength.shape != radii.shape or not np.all(np.isfinite(strength)) or np.any(strength < 0):
        raise ValueError(f"strength must be a finite, >= 0 array of shape {radii.shape}")
    n = radii.size
    bound = tensile_stress_bound(i, j, force, radii)
    candidate = bound >= strength
    broken = np.zeros(n, dtype=bool)
    if not np.any(candidate):
        return broken, np.zeros((0, 3)), 0
    # Keep only the contacts touching a candidate, then compute their stresses.
    sel = candidate[i] | candidate[j]
    branch = np.asarray(branch, dtype=float)
    ov = None if overlap is None else np.asarray(overlap, dtype=float)[sel]
    stress = grain_stress(i[sel], j[sel], force[sel], branch[sel], radii, ov)
    idx = np.flatnonzero(candidate)
    w, v = principal_stresses(stress[idx], vectors=True)
    sigma_t = 0.5 * (w[:, 0] - 3.0 * w[:, 2])
    hit = sigma_t >= strength[idx]
    broken[idx[hit]] = True
    return broken, v[hit][:, :, 0], int(idx.size)
