"""Rule partition_comparison: partition realizations against periodic cells per k, table and figure."""
from analysis.partition import partition_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    by_k = {int(k): (list(v["partition"]), list(v["periodic"])) for k, v in sm.params.by_k.items()}
    table = partition_outputs(by_k, sm.output.table, sm.output.figure)
    print(table.to_string(index=False))
