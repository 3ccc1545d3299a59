"""Ensemble tables: confinement summaries and the homogenization moduli table.

Two kinds of ensemble table are handled here.

Confinement summaries (dissertation ch. 5, "Mesoscopic Physical Characteristics of the
Ensembles", Figs 5.14-5.15): one CSV row per confined realization, written by the
confinement stage, with columns ``boundary`` ('walls' | 'periodic'), ``n_grains``,
``sigma_c_Pa``, ``mean_stress_Pa``, ``porosity`` (-), ``coordination_number`` (-),
``window_size_m`` (mean box edge, m), ``unbalanced_force_ratio``, ``steps``,
``time_step_s``, ``radius_multiplier``, ``lost_atoms``, ``stress_xx_Pa`` ... ``stress_yz_Pa``
(tension positive, :mod:`dem.measure`; ``mean_stress_Pa`` and ``sigma_c_Pa`` compression positive),
``wall_time_s``, ``lammps_version`` and, added by the workflow, ``realization`` (int) and
``study`` (str).

Moduli table (ch. 5, "Computational Homogenization without Fragmentation"): one row per
realization x boundary x modulus kind with columns

    n              grains per realization (int)
    realization    realization index within its ensemble (int)
    confinement_Pa isotropic confining stress sigma_c (Pa)
    boundary       'KUBC' (kinematic, upper bound) | 'SUBC' (static, lower bound)
    kind           'secant' (Voigt/Reuss-type pair) | 'tangent' (Taylor/Sachs-type pair)
    E, G, K        apparent Young's, shear and bulk moduli (Pa)
    window         window size of the realization (m)
    porosity       porosity (-)

Statistics come from `analysis.stats` (Grubbs filter, Weibull fit) and `analysis.bounds`
(bound ratios with bootstrap intervals, RVE size); this module groups the tables and keeps
every removed row on record. Functions accept a DataFrame or the path of a CSV file.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from dem.state import read_table

from analysis.bounds import bound_ratios, rve_size
from analysis.stats import grubbs_filter, weibull_fit

__all__ = [
    "UPPER",
    "LOWER",
    "KINDS",
    "MODULI_GROUP",
    "summary_table",
    "ensemble_statistics",
    "mark_outliers",
    "weibull_fit_table",
    "bound_ratio_table",
    "rve_table",
    "window_size_law",
    "kubc_subc_violations",
]

#: Boundary labels of the upper (kinematic) and lower (static) bound in the moduli table.
UPPER, LOWER = "KUBC", "SUBC"
#: Modulus kinds of the moduli table.
KINDS = ("secant", "tangent")
#: Columns that define one ensemble of one modulus distribution (the modulus is the fifth).
MODULI_GROUP = ("n", "confinement_Pa", "boundary", "kind")

_SUMMARY_REQUIRED = ("boundary", "n_grains", "sigma_c_Pa", "porosity", "coordination_number", "window_size_m")
_SUMMARY_STATS = ("porosity", "window_size_m", "coordination_number")

TableLike = pd.DataFrame | str | PathLike


# ----------------------------------------------------------------------------- helpers


def as_frame(table: TableLike, name: str = "table") -> pd.DataFrame:
    """A DataFrame as is, or the contents of a CSV file given by its path."""
    if isinstance(table, pd.DataFrame):
        return table
    if isinstance(table, (str, PathLike)):
        p = Path(table)
        if p.suffix.lower() != ".csv":
            raise ValueError(f"{name} must be a DataFrame or a .csv path, got {p}")
        if not p.is_file():
            raise ValueError(f"{name}: file {p} does not exist")
        return read_table(p)
    raise ValueError(f"{name} must be a pandas DataFrame or a path to a CSV file, got {type(table).__name__}")


def require_columns(table: pd.DataFrame, columns: Iterable[str], name: str = "table") -> None:
    """Raise ValueError naming ``name`` when ``table`` lacks one of ``columns`` or is empty."""
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{name} lacks columns {missing}; it has {list(table.columns)}")
    if len(table) == 0:
        raise ValueError(f"{name} is empty")


def check_moduli(table: pd.DataFrame, moduli: Sequence[str], name: str = "table") -> list[str]:
    """The modulus columns ``moduli`` as a list, after checking that ``table`` (a moduli table named
    ``name``) has them with finite values and only known boundary and kind labels."""
    moduli = list(moduli)
    if not moduli:
        raise ValueError("moduli must name at least one modulus column")
    require_columns(table, list(MODULI_GROUP) + moduli, name)
    for m in moduli:
        v = pd.to_numeric(table[m], errors="coerce").to_numpy(float)
        bad = ~np.isfinite(v)
        if bad.any():
            rows = list(table.index[bad][:5])
            raise ValueError(f"{name} column {m!r} has non-finite values in rows {rows} "
                             f"({int(bad.sum())} in all); fix or drop those probes first")
    b = set(table["boundary"].unique())
    if not b <= {UPPER, LOWER}:
        raise ValueError(f"{name} column 'boundary' must hold {UPPER!r} or {LOWER!r}, found {sorted(map(str, b))}")
    k = set(table["kind"].unique())
    if not k <= set(KINDS):
        raise ValueError(f"{name} column 'kind' must hold {KINDS}, found {sorted(map(str, k))}")
    return moduli


def kept_rows(table: pd.DataFrame) -> pd.DataFrame:
    """Rows not removed by the outlier filter (all rows if there is no 'kept' column)."""
    return table[table["kept"].astype(bool)] if "kept" in table.columns else table


# ----------------------------------------------------------------------------- confinement summaries


def summary_table(summary_csv_paths: Iterable[str | PathLike]) -> pd.DataFrame:
    """Concatenate the one-row CSV summaries of confinement runs into one table.

    Parameters
    ----------
    summary_csv_paths : paths of CSV files, each with a header and exactly one data row
        (columns listed in the module docstring; at least ``boundary``, ``n_grains``,
        ``sigma_c_Pa``, ``porosity``, ``coordination_number``, ``window_size_m``).

    Returns
    -------
    DataFrame with one row per file, in the order given, index 0..N-1. Values are as read
    by pandas.read_csv (SI units as written: Pa, m, s).
    """
    if isinstance(summary_csv_paths, (str, PathLike)):
        raise ValueError("summary_csv_paths must be a list of paths, not a single path")
    paths = [Path(p) for p in summary_csv_paths]
    if not paths:
        raise ValueError("summary_csv_paths is empty; at least one confinement summary is needed")
    rows = []
    for p in paths:
        if not p.is_file():
            raise ValueError(f"summary_csv_paths: file {p} does not exist")
        row = read_table(p)
        if len(row) != 1:
            raise ValueError(f"summary file {p} must hold exactly one row, found {len(row)}")
        require_columns(row, _SUMMARY_REQUIRED, f"summary file {p}")
        rows.append(row)
    cols = list(rows[0].columns)
    for p, row in zip(paths, rows):
        if set(row.columns) != set(cols):
            raise ValueError(f"summary file {p} has columns {sorted(row.columns)}, unlike "
                             f"{paths[0]} with {sorted(cols)}")
    return pd.concat([r[cols] for r in rows], ignore_index=True)


def ensemble_statistics(summary: TableLike) -> pd.DataFrame:
    """Ensemble means and spreads of porosity, window size and coordination number.

    Groups by ``boundary``, ``sigma_c_Pa`` and ``n_grains`` (and ``study`` first, when the
    column exists, so ensembles of different studies are not pooled).

    Returns
    -------
    DataFrame, one row per group, sorted by the group columns: the group columns,
    ``count`` (realizations), and for q in porosity (-), window_size_m (m),
    coordination_number (-): ``q_mean`` and ``q_std`` (sample standard deviation, ddof=1).
    ``q_std`` is NaN exactly where ``count`` is 1 (the spread of one value is undefined).
    """
    s = as_frame(summary, "summary")
    require_columns(s, _SUMMARY_REQUIRED, "summary")
    by = (["study"] if "study" in s.columns else []) + ["boundary", "sigma_c_Pa", "n_grains"]
    for q in _SUMMARY_STATS:
        v = pd.to_numeric(s[q], errors="coerce").to_numpy(float)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"summary column {q!r} has non-finite values in rows {list(s.index[~np.isfinite(v)][:5])}")
    g = s.groupby(by, sort=True)
    out = g.size().rename("count").to_frame()
    for q in _SUMMARY_STATS:
        out[f"{q}_mean"] = g[q].mean()
        out[f"{q}_std"] = g[q].std(ddof=1)
    return out.reset_index()


# ----------------------------------------------------------------------------- moduli table


def mark_outliers(table: TableLike, moduli: Sequence[str] = ("E", "G", "K"),
                  alpha: float = 0.05) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Iterated Grubbs filter of each modulus distribution (dissertation eqs. 3.64-3.67).

    The filter (`analysis.stats.grubbs_filter`) runs separately for every group
    n x confinement_Pa x boundary x kind and every modulus. A row is kept only if it is kept
    for all moduli: a realization with one anomalous modulus is anomalous as a whole.
    Groups of fewer than 3 rows are kept entire (the test is undefined there).

    Returns
    -------
    marked : copy of the table with a bool column ``kept`` (replaced if present).
    removed : one row per (table row, modulus) rejected: ``row`` (index label in the
        table), the group columns, ``realization`` (if present), ``modulus``, ``value`` (Pa),
        and the group's ``group_mean``, ``group_std`` (ddof=1, all rows of the group, Pa)
        and ``group_count``. Empty (with these columns) if nothing was removed.
    """
    t = as_frame(table).copy()
    moduli = check_moduli(t, moduli)
    keep = pd.Series(True, index=t.index)
    removed = []
    ident = [c for c in ("realization",) if c in t.columns]
    for key, g in t.groupby(list(MODULI_GROUP), sort=True):
        for m in moduli:
            x = g[m].to_numpy(float)
            mask = grubbs_filter(x, alpha)
            if mask.all():
                continue
            keep.loc[g.index[~mask]] = False
            for lab in g.index[~mask]:
                rec = {"row": lab, **dict(zip(MODULI_GROUP, key))}
                rec.update({c: t.at[lab, c] for c in ident})
                rec.update(modulus=m, value=float(t.at[lab, m]), group_mean=float(x.mean()),
                           group_std=float(x.std(ddof=1)), group_count=int(x.size))
                removed.append(rec)
    t["kept"] = keep.to_numpy(bool)
    cols = ["row", *MODULI_GROUP, *ident, "modulus", "value", "group_mean", "group_std", "group_count"]
    return t, pd.DataFrame(removed, columns=cols)


