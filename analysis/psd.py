"""Particle size distributions (PSD) of crushed sand: CDFs, distances, Weibull fits.

Dissertation ch. 5, "Comminution due to Grain Fragmentation" (Figs 5.8–5.13, Table 5.2)
and ch. 3, "Weibull Distribution Fitting of Results", "Wasserstein Metric of Statistical
Distance". A PSD here is a set of grain diameters (m), optionally with masses (kg);
without masses every grain weighs in proportion to d^3 (one density), which is what a
sieve curve measures ("mass passing").
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, special, stats

# the breakage books of a running model need it: its home is the simulation library
from dem.fragmentation import crushed_mass_fraction

__all__ = [
    "mass_cdf",
    "mass_median",
    "wasserstein_percent",
    "weibull_fit",
    "weibull_mass_cdf",
    "crushed_mass_fraction",
]


def _diameters(d, name="diameters"):
    d = np.asarray(d, dtype=float)
    if d.ndim != 1 or d.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array")
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ValueError(f"{name} must be positive and finite")
    return d


def _masses(masses, d, name="masses"):
    if masses is None:
        return d ** 3
    w = np.asarray(masses, dtype=float)
    if w.shape != d.shape:
        raise ValueError(f"{name} must have the shape of the diameters {d.shape}, got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"{name} must be finite, >= 0 and not all zero")
    return w


def mass_cdf(diameters, at=None, masses=None):
    """Mass-weighted cumulative distribution of diameters (fraction of mass finer).

    Parameters
    ----------
    diameters : (n,) array, m.
    at : array, optional — diameters (m) at which to evaluate F(x) = mass with d <= x
        / total mass.
    masses : (n,) array, optional — grain masses, kg; default proportional to d^3.

    Returns
    -------
    With ``at``: an array of F values of its shape. Without: (d_sorted, F) with
    F[k] the mass fraction of grains with d <= d_sorted[k] (a right-continuous step
    function; F[-1] = 1).
    """
    d = _diameters(diameters)
    w = _masses(masses, d)
    order = np.argsort(d, kind="stable")
    ds, ws = d[order], w[order]
    cum = np.cumsum(ws)
    cum /= cum[-1]
    if at is None:
        return ds, cum
    x = np.asarray(at, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ValueError("at must be finite")
    k = np.searchsorted(ds, x, side="right")
    return np.where(k > 0, cum[np.maximum(k - 1, 0)], 0.0)


def mass_median(diameters, masses=None) -> float:
    """Mass-median diameter d50 (m): smallest d with at least half the mass at or below it."""
    ds, cum = mass_cdf(diameters, masses=masses)
    return float(ds[np.searchsorted(cum, 0.5, side="left")])


def wasserstein_percent(diameters_a, diameters_b, reference_diameter: float, *,
                        masses_a=None, masses_b=None) -> float:
    """Normalized W1 distance between two mass-weighted diameter distributions, %.

    100 * W1(P_a, P_b) / reference_diameter, where P_a, P_b are the diameter
    distributions weighted by mass (d^3 by default) and W1 is the 1-D earth mover's
    distance (scipy.stats.wasserstein_distance; weights are normalized, so only the
    shapes of the two PSDs are compared). This is the quantity of Table 5.2 with the
    normalization by a reference median diameter (e.g. the mass median of the initial
    PSD, ``mass_median``); the caller states which.

    Parameters: diameters_a (n,), diameters_b (k,) m; reference_diameter m > 0;
    masses_a, masses_b optional masses (kg) of the grains.
    """
    da = _diameters(diameters_a, "diameters_a")
    db = _diameters(diameters_b, "diameters_b")
    wa = _masses(masses_a, da, "masses_a")
    wb = _masses(masses_b, db, "masses_b")
    try:
        ref = float(reference_diameter)
    except (TypeError, ValueError):
        raise ValueError(f"reference_diameter must be a positive number, got {reference_diameter!r}") from None
    if not math.isfinite(ref) or ref <= 0:
        raise ValueError(f"reference_diameter must be a positive number, got {reference_diameter!r}")
    return 100.0 * float(stats.wasserstein_distance(da, db, wa, wb)) / ref


def weibull_mass_cdf(x, shape: float, scale: float) -> np.ndarray:
    """Mass-passing curve of a Weibull number distribution of diameters.

    If diameters are Weibull(k, lambda) by number (how realizations are sampled), the
    mass fraction finer than x is int_0^x d^3 f(d) dd / E[d^3]
    = P(1 + 3/k, (x/lambda)^k), the regularized lower incomplete gamma function.
    Parameters: x (array, m, >= 0); shape k > 0; scale lambda > 0 (m).
    """
    k = float(shape)
    lam = float(scale)
    if not (math.isfinite(k) and k > 0):
        raise ValueError(f"shape must be a positive number, got {shape!r}")
    if not (math.isfinite(lam) and lam > 0):
        raise ValueError(f"scale must be a positive number, got {scale!r}")
    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)) or np.any(x < 0):
        raise ValueError("x must be finite and >= 0")
    return special.gammainc(1.0 + 3.0 / k, (x / lam) ** k)


def weibull_fit(diameters, *, weighting: str = "number", masses=None) -> tuple[float, float]:
    """Two-parameter Weibull fit (shape k, scale lambda in m) of a PSD.

    weighting="number": maximum likelihood on the diameters,
        ``scipy.stats.weibull_min.fit(d, floc=0)`` — the parameters of the number
        distribution, comparable with the material card (Eglin: 2.59, 0.428 mm).
    weighting="mass": least-squares fit of the Weibull (Rosin–Rammler) CDF
        1 - exp(-(x/lambda)^k) to the mass-passing curve (``mass_cdf``), the usual fit
        of a sieve curve; ``masses`` optional (default d^3).
    """
    d = _diameters(diameters)
    if d.size < 2 or np.ptp(d) == 0:
        raise ValueError("diameters must hold at least two distinct values to fit")
    if weighting == "number":
        if masses is not None:
            raise ValueError("masses are only used with weighting='mass'")
        k, _, lam = stats.weibull_min.fit(d, floc=0)
        return float(k), float(lam)
    if weighting != "mass":
        raise ValueError(f"weighting must be 'number' or 'mass', got {weighting!r}")
    ds, cum = mass_cdf(d, masses=masses)
    # Mid-step plotting positions, so that the last point is not forced to F = 1.
    w = np.diff(np.concatenate([[0.0], cum]))
    mid = cum - 0.5 * w
    med = ds[np.searchsorted(cum, 0.5)]

    def model(x, log_k, log_lam):
        return 1.0 - np.exp(-((x / math.exp(log_lam)) ** math.exp(log_k)))

    (log_k, log_lam), _ = optimize.curve_fit(model, ds, mid, p0=(math.log(2.0), math.log(med)))
    return float(math.exp(log_k)), float(math.exp(log_lam))
