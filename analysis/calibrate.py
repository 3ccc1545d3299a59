"""Genetic-algorithm calibration of the simple HEP model to DEM ensemble curves (pymoo 0.6.2).

Dissertation ch. 3 "Mathematical Optimization Algorithms" (SOGA, MOGA) and ch. 6 (Tables
6.1-6.3, Figs 6.9-6.22).

Curve tables (pandas DataFrames, rows in path order, SI units; every stress a compression-
positive scalar, :mod:`dem.measure`):

* isotropic: ``volumetric_strain`` [-] = 1 - V/V0 from the state that plays rho0 (so
  ``mu = eps_v/(1 - eps_v)``), ``mean_stress_Pa`` [Pa]; unload-reload cycles are simply rows
  where the strain goes back; optional ``realization`` (int) for per-realization tables;
  optional ``reference_mean_stress_Pa`` (one value per curve): the strains are measured from
  a confined state at that pressure instead of from rho0, as DEM curves are (their V0 is the
  realization confined at sigma_c); the HEP element is then first loaded on its own virgin
  curve to that pressure and driven from there (:func:`analysis.hep.compression_from_reference`);
* CTC: ``confinement_Pa`` [Pa], ``axial_strain`` [-] = 1 - L/L_conf from the start of axial
  loading, ``q_Pa`` [Pa] = sigma_a - sigma_r; optional ``volumetric_strain`` (not used by the
  loss: the HEP model cannot dilate) and ``realization``.

Loss (the "relative error" of ch. 6), for a curve with responses y_k on its own strain
points and the HEP response h_k driven through the same strain points:

    L = sqrt( sum_k (h_k - y_k)^2 ) / sqrt( sum_k y_k^2 )      (relative L2 norm)

with y = mean stress for isotropic curves (HEP driven by the curve's volumetric strain) and
y = q for CTC curves (HEP driven by the curve's axial strain at constant lateral stress).
Inadmissible parameter sets get ``PENALTY * (1 + violation)``, larger than any admissible
loss of interest; non-finite losses of admissible sets are replaced by the penalty and
counted (``n_nonfinite`` in the outputs), never passed on as NaN.

GA settings (the ``settings`` dict of the run_* functions; defaults in brackets):
``pop_size`` [60], ``n_gen`` [100], ``seed`` [0], ``ftol`` [1e-8], ``period`` [30],
``n_workers`` [1; 0 = every core this process may run on], ``polish`` [True], ``polish_starts`` [5],
``log_scale`` [True: geometric scaling of variables whose bounds share one sign],
``parameters`` [the step's names], ``bounds`` [{name: [lo, hi]} in SI, default from
:func:`default_bounds`]; bulk only:
``sweep_pairs`` [the five pairs of Figs 6.9-6.13], ``sweep_points`` [21], ``sweep_ga``
[True], ``sweep_pop_size`` [20], ``sweep_n_gen`` [20]; MOGA: ``moga_pop_size`` [40],
``moga_n_gen`` [40]; per realization: ``realization_pop_size`` [24],
``realization_n_gen`` [30]; library/synthetic curves: ``cycle_pressures_Pa``,
``final_pressure_Pa``, ``points_per_leg``, ``confinements_Pa``, ``max_axial_strain``,
``n_axial``, ``n_realizations``, ``scatter``, ``truth_factors``.

Parallel evaluation: the isotropic loss of a whole population is one vectorized call
(parameters batched along the last axis), which beats a process pool on this workload, so
``n_workers`` = 1 is the default; with ``n_workers`` > 1 each generation is split into that
many chunks evaluated by a multiprocessing pool (worth it for the CTC losses), and the
per-realization step runs realizations in parallel.  On one worker the CTC driver's cost is
per path step rather than per member, so members are batched further: the confinements of
one MOGA evaluation run as one batch (:func:`ctc_responses`), and the per-confinement
deviatoric GAs advance side by side with all their new members in one batch
(:func:`_run_soga_together`); a member's loss is the same whatever batch it is in.

Progress: every GA generation prints one line (generation, evaluations, best loss per
objective, seconds since the previous line) to stdout, which the workflow sends to the
rule's log.

Termination: SOGA/GA stops after ``n_gen`` generations or earlier when the best objective
changes by less than ``ftol`` over ``period`` generations (pymoo
DefaultSingleObjectiveTermination); NSGA-II runs ``moga_n_gen`` generations
(DefaultMultiObjectiveTermination with that cap and ``ftol``/``period``).  With ``polish``
the best ``polish_starts`` members of the final population are refined by bounded least
squares (scipy ``least_squares``, trust region reflective, tolerances 1e-10, at most 30
evaluations per variable) on the residual vector whose norm is L; a refined point is kept
only if its loss is lower (isotropic fits only).  Variables are normalized to [0, 1] inside their bounds.  Seeds are fixed:
the GA seed is ``seed``; pair sweeps use ``seed + 1 + i``; confinement j uses ``seed + j``;
realization r uses ``seed + r``.

NSGA-II compromise rule: every objective is normalized over the final front,
``(f - f_min)/(f_max - f_min)`` (0 where the range is 0), and the front member with the
smallest Euclidean distance to the ideal point (all zeros) is chosen; ties go to the lower
index.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd
import yaml
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.core.callback import Callback
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from pymoo.termination.default import DefaultMultiObjectiveTermination, DefaultSingleObjectiveTermination
from scipy.optimize import least_squares

from analysis import hep
from dem.tables import write_table
from dem.state import atomic_path

__all__ = [
    "PENALTY",
    "ISO_COLUMNS",
    "CTC_COLUMNS",
    "DEFAULT_SWEEP_PAIRS",
    "default_bounds",
    "synthetic_curves",
    "reference_pressure",
    "curve_compressions",
    "isotropic_model_pressure",
    "isotropic_loss",
    "ctc_loss",
    "is_non_dominated",
    "compromise_index",
    "calibrate_bulk",
    "parameter_sweep",
    "calibrate_deviatoric",
    "calibrate_moga",
    "calibrate_realizations",
    "write_realization_csv",
    "run_library_curves",
    "run_bulk_calibration",
    "run_deviatoric_calibration",
    "run_moga_calibration",
    "run_realization_calibration",
]

#: Loss given to inadmissible parameter sets (relative errors of sensible fits are O(1) or less).
PENALTY = 1.0e3
ISO_COLUMNS = ("volumetric_strain", "mean_stress_Pa")
CTC_COLUMNS = ("confinement_Pa", "axial_strain", "q_Pa")
#: Pairs of Figs 6.9-6.13 (Fig 6.13 repeats ASUB0/ASUB1 in the source; ASUB2/ASUBC is swept instead).
DEFAULT_SWEEP_PAIRS = (("PSUB1", "PSUB2"), ("PSUB2", "PSUBC"), ("USUB2", "USUBC"),
                       ("ASUB0", "ASUB1"), ("ASUB2", "ASUBC"))

_DEFAULTS = dict(pop_size=60, n_gen=100, seed=0, ftol=1e-8, period=30, n_workers=1, polish=True,
                 polish_starts=5, log_scale=True,
                 sweep_points=21, sweep_ga=True, sweep_pop_size=20, sweep_n_gen=20,
                 moga_pop_size=40, moga_n_gen=40, realization_pop_size=24, realization_n_gen=30)


def _setting(settings: Mapping[str, Any] | None, key: str):
    settings = settings or {}
    return settings.get(key, _DEFAULTS.get(key))


# ----------------------------------------------------------------------------- curves


def _check_columns(curves: pd.DataFrame, columns: Sequence[str], name: str = "curves") -> None:
    if not isinstance(curves, pd.DataFrame):
        raise ValueError(f"{name} must be a pandas DataFrame")
    missing = [c for c in columns if c not in curves.columns]
    if missing:
        raise ValueError(f"{name} lacks columns {missing}; required: {list(columns)}")
    if len(curves) < 2:
        raise ValueError(f"{name} needs at least 2 rows")
    vals = curves[list(columns)].to_numpy(float)
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"{name} columns {list(columns)} must be finite")


def default_bounds(library: hep.HEPParams, names: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Search bounds [SI] around the library fit: moduli and pressures within a factor 4,
    PSUB1 in [0, 0.1 PSUBC] when its library value is 0, compressions (USUB2, USUBC) within
    +-50 % (capped at 0.95), Poisson's ratio in [0.05, 0.45], B0 within a factor 20 (negative),
    SHRMAX in [1e-3, 1] times the library value, the maximum yield stress within a factor 4.
    """
    out = {}
    for nm in names:
        fname = hep.SOURCE_NAMES.get(nm)
        if fname is None:
            raise ValueError(f"names: {nm!r} is not one of {sorted(hep.SOURCE_NAMES)}")
        v = float(getattr(library, fname))
        if nm in ("USUB2", "USUBC"):
            out[nm] = (0.5 * v, min(1.5 * v, 0.95))
        elif nm == "VCURL":
            out[nm] = (0.05, 0.45)
        elif nm == "BSUB0":
            out[nm] = (20.0 * v, v / 20.0) if v < 0 else (-1e-7, 0.0)
        elif nm == "SHRMAX":
            out[nm] = (1e-3 * v, v)
        elif v == 0.0:
            out[nm] = (0.0, 0.1 * float(library.P_c))
        else:
            out[nm] = (v / 4.0, 4.0 * v)
    return out


