"""Rule subc_summary: the table of SUBC confinements and their time series figure."""
import pandas as pd

from analysis.figures import subc_history_figure
from dem.provenance import logging_to
from dem.state import read_table
from dem.tables import write_table

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    table = pd.concat([read_table(p) for p in sm.input.summaries], ignore_index=True)
    write_table(sm.output.table, table)
    subc_history_figure(list(sm.input.histories), sm.output.figure)
