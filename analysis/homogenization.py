"""The homogenization stage: probe rows -> moduli table -> bounds, RVE size, figures.

Probe rows come from :func:`dem.probes.run_probes` (one row per realization x boundary x
modulus kind with E_Pa, G_Pa, K_Pa, window_size_m, porosity, ...).  They are put into the
moduli-table format of :mod:`analysis.ensemble` (columns n, realization, confinement_Pa,
boundary 'KUBC'|'SUBC', kind 'secant'|'tangent', E, G, K in Pa, window in m, porosity),
outliers are marked by the iterated Grubbs test (and listed, never dropped silently), and
the bound ratios, RVE sizes, Weibull fits and KUBC >= SUBC violations are tabulated.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis import ensemble, figures


def moduli_table(probe_rows: pd.DataFrame) -> pd.DataFrame:
    """Probe rows (dem.probes) in the analysis.ensemble moduli-table format."""
    t = probe_rows
    return pd.DataFrame({
        "n": t["n_grains"].astype(int), "realization": t["realization"].astype(int),
        "confinement_Pa": t["sigma_c_Pa"].astype(float), "boundary": t["boundary"].str.upper(),
        "kind": t["modulus_kind"], "E": t["E_Pa"], "G": t["G_Pa"], "K": t["K_Pa"],
        "window": t["window_size_m"], "porosity": t["porosity"],
    })


def homogenization_outputs(probe_csvs, delta: float, seed: int, tables: dict, figure_paths: dict,
                           histogram_dir, reference: dict | None = None) -> dict:
    """Every table and figure of the stage.

    tables: output CSV paths 'moduli', 'removed', 'ratios', 'rve', 'weibull', 'violations';
    figure_paths: 'ratios', 'rve', 'effective', 'weibull_secant', 'weibull_tangent';
    histogram_dir: folder for the per-n, per-confinement modulus histograms.
    reference: the study's ``rve_reference`` (the dissertation's RVE; see `ensemble.rve_table`).
    Returns the DataFrames by the same names.
    """
    from dem.tables import write_table

    rows = pd.concat([pd.read_csv(p) for p in probe_csvs], ignore_index=True)
    marked, removed = ensemble.mark_outliers(moduli_table(rows))
    ratios = ensemble.bound_ratio_table(marked, seed=seed)
    out = {"moduli": marked, "removed": removed, "ratios": ratios,
           "rve": ensemble.rve_table(ratios, delta=delta, reference=reference), "weibull": ensemble.weibull_fit_table(marked),
           "violations": ensemble.kubc_subc_violations(marked)}
    for name, table in out.items():
        write_table(tables[name], table)
    figures.bound_ratio_figure(ratios, figure_paths["ratios"], delta=delta)
    figures.rve_figure(out["rve"], figure_paths["rve"])
    figures.effective_moduli_figure(marked, figure_paths["effective"])
    for kind in ("secant", "tangent"):
        figures.weibull_fit_figure(marked, figure_paths[f"weibull_{kind}"], kind=kind)
    Path(histogram_dir).mkdir(parents=True, exist_ok=True)
    figures.moduli_histograms(marked, histogram_dir)
    return out