def _bounds(library, names, settings):
    b = default_bounds(library, names)
    given = (settings or {}).get("bounds") or {}
    for nm, lohi in given.items():
        if nm not in names:
            continue
        lo, hi = (float(x) for x in lohi)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"settings['bounds'][{nm!r}] must be [lo, hi] with lo < hi, got {lohi}")
        b[nm] = (lo, hi)
    lo = np.array([b[n][0] for n in names])
    hi = np.array([b[n][1] for n in names])
    return lo, hi


def synthetic_curves(params: hep.HEPParams, kind: str = "isotropic", *,
                     cycle_pressures_Pa=(5e6, 20e6, 50e6, 100e6, 200e6, 400e6),
                     final_pressure_Pa: float | None = None, points_per_leg: int = 30,
                     confinements_Pa=(5e6, 20e6, 50e6, 100e6, 200e6, 400e6),
                     max_axial_strain: float = 0.1, n_axial: int = 41,
                     n_realizations: int = 0, scatter: float = 0.0, noise: float = 0.0,
                     seed: int = 0) -> pd.DataFrame:
    """Curve table made by the HEP model itself from known ``params`` (stand-in for DEM curves).

    ``kind`` "isotropic": the :func:`analysis.hep.isotropic_path` strain sequence with its
    pressures; "ctc": one CTC curve per confinement on ``n_axial`` axial strains in
    [0, ``max_axial_strain``].  With ``n_realizations`` > 0 each realization r gets bulk
    constants multiplied by independent lognormal factors exp(scatter N(0,1)) (redrawn until
    admissible) and a ``realization`` column; ``noise`` adds relative Gaussian noise to the
    response.  Returns the DataFrame in the format of the module docstring.
    """
    if kind not in ("isotropic", "ctc"):
        raise ValueError(f"kind must be 'isotropic' or 'ctc', got {kind!r}")
    if scatter < 0 or noise < 0:
        raise ValueError("scatter and noise must be >= 0")
    rng = np.random.default_rng(seed)
    sets = [(None, params)]
    if n_realizations > 0:
        sets = []
        for r in range(int(n_realizations)):
            for _ in range(1000):
                f = np.exp(scatter * rng.standard_normal(len(hep.BULK_NAMES)))
                vals = {nm: float(getattr(params, hep.SOURCE_NAMES[nm])) * fi
                        for nm, fi in zip(hep.BULK_NAMES, f)}
                cand = params.replace(**{hep.SOURCE_NAMES[k]: v for k, v in vals.items()})
                if float(hep.constraint_violation(cand)) == 0.0:
                    break
            else:
                raise ValueError("scatter too large: no admissible realization drawn in 1000 tries")
            sets.append((r, cand))
    frames = []
    for r, p in sets:
        if kind == "isotropic":
            path = hep.isotropic_path(p, cycle_pressures_Pa, final_pressure_Pa, points_per_leg=points_per_leg)
            out = hep.single_element(p, path)
            y = out["p"] * (1.0 + noise * rng.standard_normal(out["p"].shape))
            df = pd.DataFrame({"volumetric_strain": out["volumetric_strain"], "mean_stress_Pa": y})
        else:
            parts = []
            ea = np.linspace(0.0, max_axial_strain, n_axial)
            for c in confinements_Pa:
                out = hep.single_element(p, hep.ctc_path(p, float(c), ea))
                sl = slice(out["q"].shape[0] - ea.size, None)
                q = out["q"][sl] * (1.0 + noise * rng.standard_normal(ea.size))
                parts.append(pd.DataFrame({"confinement_Pa": float(c), "axial_strain": out["axial_strain"][sl],
                                           "q_Pa": q, "volumetric_strain": out["relative_volumetric_strain"][sl]}))
            df = pd.concat(parts, ignore_index=True)
        if r is not None:
            df.insert(0, "realization", r)
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


# ----------------------------------------------------------------------------- losses


