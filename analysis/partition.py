"""Partition realizations versus periodic cells (dissertation ch. 3 and 5).

Sub-volume realizations drawn from one confined RVE-sized periodic realization by domain
partitioning (dem.partition, each subdomain probed under its micro-boundary) are compared
with periodic cells of the same grain count drawn as fresh realizations
(dem.periodic_probe): per modulus and modulus kind, the two empirical distributions' means,
standard deviations, first Wasserstein distance and two-sample Kolmogorov-Smirnov test.

Input rows are those of dem.probes.run_probes / dem.periodic_probe.run_periodic_probes (one
row per realization x modulus kind, columns ``E_Pa``, ``G_Pa``, ``K_Pa``, ``nu``,
``modulus_kind``, ``n_grains``, ...).  The partition rows (dem.partition.probe_subdomain) hold
both boundaries, KUBC and SUBC, of every subdomain, each at sigma_c (``held_stress_ratio``),
and a ``status``: rows that are not 'settled' (a hold or a probe that did not reach
equilibrium) carry nan moduli; the comparison counts them (``n_excluded_partition``) and
leaves them out of the statistics.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

MODULI = ("K_Pa", "G_Pa", "E_Pa")
KINDS = ("secant", "tangent")


def compare_modulus_distributions(partition_moduli: pd.DataFrame, periodic_moduli: pd.DataFrame,
                                  columns=None) -> pd.DataFrame:
    """Compare modulus distributions of partition realizations with periodic cells.

    Each DataFrame has one row per realization and one column per modulus (Pa), e.g.
    ``bulk_modulus_Pa``, ``shear_modulus_Pa``.  columns: the moduli to compare (default: the
    numeric columns both frames share, except ``realization``/``n_grains``).
    Returns one row per modulus: ``modulus``, ``n_partition``, ``n_periodic``, the two means
    and standard deviations (Pa), ``wasserstein_Pa`` (first Wasserstein distance of the two
    empirical distributions, Pa), ``wasserstein_relative`` (divided by the pooled mean),
    ``ks_statistic`` and ``ks_pvalue`` (two-sample Kolmogorov-Smirnov test).
    """
    from scipy.stats import ks_2samp, wasserstein_distance

    if columns is None:
        skip = {"realization", "n_grains", "seed"}
        columns = [c for c in partition_moduli.columns
                   if c in periodic_moduli.columns and c not in skip
                   and pd.api.types.is_numeric_dtype(partition_moduli[c])
                   and pd.api.types.is_numeric_dtype(periodic_moduli[c])]
    columns = list(columns)
    if not columns:
        raise ValueError("compare_modulus_distributions: no modulus column shared by both tables")
    rows = []
    for name in columns:
        for label, frame in (("partition_moduli", partition_moduli), ("periodic_moduli", periodic_moduli)):
            if name not in frame:
                raise ValueError(f"{label} has no column '{name}'")
        a = partition_moduli[name].to_numpy(float)
        b = periodic_moduli[name].to_numpy(float)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError(f"column '{name}' holds non-finite moduli")
        if len(a) < 2 or len(b) < 2:
            raise ValueError(f"column '{name}': each table needs at least two realizations "
                             f"(got {len(a)} and {len(b)})")
        w = float(wasserstein_distance(a, b))
        ks = ks_2samp(a, b)
        pooled = float(np.mean(np.concatenate([a, b])))
        rows.append({"modulus": name, "n_partition": len(a), "n_periodic": len(b),
                     "mean_partition_Pa": float(a.mean()), "mean_periodic_Pa": float(b.mean()),
                     "std_partition_Pa": float(a.std(ddof=1)), "std_periodic_Pa": float(b.std(ddof=1)),
                     "wasserstein_Pa": w,
                     "wasserstein_relative": w / abs(pooled) if pooled != 0 else float("inf"),
                     "ks_statistic": float(ks.statistic), "ks_pvalue": float(ks.pvalue)})
    return pd.DataFrame(rows)


def partition_versus_periodic(partition_rows: pd.DataFrame, periodic_rows: pd.DataFrame,
                              moduli=MODULI, kinds=KINDS) -> pd.DataFrame:
    """The comparison table: one row per modulus kind x modulus.

    Columns: ``modulus_kind``, ``boundary_partition`` / ``boundary_periodic`` (the probes'
    boundaries), ``n_grains_partition`` / ``n_grains_periodic`` (mean grains per realization),
    then those of :func:`compare_modulus_distributions` (modulus, n, means, standard deviations
    in Pa, Wasserstein distance, KS statistic and p-value).
    """
    for label, frame in (("partition rows", partition_rows), ("periodic rows", periodic_rows)):
        for col in ("modulus_kind", "boundary", "n_grains", *moduli):
            if col not in frame:
                raise ValueError(f"{label}: no column '{col}' (rows of dem.probes / dem.periodic_probe expected)")
    out = []
    for kind in kinds:
        a = partition_rows[partition_rows["modulus_kind"] == kind]
        b = periodic_rows[periodic_rows["modulus_kind"] == kind]
        if a.empty or b.empty:
            raise ValueError(f"modulus kind '{kind}': {len(a)} partition and {len(b)} periodic rows")
        table = compare_modulus_distributions(a, b, columns=moduli)
        table.insert(0, "modulus_kind", kind)
        table.insert(1, "boundary_partition", "/".join(sorted(a["boundary"].unique())))
        table.insert(2, "boundary_periodic", "/".join(sorted(b["boundary"].unique())))
        table.insert(3, "n_grains_partition", float(a["n_grains"].mean()))
        table.insert(4, "n_grains_periodic", float(b["n_grains"].mean()))
        out.append(table)
    return pd.concat(out, ignore_index=True)


BOUNDARIES = ("kubc", "subc")  # the partition rows' boundaries, in table order


def settled_rows(rows: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """(rows whose ``status`` is 'settled', number of realizations left out).  Rows without a
    ``status`` column are all kept (probe rows of a virgin ensemble or a periodic cell)."""
    if "status" not in rows:
        return rows, 0
    keep = rows["status"] == "settled"
    left_out = rows.loc[~keep, "realization"].nunique() if "realization" in rows else int((~keep).sum())
    return rows[keep], int(left_out)


def held_stress_ratio(rows: pd.DataFrame, column: str) -> pd.Series:
    """Held mean stress over sigma_c of every row: ``column`` (Pa) / ``sigma_c_Pa``; nan where the
    rows lack either column."""
    if column not in rows or "sigma_c_Pa" not in rows:
        return pd.Series(np.nan, index=rows.index)
    return rows[column] / rows["sigma_c_Pa"]


def _empty_block(kept: pd.DataFrame, periodic: pd.DataFrame, boundary: str, moduli=MODULI,
                 kinds=KINDS) -> pd.DataFrame:
    """The columns of :func:`partition_versus_periodic` for a boundary with fewer than two
    settled subdomains: their count, nan statistics."""
    rows = []
    for kind in kinds:
        a, b = (frame[frame["modulus_kind"] == kind] for frame in (kept, periodic))
        for name in moduli:
            rows.append({"modulus_kind": kind, "boundary_partition": boundary,
                         "boundary_periodic": "/".join(sorted(b["boundary"].unique())),
                         "n_grains_partition": float(a["n_grains"].mean()) if len(a) else np.nan,
                         "n_grains_periodic": float(b["n_grains"].mean()), "modulus": name,
                         "n_partition": len(a), "n_periodic": len(b),
                         **{col: np.nan for col in ("mean_partition_Pa", "mean_periodic_Pa", "std_partition_Pa",
                                                    "std_periodic_Pa", "wasserstein_Pa", "wasserstein_relative",
                                                    "ks_statistic", "ks_pvalue")}})
    return pd.DataFrame(rows)


def partition_table(by_k: dict) -> pd.DataFrame:
    """The comparison table of every k and partition boundary: one block of
    :func:`partition_versus_periodic` per k (ascending) and boundary (KUBC, then SUBC), the
    settled subdomains of that boundary against the periodic cells, with leading ``k`` and
    ``boundary`` columns and, before the statistics, ``n_excluded_partition`` (subdomains
    of that boundary left out, their hold or a probe unsettled, see :func:`settled_rows`),
    ``held_stress_ratio_partition`` / ``_min`` / ``_max`` (mean, least and largest held
    mean stress over sigma_c of the settled subdomains) and ``held_stress_ratio_periodic``
    (mean settled mean stress of the periodic cells over sigma_c); nan where the rows have
    no held stress.  A boundary with fewer than two settled subdomains gets its block with
    their count and nan statistics (the workflow goes on; the count says why).

    by_k: {k: (partition_rows, periodic_rows)}, each a DataFrame of probe rows.
    """
    if not by_k:
        raise ValueError("partition_table: no k given")
    blocks = []
    for k in sorted(by_k):
        rows, periodic = by_k[k]
        if "boundary" not in rows:
            raise ValueError(f"k = {k}: partition rows have no column 'boundary'")
        held_periodic = float(held_stress_ratio(periodic, "settled_mean_stress_Pa").mean())
        boundaries = [b for b in BOUNDARIES if b in set(rows["boundary"])] + \
            sorted(set(rows["boundary"]) - set(BOUNDARIES))
        for boundary in boundaries:
            kept, excluded = settled_rows(rows[rows["boundary"] == boundary])
            n_settled = kept["realization"].nunique() if "realization" in kept else len(kept)
            if n_settled >= 2:
                table = partition_versus_periodic(kept, periodic)
            else:  # too few settled subdomains for a distribution: the block says so, no statistics
                table = _empty_block(kept, periodic, boundary)
            held = held_stress_ratio(kept, "held_mean_stress_Pa")
            table.insert(0, "k", int(k))
            table.insert(1, "boundary", boundary)
            table.insert(7, "n_excluded_partition", excluded)
            table.insert(8, "held_stress_ratio_partition", float(held.mean()))
            table.insert(9, "held_stress_ratio_partition_min", float(held.min()))
            table.insert(10, "held_stress_ratio_partition_max", float(held.max()))
            table.insert(11, "held_stress_ratio_periodic", held_periodic)
            blocks.append(table)
    return pd.concat(blocks, ignore_index=True)


def _distribution_function(ax, values_mpa, label, style):
    values = np.sort(values_mpa)
    # the distribution function rises from 0 at the smallest value: one leading point
    x = np.concatenate([values[:1], values])
    cdf = np.arange(len(values) + 1) / len(values)
    ax.step(x, cdf, where="post", linestyle=style, marker="o", markersize=3, markevery=range(1, len(x)),
            label=label)


def plot_partition_versus_periodic(by_k: dict, kind: str = "secant", moduli=MODULI):
    """Empirical distribution functions of each modulus (MPa), the settled partition
    realizations of each boundary (KUBC, SUBC) against the periodic cells: one row of panels
    per k (ascending), one panel per modulus.

    by_k: {k: (partition_rows, periodic_rows)}; returns the matplotlib Figure.
    """
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    labels = {"K_Pa": "bulk modulus K", "G_Pa": "shear modulus G", "E_Pa": "Young's modulus E"}
    styles = {"kubc": "-", "subc": "-."}
    ks = sorted(by_k)
    fig = Figure(figsize=(4.0 * len(moduli), 3.3 * len(ks) + 0.5))
    axes = np.atleast_2d(fig.subplots(len(ks), len(moduli), squeeze=False))
    for row, k in zip(axes, ks):
        rows, periodic = (frame[frame["modulus_kind"] == kind] for frame in by_k[k])
        curves = []
        for boundary in [b for b in BOUNDARIES if b in set(rows["boundary"])]:
            kept, excluded = settled_rows(rows[rows["boundary"] == boundary])
            held = held_stress_ratio(kept, "held_mean_stress_Pa").mean()
            note = f", {excluded} unsettled left out" if excluded else ""
            if kept.empty:  # nothing to draw; the table counts them
                continue
            curves.append((kept, f"partition {boundary.upper()} (n = {len(kept)}{note}, "
                                  f"{kept['n_grains'].mean():.0f} grains, p {held:.3f} sigma_c)",
                           styles.get(boundary, ":")))
        held = held_stress_ratio(periodic, "settled_mean_stress_Pa").mean()
        curves.append((periodic, f"periodic cells (n = {len(periodic)}, {periodic['n_grains'].mean():.0f} grains"
                                 + (f", p {held:.3f} sigma_c)" if np.isfinite(held) else ")"), "--"))
        for ax, name in zip(row, moduli):
            for frame, label, style in curves:
                _distribution_function(ax, frame[name].to_numpy(float) / 1e6, label, style)
            if all((frame[name] > 0).all() for frame, _, _ in curves):
                # KUBC and SUBC moduli of a small subdomain lie up to a decade apart
                ax.set_xscale("log")
                ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(f"{labels.get(name, name)} (MPa)")
            ax.set_ylabel("empirical distribution function")
            ax.set_ylim(0.0, 1.05)
            ax.grid(alpha=0.3)
        row[0].set_title(f"k = {k} ({k ** 3} subdomains)", loc="left", fontsize=10)
        row[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{kind.capitalize()} apparent moduli at sigma_c: partition realizations (KUBC, SUBC) "
                 "against periodic cells")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return fig


def partition_outputs(by_k: dict, table_path, figure_path, kind: str = "secant") -> pd.DataFrame:
    """Read the probe rows of every k ({k: (partition CSV paths, periodic CSV paths)}), write the
    comparison table (CSV, :func:`partition_table`) and the figure (PNG, ``kind`` moduli, one
    row of panels per k); returns the table."""
    from analysis.figures import save_figure
    from dem.tables import write_table

    frames = {int(k): tuple(pd.concat([pd.read_csv(p) for p in paths], ignore_index=True) for paths in pair)
              for k, pair in by_k.items()}
    table = partition_table(frames)
    write_table(table_path, table)
    save_figure(plot_partition_versus_periodic(frames, kind), figure_path)
    return table
