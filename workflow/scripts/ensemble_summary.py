"""Rule ensemble_summary: the table of all confinement runs and the window/porosity figure."""
from analysis.ensemble import ensemble_statistics, summary_table
from analysis.figures import window_and_porosity_figure
from dem.provenance import logging_to
from dem.tables import write_table

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    table = summary_table(list(sm.input))
    write_table(sm.output.table, table)
    write_table(sm.output.statistics, ensemble_statistics(table))
    window_and_porosity_figure(table, sm.output.figure)
