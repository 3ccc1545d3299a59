"""Apparent moduli, upper/lower bound ratios, RVE size and the Hill-Mandel residual.

Dissertation ch. 2 (Hill condition eq. 2.14, hierarchy of bounds eqs. 2.20-2.26) and ch. 5
(ratios <upper>/<lower> of KUBC to SUBC apparent moduli against window size, Figs 5.2-5.7;
secant moduli give the Voigt/Reuss-type pair, tangent moduli the Taylor/Sachs-type pair).

The Voigt notation, the isotropic projections and the probe fits live in
:mod:`dem.elasticity` (the probes need them during the run); import them from there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np
import pandas as pd

from analysis.stats import bootstrap_ratio_ci
from dem.elasticity import tensor_array
from dem.measure import vector_rows

__all__ = [
    "bound_ratios",
    "RVESize",
    "rve_size",
    "HillMandel",
    "hill_mandel_residual",
]


# ----------------------------------------------------------------------------- ratios


def bound_ratios(
    table: pd.DataFrame,
    moduli: Sequence[str] = ("E", "G", "K"),
    by: Sequence[str] | None = None,
    boundary_col: str = "boundary",
    upper: str = "KUBC",
    lower: str = "SUBC",
    keep_col: str = "kept",
    window_col: str = "window",
    n_boot: int = 2000,
    seed: int = 0,
    level: float = 0.95,
) -> pd.DataFrame:
    """Ratios <upper>/<lower> of ensemble-mean moduli with bootstrap intervals, per group.

    Parameters
    ----------
    table : long table, one row per realization x boundary (x modulus kind), with columns
        `n` (grains per realization), `boundary_col` (values `upper`, `lower`), the moduli
        columns (Pa), optionally `kind` ("secant"/"tangent"), `confinement` (Pa), `keep_col`
        (bool, rows False are excluded: e.g. removed by the Grubbs filter) and `window_col`
        (window size, m).
    moduli : modulus columns to form ratios of.
    by : grouping columns; default "n" plus whichever of "confinement" and "kind" exist.
    n_boot, seed, level : bootstrap settings (analysis.stats.bootstrap_ratio_ci); one
        numpy Generator seeded with `seed` serves all groups in sorted order, so the table is
        reproducible. Upper and lower samples are resampled independently.

    Returns
    -------
    DataFrame, one row per group x modulus: the `by` columns, `modulus`, `ratio`, `ci_low`,
    `ci_high`, `level`, `n_upper`, `n_lower` and, if present in the input, `window` (mean
    window size of the group's rows). Secant ratios are the Voigt/Reuss-type pair, tangent
    ones the Taylor/Sachs-type pair (upper over lower in both cases).
    """
    if not isinstance(table, pd.DataFrame):
        raise ValueError("table must be a pandas DataFrame")
    if by is None:
        by = ["n"] + [c for c in ("confinement", "kind") if c in table.columns]
    by = list(by)
    need = by + [boundary_col] + list(moduli)
    missing = [c for c in need if c not in table.columns]
    if missing:
        raise ValueError(f"table lacks columns {missing}")
    t = table
    if keep_col in t.columns:
        t = t[t[keep_col].astype(bool)]
    labels = set(t[boundary_col].unique())
    if not {upper, lower} <= labels:
        raise ValueError(f"{boundary_col} must contain both {upper!r} and {lower!r}, found {sorted(map(str, labels))}")
    rng = np.random.default_rng(seed)
    rows = []
    for key, g in t.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        gu, gl = g[g[boundary_col] == upper], g[g[boundary_col] == lower]
        if len(gu) == 0 or len(gl) == 0:
            raise ValueError(f"group {dict(zip(by, key))} lacks {upper} or {lower} rows")
        for m in moduli:
            ci = bootstrap_ratio_ci(gu[m].to_numpy(float), gl[m].to_numpy(float), n_boot, rng, level)
            row = dict(zip(by, key))
            row.update(modulus=m, ratio=ci.ratio, ci_low=ci.low, ci_high=ci.high, level=level,
                       n_upper=ci.n_upper, n_lower=ci.n_lower)
            if window_col in g.columns:
                row["window"] = float(g[window_col].mean())
            rows.append(row)
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class RVESize:
    """RVE size from a ratio table.

    n : smallest n whose mean ratios are all within [1 - delta, 1 + delta] and stay so for
        every larger n in the table (point estimate); None if not reached.
    n_low, n_high : the same with the bootstrap intervals: n_low (optimistic) asks only that
        every interval touch the band, n_high (conservative) that every interval lie inside
        it. Together they are the interval of the RVE size. None if not reached.
    window, window_low, window_high : mean window sizes (m) at those n (None if unknown).
    delta : the tolerance used.
    """

    n: int | None
    n_low: int | None
    n_high: int | None
    window: float | None
    window_low: float | None
    window_high: float | None
    delta: float

    @property
    def reached(self) -> bool:
        return self.n is not None

    def __str__(self) -> str:
        if self.n is None:
            return "not reached"
        lo = "not reached" if self.n_low is None else str(self.n_low)
        hi = "not reached" if self.n_high is None else str(self.n_high)
        return f"n = {self.n} (interval {lo} .. {hi})"


def rve_size(ratio_table: pd.DataFrame, delta: float = 0.05) -> RVESize:
    """Smallest n at which all ratios (every modulus and kind in the table) are within 1 +/- delta.

    `ratio_table` is the output of `bound_ratios` for one confinement (filter it first; a
    table holding several confinements raises). A ratio below 1 - delta (lower bound above
    the upper one) does not count as converged. The criterion must hold at that n and at
    every larger n of the table, so a lucky dip of a noisy curve is not taken for the RVE.
    See RVESize for the three estimates returned.
    """
    delta = float(delta)
    if not delta > 0.0:
        raise ValueError(f"delta must be positive, got {delta}")
    need = ["n", "ratio", "ci_low", "ci_high"]
    missing = [c for c in need if c not in ratio_table.columns]
    if missing:
        raise ValueError(f"ratio_table lacks columns {missing}")
    if "confinement" in ratio_table.columns and ratio_table["confinement"].nunique() > 1:
        raise ValueError("ratio_table holds several confinements; pass one at a time")
    if len(ratio_table) == 0:
        raise ValueError("ratio_table is empty")
    lo_b, hi_b = 1.0 - delta, 1.0 + delta
    t = ratio_table.assign(
        _mean=ratio_table["ratio"].between(lo_b, hi_b),
        _touch=(ratio_table["ci_low"] <= hi_b) & (ratio_table["ci_high"] >= lo_b),
        _inside=(ratio_table["ci_low"] >= lo_b) & (ratio_table["ci_high"] <= hi_b),
    )
    per_n = t.groupby("n", sort=True)[["_mean", "_touch", "_inside"]].all()
    windows = t.groupby("n")["window"].mean() if "window" in t.columns else None

    def first_stable(col):
        ok = per_n[col].to_numpy()
        ns = per_n.index.to_numpy()
        # suffix-all: ok at this n and at every larger n
        stable = np.flip(np.logical_and.accumulate(np.flip(ok)))
        if not stable.any():
            return None
        return int(ns[np.argmax(stable)])

    def win(n):
        return None if (n is None or windows is None) else float(windows.loc[n])

    n, n_lo, n_hi = first_stable("_mean"), first_stable("_touch"), first_stable("_inside")
    return RVESize(n, n_lo, n_hi, win(n), win(n_lo), win(n_hi), delta)


# ----------------------------------------------------------------------------- Hill-Mandel


class HillMandel(NamedTuple):
    """Discrete Hill-Mandel check of one realization (eq. 2.14).

    boundary_work : (1/V) sum_q f_q . u_q  (Pa; the boundary form of <sigma : grad u>).
    macro_work : sigma_bar : H_bar  (Pa).
    fluctuation_work : (1/V) sum_q (f_q - sigma_bar A_q) . (u_q - H_bar x_q)  (Pa), the
        discrete left side of eq. 2.14.
    residual : |boundary_work - macro_work| / |macro_work| (dimensionless).
    """

    residual: float
    boundary_work: float
    macro_work: float
    fluctuation_work: float


def hill_mandel_residual(forces, displacements, positions, area, volume, stress=None,
                         displacement_gradient=None) -> HillMandel:
    """Hill-Mandel residual of a realization from boundary sums.

    Parameters
    ----------
    forces : (Q, 3) external forces f_q on the boundary grains, N (for the incremental Hill
        condition of a probe: their increments over the probe).
    displacements : (Q, 3) displacements u_q of the same boundary points, m.
    positions : (Q, 3) boundary points x_q, m, in the configuration of `area` and `volume`
        (the probe's start for small increments).
    area : (Q, 3) outward area vectors A_q, m^2 (sum A_q = 0 for a closed surface).
    volume : enclosed volume V, m^3.
    stress : (3, 3) sigma_bar, Pa; default the Love-Weber sum (1/V) sum f_q (x) x_q (eq. 4.48).
    displacement_gradient : (3, 3) H_bar = F - I; default (1/V) sum u_q (x) A_q.

    With both defaults and a closed surface (sum A = 0, sum x (x) A = V I) the identity
    boundary_work - macro_work = fluctuation_work holds exactly, and uniform traction
    (f_q = sigma A_q) or uniform displacement (u_q = H x_q) data give a zero residual. Passing
    independently measured sigma_bar (contact average) and F (ancillary grid) makes the
    residual a test of those measures against the boundary work.
    Raises ValueError when macro_work is zero (the relative residual is undefined).
    """
    # one (Q, 3) check for boundary arrays: the measures module's (pure numpy, no LAMMPS)
    f = vector_rows(forces, "forces")
    u = vector_rows(displacements, "displacements", f.shape[0])
    x = vector_rows(positions, "positions", f.shape[0])
    A = vector_rows(area, "area", f.shape[0])
    V = float(volume)
    if not (np.isfinite(V) and V > 0.0):
        raise ValueError(f"volume must be positive and finite, got {volume}")
    sig = f.T @ x / V if stress is None else _one_tensor(stress, "stress")
    H = u.T @ A / V if displacement_gradient is None else _one_tensor(displacement_gradient, "displacement_gradient")
    w_b = float(np.einsum("qi,qi->", f, u) / V)
    w_m = float(np.einsum("ij,ij->", sig, H))
    fluct = float(np.einsum("qi,qi->", f - A @ sig.T, u - x @ H.T) / V)
    # sigma:H can vanish (or be round-off) while both tensors are not zero, e.g. a purely
    # deviatoric stress with a purely volumetric strain: the relative residual is undefined.
    if abs(w_m) <= 1e-12 * np.linalg.norm(sig) * np.linalg.norm(H) or w_m == 0.0:
        raise ValueError("sigma_bar : H_bar is zero; the relative Hill-Mandel residual is undefined")
    return HillMandel(abs(w_b - w_m) / abs(w_m), w_b, w_m, fluct)


def _one_tensor(a, name: str) -> np.ndarray:
    t = tensor_array(a, name)
    if t.shape != (3, 3):
        raise ValueError(f"{name} must have shape (3, 3), got {t.shape}")
    return t
