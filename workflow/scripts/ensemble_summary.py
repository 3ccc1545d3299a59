"""Rule ensemble_summary: the table of all confinement runs and the window/porosity figure."""
from analysis.ensemble import ensemble_statistics, summary_table
from analysis.figures import window_and_porosity_figure
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    table = summary_table(list(sm.input))
    table.to_csv(sm.output.table, index=False)
    ensemble_statistics(table).to_csv(sm.output.statistics, index=False)
    window_and_porosity_figure(table, sm.output.figure)