def weibull_fit_table(table: TableLike, moduli: Sequence[str] = ("E", "G", "K")) -> pd.DataFrame:
    """Two-parameter Weibull fit of each modulus distribution (kept rows only).

    Groups: n x confinement_Pa x boundary x kind x modulus. Each fit is
    `analysis.stats.weibull_fit` (maximum likelihood, location 0, KS check).

    Returns
    -------
    DataFrame, one row per group: the group columns, ``modulus``, ``count``, ``fitted``
    (bool), ``shape`` (Weibull modulus, -), ``scale_Pa`` (Pa), ``ks_statistic``,
    ``ks_pvalue`` (conservative, parameters estimated from the same data) and ``note``.
    A group that cannot be fitted (fewer than 3 values, or all equal) has ``fitted`` False,
    NaN in the four numbers and the reason in ``note``.
    """
    t = as_frame(table)
    moduli = check_moduli(t, moduli)
    t = kept_rows(t)
    rows = []
    for key, g in t.groupby(list(MODULI_GROUP), sort=True):
        for m in moduli:
            x = g[m].to_numpy(float)
            rec = {**dict(zip(MODULI_GROUP, key)), "modulus": m, "count": int(x.size)}
            try:
                f = weibull_fit(x)
            except ValueError as err:
                rec.update(fitted=False, shape=np.nan, scale_Pa=np.nan, ks_statistic=np.nan,
                           ks_pvalue=np.nan, note=str(err))
            else:
                rec.update(fitted=True, shape=f.shape, scale_Pa=f.scale, ks_statistic=f.ks_statistic,
                           ks_pvalue=f.ks_pvalue, note="")
            rows.append(rec)
    return pd.DataFrame(rows)


