"""Rule comminuted_ensemble_summary: window size and porosity of virgin against comminuted ensembles."""
from analysis.comminution import comminuted_window_outputs, tables_by_level
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    csvs = tables_by_level(sm.input.virgin, sm.input.comminuted, sm.params.comminuted_levels_Pa)
    stats = comminuted_window_outputs(csvs, sm.output.table, sm.output.statistics, sm.output.figure)
    print(stats.to_string(index=False))
