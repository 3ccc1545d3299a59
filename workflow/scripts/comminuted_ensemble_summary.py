"""Rule comminuted_ensemble_summary: window size and porosity of virgin against comminuted ensembles."""
from analysis.comminution import comminuted_window_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    csvs = {None: list(sm.input.virgin)}
    for level, path in zip(sm.params.comminuted_levels_Pa, sm.input.comminuted):
        csvs.setdefault(level, []).append(path)
    stats = comminuted_window_outputs(csvs, sm.output.table, sm.output.statistics, sm.output.figure)
    print(stats.to_string(index=False))
