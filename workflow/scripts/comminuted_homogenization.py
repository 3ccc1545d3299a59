"""Rule comminuted_homogenization: moduli and bound ratios of virgin against comminuted ensembles."""
from analysis.comminution import comminuted_comparison_outputs, tables_by_level
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    csvs = tables_by_level(sm.input.virgin, sm.input.comminuted, sm.params.comminuted_levels_Pa)
    table = comminuted_comparison_outputs(csvs, sm.params.seed, sm.output.table, sm.output.figure)
    print(table[table.kind == "secant"].to_string(index=False))