def bound_ratio_table(table: TableLike, moduli: Sequence[str] = ("E", "G", "K"), n_boot: int = 2000,
                      seed: int = 0, level: float = 0.95) -> pd.DataFrame:
    """Ratios <KUBC>/<SUBC> of ensemble-mean moduli per confinement, kind and n.

    Calls `analysis.bounds.bound_ratios` with ``by = [confinement_Pa, kind, n]``; rows
    with ``kept`` False (from `mark_outliers`) are excluded there. Secant ratios are the
    Voigt/Reuss pair, tangent ratios the Taylor/Sachs pair (Figs 5.2-5.7).

    Returns
    -------
    DataFrame, one row per confinement_Pa x kind x n x modulus with ``ratio``,
    ``ci_low``, ``ci_high`` (bootstrap percentile interval at ``level``), ``level``,
    ``n_upper``, ``n_lower`` and ``window`` (mean window size of the group, m).
    """
    t = as_frame(table)
    moduli = check_moduli(t, moduli)
    return bound_ratios(t, moduli=moduli, by=["confinement_Pa", "kind", "n"], upper=UPPER, lower=LOWER,
                        keep_col="kept", window_col="window", n_boot=n_boot, seed=seed, level=level)


def window_size_law(n, window_m) -> dict:
    """The window-size law w(n) of one confinement's ensembles, fitted to their mean windows.

    At a fixed PSD and porosity a window holds n grains of mean solid volume v in the volume
    w^3 = n v / (1 - porosity), so w = c n^(1/3); the prefactor c is fitted with that exponent
    (geometric mean of w / n^(1/3)). The exponent fitted freely (log-log least squares, two or
    more sizes) shows how far porosity drifts with n (1/3 when it does not).

    n: (k,) grain counts; window_m: (k,) mean window edges, m.
    Returns ``window_law_c_mm`` (c in mm, w = c n^(1/3)) and ``window_law_exponent`` (free fit;
    NaN with fewer than two sizes).
    """
    n = np.asarray(n, dtype=float)
    w = np.asarray(window_m, dtype=float)
    ok = np.isfinite(n) & np.isfinite(w) & (n > 0) & (w > 0)
    n, w = n[ok], w[ok]
    if n.size == 0:
        return {"window_law_c_mm": np.nan, "window_law_exponent": np.nan}
    c = float(np.exp(np.mean(np.log(w) - np.log(n) / 3.0)))
    exponent = float(np.polyfit(np.log(n), np.log(w), 1)[0]) if np.unique(n).size >= 2 else np.nan
    return {"window_law_c_mm": 1e3 * c, "window_law_exponent": exponent}


