"""Ensemble statistics: Grubbs outlier filtering, Weibull fits, bootstrap ratio intervals.

Dissertation ch. 3 ("Anomaly Detection with Grubbs Test for Outliers", eqs. 3.64-3.67, and
"Weibull Distribution Fitting of Results") and ch. 5 (ratios of upper to lower bound means
with their intervals, Figs 5.2-5.7).

All functions take 1-D arrays of finite floats (the unit of the quantity is irrelevant; the
ratio intervals are dimensionless). Bad input raises ValueError naming the argument.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import stats as _st

__all__ = [
    "grubbs_statistic",
    "grubbs_critical",
    "grubbs_filter",
    "WeibullFit",
    "weibull_fit",
    "RatioCI",
    "bootstrap_ratio_ci",
]


def _finite_1d(values, name: str, min_size: int = 0) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must contain only finite values (found NaN or inf)")
    if x.size < min_size:
        raise ValueError(f"{name} needs at least {min_size} values, got {x.size}")
    return x


def _check_alpha(alpha: float) -> float:
    alpha = float(alpha)
    if not (0.0 < alpha < 1.0):
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
    return alpha


# ----------------------------------------------------------------------------- Grubbs


def grubbs_statistic(values) -> tuple[float, int]:
    """Two-sided Grubbs statistic G = max_i |Y_i - mean(Y)| / s (eq. 3.64), s with ddof=1.

    Returns (G, index of the value farthest from the mean). A sample with zero spread has
    G = 0 (no value stands out). Needs at least 2 values.
    """
    x = _finite_1d(values, "values", min_size=2)
    dev = np.abs(x - x.mean())
    s = x.std(ddof=1)
    i = int(np.argmax(dev))
    if s == 0.0:
        return 0.0, i
    return float(dev[i] / s), i


def grubbs_critical(n: int, alpha: float = 0.05) -> float:
    """Critical value of the two-sided Grubbs test (eq. 3.67) for a sample of size n.

    G_c = (n-1)/sqrt(n) * sqrt(t^2 / (n-2+t^2)),  t = t_{1-alpha/(2n), n-2}
    (upper critical value of Student's t with n-2 degrees of freedom). Needs n >= 3.
    """
    n = int(n)
    if n < 3:
        raise ValueError(f"n must be at least 3 for the Grubbs test, got {n}")
    alpha = _check_alpha(alpha)
    t = _st.t.ppf(1.0 - alpha / (2.0 * n), n - 2)
    return float((n - 1) / np.sqrt(n) * np.sqrt(t * t / (n - 2 + t * t)))


def grubbs_filter(values, alpha: float = 0.05) -> np.ndarray:
    """Iterated two-sided Grubbs test; returns the boolean mask of values kept.

    At each pass the value farthest from the mean of the values still kept is removed if its
    statistic G (eq. 3.64, ddof=1) exceeds G_c(n, alpha) (eq. 3.67) for the current count n;
    the test stops at the first pass with no rejection, or when fewer than 3 values remain
    (the test is undefined there, so everything left is kept).

    Parameters
    ----------
    values : (n,) array of finite floats.
    alpha : significance level of each pass, in (0, 1).

    Returns
    -------
    keep : (n,) bool array, True for values kept. Callers report the False rows.
    """
    x = _finite_1d(values, "values")
    alpha = _check_alpha(alpha)
    keep = np.ones(x.size, dtype=bool)
    while keep.sum() >= 3:
        idx = np.flatnonzero(keep)
        g, i = grubbs_statistic(x[idx])
        if g > grubbs_critical(idx.size, alpha):
            keep[idx[i]] = False
        else:
            break
    return keep


# ----------------------------------------------------------------------------- Weibull


class WeibullFit(NamedTuple):
    """Two-parameter Weibull fit (location fixed at 0) and its Kolmogorov-Smirnov check.

    shape : Weibull modulus k (dimensionless).
    scale : scale lambda, in the unit of the data.
    ks_statistic : sup |F_n - F| between the empirical and the fitted CDF.
    ks_pvalue : p-value of the KS test against the fitted distribution. The parameters are
        estimated from the same data, so this p-value is conservative (too large); use it as
        a goodness-of-fit figure, not as an exact test.
    n : sample size.
    """

    shape: float
    scale: float
    ks_statistic: float
    ks_pvalue: float
    n: int


def weibull_fit(values) -> WeibullFit:
    """Maximum-likelihood Weibull fit with location 0 (scipy.stats.weibull_min, floc=0).

    `shape, scale = weibull_fit(x)[:2]` gives the two parameters; the KS statistic and
    p-value come with them. Needs at least 3 strictly positive finite values.
    """
    x = _finite_1d(values, "values", min_size=3)
    if np.any(x <= 0.0):
        raise ValueError("values must be strictly positive for a Weibull fit with location 0")
    if np.ptp(x) == 0.0:
        raise ValueError("values are all equal; a Weibull shape cannot be fitted")
    shape, _loc, scale = _st.weibull_min.fit(x, floc=0.0)
    ks = _st.kstest(x, _st.weibull_min(shape, loc=0.0, scale=scale).cdf)
    return WeibullFit(float(shape), float(scale), float(ks.statistic), float(ks.pvalue), int(x.size))


# ----------------------------------------------------------------------------- bootstrap


class RatioCI(NamedTuple):
    """Ratio of means <upper>/<lower> and its bootstrap percentile interval."""

    ratio: float
    low: float
    high: float
    level: float
    n_upper: int
    n_lower: int


def bootstrap_ratio_ci(
    upper,
    lower,
    n_boot: int = 2000,
    seed: int | np.random.Generator = 0,
    level: float = 0.95,
    paired: bool = False,
) -> RatioCI:
    """Percentile bootstrap interval of the ratio of means mean(upper)/mean(lower).

    Parameters
    ----------
    upper, lower : 1-D arrays of finite values (e.g. KUBC and SUBC moduli, Pa). mean(lower)
        and every resampled mean of lower must be nonzero.
    n_boot : number of bootstrap resamples (>= 100).
    seed : int seed for numpy.random.default_rng, or a Generator (used as is, so a caller can
        thread one generator through many intervals reproducibly).
    level : two-sided coverage in (0, 1); the interval is the (1-level)/2 and (1+level)/2
        percentiles of the resampled ratios.
    paired : if True, upper[i] and lower[i] belong to the same realization and are resampled
        together (equal lengths required); otherwise the two samples are resampled
        independently.
    """
    u = _finite_1d(upper, "upper", min_size=1)
    lo = _finite_1d(lower, "lower", min_size=1)
    n_boot = int(n_boot)
    if n_boot < 100:
        raise ValueError(f"n_boot must be at least 100, got {n_boot}")
    level = float(level)
    if not (0.0 < level < 1.0):
        raise ValueError(f"level must lie in (0, 1), got {level}")
    if paired and u.size != lo.size:
        raise ValueError(f"paired=True needs upper and lower of equal length, got {u.size} and {lo.size}")
    if lo.mean() == 0.0:
        raise ValueError("mean of lower is zero; the ratio is undefined")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    iu = rng.integers(0, u.size, size=(n_boot, u.size))
    il = iu if paired else rng.integers(0, lo.size, size=(n_boot, lo.size))
    den = lo[il].mean(axis=1)
    if np.any(den == 0.0):
        raise ValueError("a resampled mean of lower is zero; the ratio is undefined")
    r = u[iu].mean(axis=1) / den
    q = np.quantile(r, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return RatioCI(float(u.mean() / lo.mean()), float(q[0]), float(q[1]), level, int(u.size), int(lo.size))
