"""Rule partition_comparison: partition realizations against periodic cells, table and figure."""
from analysis.partition import partition_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    table = partition_outputs(list(sm.input.partition), list(sm.input.periodic), sm.output.table, sm.output.figure)
    print(table.to_string(index=False))