def rve_table(table: TableLike, delta: float = 0.05, moduli: Sequence[str] = ("E", "G", "K"),
              n_boot: int = 2000, seed: int = 0, level: float = 0.95,
              reference: dict | None = None) -> pd.DataFrame:
    """RVE size per confinement: smallest n at which every bound ratio is within 1 +/- delta.

    Parameters
    ----------
    table : a ratio table (output of `bound_ratio_table`, recognised by its ``ratio``
        column) or a moduli table, from which the ratio table is formed with `moduli`,
        `n_boot`, `seed` and `level`.
    delta : tolerance of the Hill condition, from the study (> 0).

    For each confinement, `analysis.bounds.rve_size` is applied to all moduli and both kinds
    together (point estimate n, interval n_low .. n_high; see `analysis.bounds.RVESize`).

    Returns
    -------
    DataFrame, one row per confinement, sorted: ``confinement_Pa``, ``delta``,
    ``reached`` (bool), ``rve_n``, ``rve_n_low``, ``rve_n_high`` (nullable Int64, <NA>
    where not reached), ``window_mm``, ``window_low_mm``, ``window_high_mm`` (mean window
    size at those n, mm; nullable Float64, <NA> where not reached or unknown), ``n_max``
    (largest n studied at that confinement), ``window_max_mm`` (mean window size at
    n_max, mm; <NA> if unknown) and ``status`` (text: "n = ... (interval ...)"
    or "not reached").  With a ``window`` column, the window-size law of `window_size_law`
    (``window_law_c_mm``, ``window_law_exponent``), and with ``reference`` (the study's
    ``rve_reference``: ``n_grains`` and ``window_m`` of the dissertation's RVE) what that RVE is
    in this study's packings: ``reference_n_window_mm`` (window of reference n grains, mm) and
    ``reference_window_n`` (grains in the reference window), both from the law.
    """
    t = as_frame(table)
    if "ratio" in t.columns:
        require_columns(t, ["confinement_Pa", "n", "ratio", "ci_low", "ci_high"], "ratio table")
        ratios = t
    else:
        ratios = bound_ratio_table(t, moduli=moduli, n_boot=n_boot, seed=seed, level=level)
    rows = []

    def mm(x):
        return pd.NA if x is None else 1e3 * x

    def opt(x):
        return pd.NA if x is None else int(x)

    for conf, g in ratios.groupby("confinement_Pa", sort=True):
        r = rve_size(g.drop(columns=["confinement_Pa"]), delta)
        window_max = float(g.loc[g["n"] == g["n"].max(), "window"].mean()) if "window" in g.columns else None
        row = {
            "confinement_Pa": float(conf), "delta": r.delta, "reached": r.reached,
            "rve_n": opt(r.n), "rve_n_low": opt(r.n_low), "rve_n_high": opt(r.n_high),
            "window_mm": mm(r.window), "window_low_mm": mm(r.window_low), "window_high_mm": mm(r.window_high),
            "n_max": int(g["n"].max()), "window_max_mm": mm(window_max), "status": str(r),
        }
        if "window" in g.columns:
            sizes = g.groupby("n")["window"].mean()
            law = window_size_law(sizes.index.to_numpy(), sizes.to_numpy())
            row.update(law)
            if reference:
                c = law["window_law_c_mm"]
                row["reference_n_window_mm"] = c * float(reference["n_grains"]) ** (1.0 / 3.0)
                row["reference_window_n"] = (1e3 * float(reference["window_m"]) / c) ** 3
        rows.append(row)
    out = pd.DataFrame(rows)
    for c in ("rve_n", "rve_n_low", "rve_n_high"):
        out[c] = out[c].astype("Int64")
    for c in ("window_mm", "window_low_mm", "window_high_mm", "window_max_mm"):
        out[c] = out[c].astype("Float64")
    return out