def _rel_l2(h: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Relative L2 error along axis 0; h (T, n) or (T,), y (T,)."""
    yy = y.reshape((-1,) + (1,) * (h.ndim - 1))
    num = np.sqrt(np.sum((h - yy) ** 2, axis=0))
    den = math.sqrt(float(np.sum(y * y)))
    if den == 0.0:
        raise ValueError("curve response is identically zero; the relative error is undefined")
    return num / den


def reference_pressure(curves: pd.DataFrame) -> float:
    """Pressure [Pa] of the state an isotropic curve's strains are measured from.

    DEM curves start at the confined state (``volumetric_strain`` 0 at sigma_c, whose density
    relative to the unconfined rho0 is unknown) and carry it in the constant column
    ``reference_mean_stress_Pa``; curves without it are measured from rho0 (0 Pa).
    """
    if "reference_mean_stress_Pa" not in curves.columns:
        return 0.0
    ref = curves["reference_mean_stress_Pa"].to_numpy(float)
    if ref.size == 0 or not np.all(np.isfinite(ref)) or np.any(ref < 0) or np.ptp(ref) > 1e-9 * max(abs(ref[0]), 1.0):
        raise ValueError("curves['reference_mean_stress_Pa'] must be one finite pressure >= 0 for the whole curve")
    return float(ref[0])


def curve_compressions(curves: pd.DataFrame) -> np.ndarray:
    """Compressions mu = eps_v / (1 - eps_v) of an isotropic curve's ``volumetric_strain`` (T,)."""
    ev = curves["volumetric_strain"].to_numpy(float)
    if np.any(ev >= 1.0):
        raise ValueError("curves['volumetric_strain'] must be < 1")
    return ev / (1.0 - ev)


def isotropic_model_pressure(params: hep.HEPParams, curves: pd.DataFrame) -> np.ndarray:
    """HEP pressure [Pa] driven through an isotropic curve's strain points, from the curve's
    reference state (:func:`reference_pressure`); (T,) or (T, n) for a batch."""
    P, _ = hep.isotropic_response(params, curve_compressions(curves),
                                  reference_pressure_Pa=reference_pressure(curves))
    return P


def isotropic_loss(params: hep.HEPParams, curves: pd.DataFrame) -> np.ndarray:
    """Relative L2 error of the mean stress along one isotropic curve (scalar or (n,))."""
    _check_columns(curves, ISO_COLUMNS)
    return _rel_l2(isotropic_model_pressure(params, curves), curves["mean_stress_Pa"].to_numpy(float))


def _ctc_groups(curves: pd.DataFrame):
    _check_columns(curves, CTC_COLUMNS)
    out = []
    for c, g in curves.groupby("confinement_Pa", sort=True):
        ea = g["axial_strain"].to_numpy(float)
        if np.any(ea < 0) or np.any(ea >= 1) or np.any(np.diff(ea) < 0):
            raise ValueError("curves['axial_strain'] must be non-decreasing in [0, 1) per confinement")
        out.append((float(c), ea, g["q_Pa"].to_numpy(float)))
    return out


def ctc_responses(params: hep.HEPParams, groups) -> list[dict]:
    """Single-element CTC response of ``params`` at each (confinement_Pa, axial strains, ...)
    of ``groups``.  A batch at confinements of one curve length is driven as one batch of
    n * len(groups) members (the driver's cost is per step, not per member, at GA sizes);
    each member's response is the one it gets alone."""
    n = params.batch_size
    paths = [hep.ctc_path(params, c, ea) for c, ea, *_ in groups]
    if n is None or len(groups) < 2 or len({p.stretch.shape[0] for p in paths}) > 1:
        return [hep.single_element(params, p) for p in paths]
    out = hep.single_element(hep.repeat_batch(params, len(groups)), hep.stack_paths(paths, n))
    # contiguous copies: each block then sums in the order of its own call
    return [{k: np.ascontiguousarray(v[..., j * n:(j + 1) * n]) for k, v in out.items()} for j in range(len(groups))]


def ctc_loss(params: hep.HEPParams, curves: pd.DataFrame) -> np.ndarray:
    """Relative L2 error of q per confinement; shape (n_confinements,) or (n_confinements, n)."""
    res = []
    groups = _ctc_groups(curves)
    for (c, ea, q), out in zip(groups, ctc_responses(params, groups)):
        qh = out["q"][-ea.size:]
        L = _rel_l2(qh, q)
        conv = out["converged"][-ea.size:].all(axis=0)
        res.append(np.where(conv, L, np.inf))
    return np.stack(res)


def _deviatoric_violation(batch: hep.HEPParams) -> np.ndarray:
    f = lambda n: np.asarray(getattr(batch, n), float)  # noqa: E731
    v = (np.maximum(f("Y_0") - f("A"), 0) / (np.abs(f("A")) + 1.0) + np.maximum(f("B_0"), 0) * 1e9
         + np.maximum(-f("nu_load"), 0) + np.maximum(f("nu_load") - 0.499, 0)
         + (f("G_max") <= 0))
    return np.asarray(v, float)


class _Objective:
    """Picklable batch objective: normalized X (n, k) -> F (n, m)."""

    def __init__(self, base, names, lo, hi, kind, curves, n_obj, log_scale=True):
        self.base, self.names, self.lo, self.hi = base, list(names), np.asarray(lo, float), np.asarray(hi, float)
        self.kind, self.curves, self.n_obj = kind, curves, n_obj
        # geometric scaling where both bounds have one sign (moduli, pressures, B0)
        self.log = np.asarray([bool(log_scale) and l * h > 0 for l, h in zip(self.lo, self.hi)])

    def values(self, X):
        X = np.clip(np.atleast_2d(X), 0.0, 1.0)
        lin = self.lo + X * (self.hi - self.lo)
        with np.errstate(divide="ignore", invalid="ignore"):
            geo = np.sign(self.lo) * np.abs(self.lo) * np.abs(self.hi / self.lo) ** X
        return np.where(self.log, geo, lin)

    def normalized(self, values):
        """Inverse of :meth:`values` for one parameter vector (SI) -> [0, 1]^k."""
        v = np.asarray(values, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            geo = np.log(v / self.lo) / np.log(self.hi / self.lo)
        lin = (v - self.lo) / (self.hi - self.lo)
        return np.clip(np.where(self.log, geo, lin), 0.0, 1.0)

    def _losses(self, V):
        sub = hep.stack_params(self.base, {nm: V[:, i] for i, nm in enumerate(self.names)})
        with np.errstate(all="ignore"):
            if self.kind == "isotropic":
                return np.asarray(isotropic_loss(sub, self.curves)).reshape(-1, 1)
            L = ctc_loss(sub, self.curves)              # (m, n)
            return L.T if self.n_obj > 1 else np.sqrt(np.mean(L.T ** 2, axis=1, keepdims=True))

    def admissible(self, X):
        """(V, violation, indices of admissible rows) of normalized X (n, k)."""
        V = self.values(X)
        n = V.shape[0]
        batch = hep.stack_params(self.base, {nm: V[:, i] for i, nm in enumerate(self.names)})
        viol = hep.constraint_violation(batch) + _deviatoric_violation(batch)
        viol = np.broadcast_to(viol, (n,)).copy()
        return V, viol, np.flatnonzero(viol == 0)

    def __call__(self, X, losses=None):
        """F (n, n_obj); ``losses``: the losses of the admissible rows when the caller has
        them already (:func:`_ctc_losses_together`)."""
        V, viol, good = self.admissible(X)
        n = V.shape[0]
        F = np.full((n, self.n_obj), np.nan)
        if good.size and losses is not None:
            F[good] = losses
        elif good.size:
            try:
                F[good] = self._losses(V[good])
            except FloatingPointError:
                # a member drove the model to a non-finite state: evaluate one by one, so
                # only that member gets the penalty (counted below as non-finite)
                for g in good:
                    try:
                        F[g] = self._losses(V[g:g + 1])[0]
                    except FloatingPointError:
                        F[g] = np.nan
        bad = ~np.isfinite(F)
        F[bad] = (PENALTY * (1.0 + np.minimum(viol, 1e6)))[:, None].repeat(self.n_obj, 1)[bad]
        self.n_nonfinite = int(np.sum(bad.any(axis=1) & (viol == 0)))
        return F


def _ctc_losses_together(objectives: list[_Objective], Xs: list[np.ndarray]) -> list[np.ndarray] | None:
    """Losses of the admissible rows of each X for its single-confinement CTC objective, all
    members driven as one batch (each member's loss is the one it gets alone); None where the
    objectives do not allow it (other kinds, curve lengths, or a member that goes non-finite:
    the caller then evaluates each objective on its own)."""
    if any(o.kind != "ctc" or o.n_obj != 1 for o in objectives):
        return None
    groups = [_ctc_groups(o.curves) for o in objectives]
    if any(len(g) != 1 for g in groups) or len({g[0][1].size for g in groups}) != 1:
        return None
    blocks = []
    for o, X in zip(objectives, Xs):
        V, _, good = o.admissible(X)
        blocks.append(V[good])
    sizes = [b.shape[0] for b in blocks]
    if min(sizes) == 0:
        return None
    base, names = objectives[0].base, objectives[0].names
    if any(o.base is not base or o.names != names for o in objectives):
        return None
    subs = [hep.stack_params(base, {nm: b[:, i] for i, nm in enumerate(names)}) for b in blocks]
    paths = [hep.ctc_path(sub, g[0][0], g[0][1]) for sub, g in zip(subs, groups)]
    if len({p.stretch.shape[0] for p in paths}) != 1:
        return None
    V_all = np.concatenate(blocks)
    batch = hep.stack_params(base, {nm: V_all[:, i] for i, nm in enumerate(names)})
    try:
        with np.errstate(all="ignore"):
            out = hep.single_element(batch, hep.stack_blocks(paths, sizes))
    except FloatingPointError:
        return None
    losses, start = [], 0
    for (c, ea, q), n in zip((g[0] for g in groups), sizes):
        block = {k: np.ascontiguousarray(out[k][..., start:start + n]) for k in ("q", "converged")}
        start += n
        with np.errstate(all="ignore"):
            L = np.stack([np.where(block["converged"][-ea.size:].all(axis=0), _rel_l2(block["q"][-ea.size:], q), np.inf)])
            losses.append(np.sqrt(np.mean(L.T ** 2, axis=1, keepdims=True)))
    return losses


class _BatchProblem(Problem):
    def __init__(self, objective: _Objective, pool=None, n_workers=1):
        super().__init__(n_var=len(objective.names), n_obj=objective.n_obj, xl=0.0, xu=1.0)
        self.objective, self.pool, self.n_workers = objective, pool, n_workers
        self.n_nonfinite = 0
        self.ready = None   # {row bytes: F row} evaluated beforehand (_run_soga_together)

    def _evaluate(self, X, out, *args, **kwargs):
        if self.ready is not None and all(x.tobytes() in self.ready for x in X):
            out["F"] = np.array([self.ready[x.tobytes()] for x in X])
            return
        if self.pool is not None and X.shape[0] >= 2 * self.n_workers:
            F = np.vstack(self.pool.map(self.objective, np.array_split(X, self.n_workers)))
        else:
            F = self.objective(X)
            self.n_nonfinite += self.objective.n_nonfinite
        out["F"] = F


class _History(Callback):
    """Per-generation record (generation, n_eval, best_loss, mean_loss) and one progress line
    per generation on stdout (the rule's log): generation, evaluations so far, best loss (per
    objective for NSGA-II) and the seconds the generation took."""

    def __init__(self, label: str = "GA"):
        super().__init__()
        self.rows = []
        self.label = label
        self._last = time.perf_counter()

    def notify(self, algorithm):
        F = algorithm.pop.get("F")
        self.rows.append({"generation": algorithm.n_gen, "n_eval": algorithm.evaluator.n_eval,
                          "best_loss": float(np.min(F[:, 0])) if F.shape[1] == 1 else float("nan"),
                          "mean_loss": float(np.mean(F[:, 0])) if F.shape[1] == 1 else float("nan")})
        now = time.perf_counter()
        best = " / ".join(f"{v:.4e}" for v in np.min(F, axis=0))
        print(f"[hep {self.label}] generation {algorithm.n_gen}: {algorithm.evaluator.n_eval} evaluations, "
              f"best loss {best}, {now - self._last:.2f} s/generation", flush=True)
        self._last = now


def worker_count(settings) -> int:
    """Processes a GA step evaluates its population with: ``settings['n_workers']``, or with 0
    every core this process may run on (its CPU affinity: what SLURM or taskset gave the job)."""
    n = int(_setting(settings, "n_workers"))
    if n < 0:
        raise ValueError(f"settings['n_workers'] must be >= 0, got {n}")
    if n == 0:  # the cores this process may run on (a SLURM or taskset binding), not the node's
        return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return n


@contextmanager
def _worker_pool(n_workers):
    """A process pool of n_workers (None for one worker), closed and joined on exit."""
    if n_workers <= 1:
        yield None
        return
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
    pool = ctx.Pool(n_workers)
    try:
        yield pool
    finally:
        pool.close()
        pool.join()


def _ctc_fit_table(curves: pd.DataFrame, params_at) -> pd.DataFrame:
    """Curve and HEP response of every confinement: columns confinement_Pa, axial_strain, q_Pa,
    q_fit_Pa; ``params_at(confinement_Pa)`` gives the parameter set driven at that confinement."""
    fits = []
    for c, ea, q in _ctc_groups(curves):
        p = params_at(c)
        out = hep.single_element(p, hep.ctc_path(p, c, ea))
        fits.append(pd.DataFrame({"confinement_Pa": c, "axial_strain": ea, "q_Pa": q, "q_fit_Pa": out["q"][-ea.size:]}))
    return pd.concat(fits, ignore_index=True)


def _initial_population(pop_size, n_var, seed, x0=None):
    if pop_size < 4:
        raise ValueError(f"pop_size must be >= 4, got {pop_size}")
    rng = np.random.default_rng(seed)
    # Latin hypercube: one point per stratum in every variable
    X = (rng.permuted(np.tile(np.arange(pop_size), (n_var, 1)), axis=1).T + rng.random((pop_size, n_var))) / pop_size
    if x0 is not None:
        X[0] = np.clip(x0, 0.0, 1.0)
    return X


def _run_soga(objective: _Objective, settings, *, x0=None, pop_key="pop_size", gen_key="n_gen", seed=None,
              pool=None, n_workers=1, label="SOGA"):
    pop_size, n_gen = int(_setting(settings, pop_key)), int(_setting(settings, gen_key))
    if n_gen < 1:
        raise ValueError(f"settings[{gen_key!r}] must be >= 1, got {n_gen}")
    seed = int(_setting(settings, "seed")) if seed is None else int(seed)
    problem = _BatchProblem(objective, pool, n_workers)
    algo = GA(pop_size=pop_size, sampling=_initial_population(pop_size, problem.n_var, seed, x0),
              eliminate_duplicates=True)
    term = DefaultSingleObjectiveTermination(ftol=float(_setting(settings, "ftol")),
                                             period=int(_setting(settings, "period")), n_max_gen=n_gen)
    hist = _History(label)
    res = minimize(problem, algo, term, seed=seed, callback=hist, verbose=False)
    x = np.atleast_2d(res.X)[0]
    f = float(np.atleast_1d(res.F)[0])
    pop = res.pop
    order = np.argsort(pop.get("F")[:, 0])
    finalists = pop.get("X")[order]
    return x, f, pd.DataFrame(hist.rows), problem.n_nonfinite, finalists


def _run_soga_together(objectives: list[_Objective], settings, *, x0s, seeds, labels):
    """Several SOGA runs (one per objective, each its own GA, seed and termination) advanced
    generation by generation side by side, the new members of all of them evaluated as one
    batch (:func:`_ctc_losses_together`).  Each run is the one :func:`_run_soga` makes alone
    (a pymoo algorithm draws from its own generator; a member's loss does not depend on the
    batch it is evaluated in).  Returns the list of :func:`_run_soga` results."""
    pop_size, n_gen = int(_setting(settings, "pop_size")), int(_setting(settings, "n_gen"))
    if n_gen < 1:
        raise ValueError(f"settings['n_gen'] must be >= 1, got {n_gen}")
    runs = []
    for obj, x0, seed, label in zip(objectives, x0s, seeds, labels):
        problem = _BatchProblem(obj)
        algo = GA(pop_size=pop_size, sampling=_initial_population(pop_size, problem.n_var, seed, x0),
                  eliminate_duplicates=True)
        term = DefaultSingleObjectiveTermination(ftol=float(_setting(settings, "ftol")),
                                                 period=int(_setting(settings, "period")), n_max_gen=n_gen)
        hist = _History(label)
        algo.setup(problem, termination=term, seed=int(seed), callback=hist, verbose=False)
        runs.append((problem, algo, hist))
    while True:
        active = [r for r in runs if r[1].has_next()]
        if not active:
            break
        # the steps of pymoo's Algorithm.next, interleaved: infill, evaluate, advance
        infills = [algo.infill() for _, algo, _ in active]
        todo = [(r, pop) for r, pop in zip(active, infills) if pop is not None]
        losses = _ctc_losses_together([r[0].objective for r, _ in todo], [pop.get("X") for _, pop in todo]) \
            if len(todo) > 1 else None
        for k, ((problem, algo, _), pop) in enumerate(todo):
            if losses is not None:
                X = pop.get("X")
                F = problem.objective(X, losses=losses[k])
                problem.n_nonfinite += problem.objective.n_nonfinite
                problem.ready = {x.tobytes(): f for x, f in zip(X, F)}
            algo.evaluator.eval(problem, pop, algorithm=algo)
            problem.ready = None
            algo.advance(infills=pop)
        for (problem, algo, _), pop in zip(active, infills):
            if pop is None:
                algo.advance()
    results = []
    for problem, algo, hist in runs:
        res = algo.result()
        x = np.atleast_2d(res.X)[0]
        f = float(np.atleast_1d(res.F)[0])
        order = np.argsort(res.pop.get("F")[:, 0])
        results.append((x, f, pd.DataFrame(hist.rows), problem.n_nonfinite, res.pop.get("X")[order]))
    return results


def _polish_iso(objective: _Objective, x, f, max_nfev_per_var: int = 30):
    """Bounded least-squares refinement of an isotropic fit; keeps the better point.

    The finite-difference Jacobian is evaluated as one batch of k + 1 parameter sets.
    """
    y = objective.curves["mean_stress_Pa"].to_numpy(float)
    norm = math.sqrt(float(np.sum(y * y)))
    pen = PENALTY / math.sqrt(y.size)

    def batch_resid(Xn):
        V = objective.values(Xn)
        batch = hep.stack_params(objective.base, {nm: V[:, i] for i, nm in enumerate(objective.names)})
        bad = np.broadcast_to(hep.constraint_violation(batch) > 0, (V.shape[0],))
        with np.errstate(all="ignore"):
            P = isotropic_model_pressure(batch, objective.curves)
        R = ((P - y[:, None]) / norm).T
        R[bad] = pen
        return np.where(np.isfinite(R), R, pen)

    def resid(xv):
        return batch_resid(xv[None])[0]

    def jac(xv):
        k = xv.size
        h = np.where(xv + 1e-7 <= 1.0, 1e-7, -1e-7)
        Xs = np.vstack([xv[None], xv[None] + np.diag(h)])
        R = batch_resid(Xs)
        return ((R[1:] - R[0]) / h[:, None]).T.reshape(y.size, k)

    try:
        sol = least_squares(resid, np.clip(x, 0, 1), jac=jac, bounds=(0.0, 1.0), method="trf", x_scale=1.0,
                            xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=max_nfev_per_var * len(x))
    except ValueError:
        return x, f
    f2 = float(objective(sol.x[None])[0, 0])
    return (sol.x, f2) if f2 < f else (x, f)


def _params_from(objective: _Objective, x) -> hep.HEPParams:
    V = objective.values(x)[0]
    return objective.base.replace(**{hep.SOURCE_NAMES[nm]: float(V[i]) for i, nm in enumerate(objective.names)})


# ----------------------------------------------------------------------------- bulk


def calibrate_bulk(curves: pd.DataFrame, start: hep.HEPParams, settings: Mapping[str, Any] | None = None,
                   pool=None, label: str = "bulk") -> dict[str, Any]:
    """SOGA on the bulk constants (default all nine, Table 6.2) against one isotropic curve.

    The library/start values seed the first individual.  Returns ``params`` (HEPParams),
    ``loss``, ``loss_start``, ``history`` (DataFrame: generation, n_eval, best_loss,
    mean_loss), ``names``, ``bounds`` ((lo, hi) arrays, SI), ``n_nonfinite``.
    """
    _check_columns(curves, ISO_COLUMNS)
    names = list(_setting(settings, "parameters") or hep.BULK_NAMES)
    for nm in names:
        if nm not in hep.BULK_NAMES:
            raise ValueError(f"settings['parameters']: {nm!r} is not a bulk name {hep.BULK_NAMES}")
    lo, hi = _bounds(start, names, settings)
    obj = _Objective(start, names, lo, hi, "isotropic", curves.reset_index(drop=True), 1,
                     log_scale=bool(_setting(settings, "log_scale")))
    x0 = obj.normalized([float(getattr(start, hep.SOURCE_NAMES[n])) for n in names])
    f_start = float(obj(x0[None])[0, 0])
    nw = worker_count(settings)
    x, f, hist, nnf, finalists = _run_soga(obj, settings, x0=x0, pool=pool, n_workers=nw, label=label)
    if bool(_setting(settings, "polish")):
        # multi-start: refine the best few distinct members of the final population
        for xs in finalists[:max(1, int(_setting(settings, "polish_starts")))]:
            fs = float(obj(xs[None])[0, 0])
            xp, fp = _polish_iso(obj, xs, fs)
            if fp < f:
                x, f = xp, fp
            if f <= 1e-9:   # already at the data to round-off of the polish tolerances
                break
    return dict(params=_params_from(obj, x), loss=f, loss_start=f_start, history=hist, names=names,
                bounds=(lo, hi), n_nonfinite=nnf)


def parameter_sweep(curves: pd.DataFrame, start: hep.HEPParams, pair: Sequence[str],
                    settings: Mapping[str, Any] | None = None, seed: int | None = None) -> dict[str, Any]:
    """Objective on an n x n grid of two bulk constants (others at ``start``), plus a 2-variable SOGA.

    Returns ``grid`` (DataFrame: x_name, y_name, x, y, loss; SI values), and with
    ``sweep_ga`` the pair optimum ``best`` = {x, y, loss}.
    """
    a, b = pair
    lo, hi = _bounds(start, [a, b], settings)
    n = int(_setting(settings, "sweep_points"))
    if n < 2:
        raise ValueError(f"settings['sweep_points'] must be >= 2, got {n}")
    obj = _Objective(start, [a, b], lo, hi, "isotropic", curves.reset_index(drop=True), 1, log_scale=False)
    g = np.linspace(0.0, 1.0, n)
    GX, GY = np.meshgrid(g, g, indexing="xy")
    X = np.column_stack([GX.ravel(), GY.ravel()])
    F = obj(X)[:, 0]
    V = obj.values(X)
    grid = pd.DataFrame({"x_name": a, "y_name": b, "x": V[:, 0], "y": V[:, 1], "loss": F})
    out: dict[str, Any] = {"grid": grid}
    if bool(_setting(settings, "sweep_ga")):
        x0 = obj.normalized([float(getattr(start, hep.SOURCE_NAMES[nm])) for nm in (a, b)])
        x, f, _, _, _ = _run_soga(obj, settings, x0=x0, pop_key="sweep_pop_size", gen_key="sweep_n_gen", seed=seed,
                                  label=f"bulk sweep {a}/{b}")
        v = obj.values(x)[0]
        out["best"] = {"x_name": a, "y_name": b, "x": float(v[0]), "y": float(v[1]), "loss": f}
    return out


# ----------------------------------------------------------------------------- deviatoric


def calibrate_deviatoric(curves: pd.DataFrame, bulk: hep.HEPParams, settings: Mapping[str, Any] | None = None,
                         pool=None) -> pd.DataFrame:
    """SOGA on the deviatoric constants per confinement (Table 6.3), bulk constants fixed.

    Returns one row per confinement: ``confinement_Pa``, the parameter values [SI], ``loss``.
    """
    names = list(_setting(settings, "parameters") or hep.DEVIATORIC_NAMES)
    for nm in names:
        if nm not in hep.DEVIATORIC_NAMES:
            raise ValueError(f"settings['parameters']: {nm!r} is not a deviatoric name {hep.DEVIATORIC_NAMES}")
    lo, hi = _bounds(bulk, names, settings)
    groups = _ctc_groups(curves)
    seed0 = int(_setting(settings, "seed"))
    objs = [_Objective(bulk, names, lo, hi, "ctc", curves[curves["confinement_Pa"] == c].reset_index(drop=True), 1,
                       log_scale=bool(_setting(settings, "log_scale"))) for c, _ea, _q in groups]
    x0s = [o.normalized([float(getattr(bulk, hep.SOURCE_NAMES[nm])) for nm in names]) for o in objs]
    labels = [f"deviatoric {c / 1e6:g} MPa" for c, _ea, _q in groups]
    if pool is None and len(objs) > 1:
        # one core: the confinements' GAs advance side by side, their members driven as one batch
        found = _run_soga_together(objs, settings, x0s=x0s, seeds=[seed0 + j for j in range(len(objs))],
                                   labels=labels)
    else:
        found = [_run_soga(o, settings, x0=x0, seed=seed0 + j, pool=pool, n_workers=worker_count(settings),
                           label=label) for j, (o, x0, label) in enumerate(zip(objs, x0s, labels))]
    rows = []
    for (c, _ea, _q), obj, (x, f, _, _, _) in zip(groups, objs, found):
        v = obj.values(x)[0]
        rows.append({"confinement_Pa": c, **{nm: float(v[i]) for i, nm in enumerate(names)}, "loss": f})
    return pd.DataFrame(rows)


def is_non_dominated(F: np.ndarray) -> np.ndarray:
    """Boolean mask of rows of F (n, m) that no other row dominates (minimization)."""
    F = np.asarray(F, float)
    le = np.all(F[:, None, :] <= F[None, :, :], axis=2)
    lt = np.any(F[:, None, :] < F[None, :, :], axis=2)
    dominates = le & lt                      # dominates[i, j]: i dominates j
    return ~dominates.any(axis=0)


def compromise_index(F: np.ndarray) -> int:
    """Index of the front member nearest (Euclidean) to the ideal point after min-max normalization."""
    F = np.asarray(F, float)
    if F.ndim != 2 or F.shape[0] < 1 or not np.all(np.isfinite(F)):
        raise ValueError("F must be a finite (n, m) array with n >= 1")
    fmin, fmax = F.min(axis=0), F.max(axis=0)
    rng = np.where(fmax > fmin, fmax - fmin, 1.0)
    Z = np.where(fmax > fmin, (F - fmin) / rng, 0.0)
    return int(np.argmin(np.sqrt(np.sum(Z * Z, axis=1))))


def calibrate_moga(curves: pd.DataFrame, bulk: hep.HEPParams, settings: Mapping[str, Any] | None = None,
                   pool=None) -> dict[str, Any]:
    """NSGA-II on the deviatoric constants, one objective (relative L2 of q) per confinement.

    Returns ``front`` (DataFrame: parameters [SI], ``f_<confinement_Pa>`` objectives,
    ``is_compromise``), ``compromise`` (HEPParams), ``confinements_Pa``, ``history``.
    """
    names = list(_setting(settings, "parameters") or hep.DEVIATORIC_NAMES)
    lo, hi = _bounds(bulk, names, settings)
    groups = _ctc_groups(curves)
    if len(groups) < 2:
        raise ValueError("curves must hold at least two confinements for the multi-objective fit")
    m = len(groups)
    obj = _Objective(bulk, names, lo, hi, "ctc", curves.reset_index(drop=True), m,
                     log_scale=bool(_setting(settings, "log_scale")))
    pop, n_gen = int(_setting(settings, "moga_pop_size")), int(_setting(settings, "moga_n_gen"))
    seed = int(_setting(settings, "seed"))
    nw = worker_count(settings)
    problem = _BatchProblem(obj, pool, nw)
    x0 = obj.normalized([float(getattr(bulk, hep.SOURCE_NAMES[nm])) for nm in names])
    algo = NSGA2(pop_size=pop, sampling=_initial_population(pop, len(names), seed, x0), eliminate_duplicates=True)
    term = DefaultMultiObjectiveTermination(ftol=float(_setting(settings, "ftol")),
                                            period=int(_setting(settings, "period")), n_max_gen=n_gen)
    res = minimize(problem, algo, term, seed=seed, callback=_History("MOGA"), verbose=False)
    X, F = np.atleast_2d(res.X), np.atleast_2d(res.F)
    keep = is_non_dominated(F)
    X, F = X[keep], F[keep]
    k = compromise_index(F)
    V = obj.values(X)
    confs = [c for c, _, _ in groups]
    front = pd.DataFrame({nm: V[:, i] for i, nm in enumerate(names)})
    for j, c in enumerate(confs):
        front[f"f_{c:.6g}"] = F[:, j]
    front["is_compromise"] = np.arange(len(front)) == k
    return dict(front=front, compromise=_params_from(obj, X[k]), confinements_Pa=confs, names=names)


# ----------------------------------------------------------------------------- per realization


def _calibrate_one(args):
    r, df, start, settings = args
    s = dict(settings or {})
    s["pop_size"] = int(_setting(settings, "realization_pop_size"))
    s["n_gen"] = int(_setting(settings, "realization_n_gen"))
    s["seed"] = int(_setting(settings, "seed")) + int(r)
    s["n_workers"] = 1
    res = calibrate_bulk(df, start, s, label=f"realization {r}")
    p = res["params"]
    return {"realization": r, **{nm: float(getattr(p, hep.SOURCE_NAMES[nm])) for nm in res["names"]},
            "loss": res["loss"]}


def calibrate_realizations(curves: pd.DataFrame, start: hep.HEPParams, settings: Mapping[str, Any] | None = None
                           ) -> pd.DataFrame:
    """Bulk SOGA (plus polish) on every realization's own isotropic curve, started from ``start``.

    ``curves`` needs a ``realization`` column.  Realizations run in parallel over
    ``n_workers`` processes.  Returns one row per realization: ``realization``, the bulk
    constants [SI], ``loss``.
    """
    _check_columns(curves, ISO_COLUMNS + ("realization",))
    jobs = [(int(r), g.reset_index(drop=True), start, dict(settings or {}))
            for r, g in curves.groupby("realization", sort=True)]
    with _worker_pool(min(worker_count(settings), len(jobs))) as pool:
        rows = pool.map(_calibrate_one, jobs) if pool is not None else [_calibrate_one(j) for j in jobs]
    return pd.DataFrame(rows)


def write_realization_csv(table: pd.DataFrame, path: str | Path) -> Path:
    """Write per-realization parameter sets (SI; one row per realization) with a units header row.

    Columns: realization, then ``<NAME>_<unit>`` (Pa or -), then loss.  A finite element user
    samples rows of this file to propagate the mesoscale scatter.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = table.copy()
    ren = {}
    for nm in hep.BULK_NAMES + hep.DEVIATORIC_NAMES:
        if nm in out.columns:
            unit = "-" if nm in ("USUBC", "USUB2", "VCURL") else ("1/Pa" if nm == "BSUB0" else "Pa")
            ren[nm] = f"{nm}_{unit.replace('/', 'per')}" if unit != "-" else nm
    out = out.rename(columns=ren)
    _atomic_csv(out, path)
    return path


def _atomic_csv(df: pd.DataFrame, path: Path) -> None:
    write_table(path, df)  # the project's table writer: atomic, with its provenance sidecar


def _atomic_yaml(doc, path: Path) -> None:
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        yaml.safe_dump(hep._plain(doc), fh, sort_keys=False)


# ----------------------------------------------------------------------------- workflow steps


def _read_curves(curves) -> pd.DataFrame:
    if isinstance(curves, pd.DataFrame):
        return curves
    p = Path(curves)
    if p.suffix == ".parquet":
        return pd.read_parquet(p)
    return pd.read_csv(p)


def run_library_curves(library_yaml, settings: Mapping[str, Any] | None, out_dir) -> dict[str, Path]:
    """Single-element curves of a library fit (Figs 6.2-6.8): isotropic with unload-reload
    cycles and CTC at each confinement.  Writes ``library_isotropic.csv`` and ``library_ctc.csv``
    (curve-table format) and returns their paths.
    """
    out_dir = Path(out_dir)
    p = hep.load_params(library_yaml)
    s = settings or {}
    kw = _curve_kwargs(s)
    iso = synthetic_curves(p, "isotropic", **{k: kw[k] for k in ("cycle_pressures_Pa", "final_pressure_Pa", "points_per_leg")})
    ctc = synthetic_curves(p, "ctc", **{k: kw[k] for k in ("confinements_Pa", "max_axial_strain", "n_axial")})
    paths = {"isotropic": out_dir / "library_isotropic.csv", "ctc": out_dir / "library_ctc.csv"}
    _atomic_csv(iso, paths["isotropic"])
    _atomic_csv(ctc, paths["ctc"])
    return paths


def _curve_kwargs(s):
    return dict(cycle_pressures_Pa=tuple(s.get("cycle_pressures_Pa", (5e6, 20e6, 50e6, 100e6, 200e6, 400e6))),
                final_pressure_Pa=s.get("final_pressure_Pa"), points_per_leg=int(s.get("points_per_leg", 30)),
                confinements_Pa=tuple(s.get("confinements_Pa", (5e6, 20e6, 50e6, 100e6, 200e6, 400e6))),
                max_axial_strain=float(s.get("max_axial_strain", 0.1)), n_axial=int(s.get("n_axial", 41)))


def run_bulk_calibration(curves, library_yaml, settings: Mapping[str, Any] | None, out_dir) -> dict[str, Path]:
    """Bulk SOGA workflow step: pairwise sweeps (Figs 6.9-6.13), then all nine constants from the
    library fit (Table 6.2).

    ``curves``: isotropic curve table (DataFrame or CSV/Parquet path) of the ensemble mean
    (a ``realization`` column with several values is refused).  Writes into ``out_dir``:
    ``bulk_params.yaml`` (fitted library file), ``bulk_table.csv`` (name, library, optimized,
    unit; MPa as in Table 6.2), ``bulk_history.csv``, ``bulk_sweeps.csv`` (grid of every pair),
    ``bulk_sweep_optima.csv``, ``bulk_fit.csv`` (curve with library and fitted responses).
    """
    out_dir = Path(out_dir)
    curves = _read_curves(curves)
    _check_columns(curves, ISO_COLUMNS)
    if "realization" in curves.columns and curves["realization"].nunique() > 1:
        raise ValueError("curves holds several realizations; pass the ensemble curve or use run_realization_calibration")
    lib = hep.load_params(library_yaml)
    s = dict(settings or {})
    seed = int(_setting(s, "seed"))
    pairs = s.get("sweep_pairs") or DEFAULT_SWEEP_PAIRS
    grids, optima = [], []
    for i, pr in enumerate(pairs):
        if len(pr) != 2 or any(nm not in hep.BULK_NAMES for nm in pr):
            raise ValueError(f"settings['sweep_pairs'][{i}] must name two bulk constants, got {pr}")
        sw = parameter_sweep(curves, lib, pr, s, seed=seed + 1 + i)
        grids.append(sw["grid"])
        if "best" in sw:
            optima.append(sw["best"])
    with _worker_pool(worker_count(s)) as pool:
        res = calibrate_bulk(curves, lib, s, pool=pool)
    p = res["params"]
    paths = {k: out_dir / v for k, v in dict(params="bulk_params.yaml", table="bulk_table.csv",
                                              history="bulk_history.csv", sweeps="bulk_sweeps.csv",
                                              sweep_optima="bulk_sweep_optima.csv", fit="bulk_fit.csv").items()}
    hep.save_params(p, paths["params"], name=f"{lib.name} bulk fit",
                    extra={"loss": res["loss"], "loss_library": res["loss_start"], "seed": seed,
                           "n_nonfinite": res["n_nonfinite"], "settings": {k: v for k, v in s.items() if k != "bounds"},
                           "bounds": {nm: [float(res["bounds"][0][i]), float(res["bounds"][1][i])]
                                      for i, nm in enumerate(res["names"])}})
    rows = []
    for nm in hep.BULK_NAMES:
        f = hep.SOURCE_NAMES[nm]
        dimless = nm.startswith("USUB")
        scale = 1.0 if dimless else 1e-6
        rows.append({"name": nm, "library": float(getattr(lib, f)) * scale, "optimized": float(getattr(p, f)) * scale,
                     "unit": "-" if dimless else "MPa"})
    _atomic_csv(pd.DataFrame(rows), paths["table"])
    _atomic_csv(res["history"], paths["history"])
    _atomic_csv(pd.concat(grids, ignore_index=True) if grids else pd.DataFrame(columns=["x_name", "y_name", "x", "y", "loss"]),
                paths["sweeps"])
    _atomic_csv(pd.DataFrame(optima, columns=["x_name", "y_name", "x", "y", "loss"]), paths["sweep_optima"])
    fit = pd.DataFrame({"volumetric_strain": curves["volumetric_strain"].to_numpy(float),
                        "mean_stress_Pa": curves["mean_stress_Pa"].to_numpy(float),
                        "library_Pa": isotropic_model_pressure(lib, curves), "fit_Pa": isotropic_model_pressure(p, curves),
                        "reference_mean_stress_Pa": reference_pressure(curves)})
    _atomic_csv(fit, paths["fit"])
    return paths


def run_deviatoric_calibration(curves, bulk_params_yaml, settings: Mapping[str, Any] | None, out_dir) -> dict[str, Path]:
    """Deviatoric SOGA per confinement (Table 6.3) with the bulk fit fixed.

    Writes ``deviatoric_soga.csv`` (one row per confinement) and ``deviatoric_fit.csv``
    (confinement_Pa, axial_strain, q_Pa, q_fit_Pa for each confinement's own optimum).
    """
    out_dir = Path(out_dir)
    curves = _read_curves(curves)
    bulk = hep.load_params(bulk_params_yaml)
    s = dict(settings or {})
    with _worker_pool(worker_count(s)) as pool:
        table = calibrate_deviatoric(curves, bulk, s, pool=pool)
    names = [c for c in table.columns if c in hep.DEVIATORIC_NAMES]
    optimum = {float(row["confinement_Pa"]): bulk.replace(**{hep.SOURCE_NAMES[nm]: float(row[nm]) for nm in names})
               for _, row in table.iterrows()}
    paths = {"table": out_dir / "deviatoric_soga.csv", "fit": out_dir / "deviatoric_fit.csv"}
    _atomic_csv(table, paths["table"])
    _atomic_csv(_ctc_fit_table(curves, lambda c: optimum[c]), paths["fit"])
    return paths


def run_moga_calibration(curves, bulk_params_yaml, settings: Mapping[str, Any] | None, out_dir) -> dict[str, Path]:
    """NSGA-II over all confinements. Writes ``moga_front.csv`` (non-dominated front with
    ``is_compromise``), ``moga_params.yaml`` (the compromise as a library file) and
    ``moga_fit.csv`` (q of the compromise per confinement).
    """
    out_dir = Path(out_dir)
    curves = _read_curves(curves)
    bulk = hep.load_params(bulk_params_yaml)
    s = dict(settings or {})
    with _worker_pool(worker_count(s)) as pool:
        res = calibrate_moga(curves, bulk, s, pool=pool)
    paths = {"front": out_dir / "moga_front.csv", "params": out_dir / "moga_params.yaml", "fit": out_dir / "moga_fit.csv"}
    _atomic_csv(res["front"], paths["front"])
    hep.save_params(res["compromise"], paths["params"], name=f"{bulk.name} MOGA compromise",
                    extra={"rule": "min Euclidean distance to the ideal point after min-max normalization over the front",
                           "seed": int(_setting(s, "seed"))})
    _atomic_csv(_ctc_fit_table(curves, lambda c: res["compromise"]), paths["fit"])
    return paths


def run_realization_calibration(curves, start_params_yaml, settings: Mapping[str, Any] | None, out_dir) -> dict[str, Path]:
    """Per-realization bulk calibration (Figs 6.14-6.22).

    Writes ``realization_params.csv`` (one parameter set per realization, see
    :func:`write_realization_csv`) and ``realization_weibull.csv`` (per constant: mean, std,
    and the two-parameter Weibull shape/scale with KS statistic where all values are > 0
    and not all equal; otherwise the fit columns are empty and ``weibull_note`` says why).
    """
    from analysis.stats import weibull_fit

    out_dir = Path(out_dir)
    curves = _read_curves(curves)
    start = hep.load_params(start_params_yaml)
    table = calibrate_realizations(curves, start, settings)
    rows = []
    for nm in [c for c in table.columns if c in hep.BULK_NAMES]:
        x = table[nm].to_numpy(float)
        row = {"name": nm, "n": x.size, "mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
               "weibull_shape": np.nan, "weibull_scale": np.nan, "ks_statistic": np.nan, "weibull_note": ""}
        try:
            w = weibull_fit(x)
            row.update(weibull_shape=w.shape, weibull_scale=w.scale, ks_statistic=w.ks_statistic)
        except ValueError as err:
            row["weibull_note"] = str(err)
        rows.append(row)
    paths = {"params": out_dir / "realization_params.csv", "weibull": out_dir / "realization_weibull.csv"}
    write_realization_csv(table, paths["params"])
    _atomic_csv(pd.DataFrame(rows), paths["weibull"])
    return paths
