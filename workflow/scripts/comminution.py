"""Rule comminution: PSD evolution, Wasserstein table and crushed mass of the crush-up runs."""
import numpy as np

from analysis.comminution import comminution_outputs
from dem.provenance import logging_to
from dem.tables import write_table
from dem.state import read_state

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    initial = np.concatenate([read_state(p)[0]["diameter"] for p in sm.input.realizations])
    tables = comminution_outputs(list(sm.input.psd), [tuple(run) for run in sm.params.runs], initial,
                                 {"psd": sm.output.psd_figure, "crushing": sm.output.crushing_figure})
    write_table(sm.output.crushing_table, tables["crushing"])
    write_table(sm.output.wasserstein_table, tables["wasserstein"])
    print(tables["crushing"].to_string(index=False))