def kubc_subc_violations(table: TableLike, moduli: Sequence[str] = ("E", "G", "K")) -> pd.DataFrame:
    """Realizations whose KUBC modulus is below their SUBC modulus (bound order violated).

    KUBC and SUBC rows are paired by n x confinement_Pa x kind x realization. All rows
    are examined, outliers included; a ``kept`` column, if present, is carried over as
    ``kept`` (True when both rows of the pair were kept).

    Returns
    -------
    DataFrame, one row per violating realization and modulus: ``n``, ``confinement_Pa``,
    ``kind``, ``realization``, ``modulus``, ``KUBC``, ``SUBC`` (Pa), ``ratio``
    (KUBC/SUBC, < 1) and ``kept`` if available. Empty (with these columns) if none.
    Raises ValueError if a realization has more than one row per boundary and kind.
    """
    t = as_frame(table)
    moduli = check_moduli(t, moduli)
    require_columns(t, ["realization"])
    key = ["n", "confinement_Pa", "kind", "realization"]
    dup = t.duplicated(key + ["boundary"], keep=False)
    if dup.any():
        raise ValueError(f"table has several rows per realization, boundary and kind, e.g. rows {list(t.index[dup][:4])}")
    up = t[t["boundary"] == UPPER].set_index(key)
    lo = t[t["boundary"] == LOWER].set_index(key)
    common = up.index.intersection(lo.index).sort_values()
    has_kept = "kept" in t.columns
    rows = []
    for m in moduli:
        u, s = up.loc[common, m].to_numpy(float), lo.loc[common, m].to_numpy(float)
        bad = u < s
        for i in np.flatnonzero(bad):
            rec = dict(zip(key, common[i]))
            rec.update(modulus=m, KUBC=float(u[i]), SUBC=float(s[i]), ratio=float(u[i] / s[i]))
            if has_kept:
                rec["kept"] = bool(up.loc[common[i], "kept"]) and bool(lo.loc[common[i], "kept"])
            rows.append(rec)
    cols = key + ["modulus", "KUBC", "SUBC", "ratio"] + (["kept"] if has_kept else [])
    return pd.DataFrame(rows, columns=cols)
