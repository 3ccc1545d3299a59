"""Rule comminuted_homogenization: moduli and bound ratios of virgin against comminuted ensembles."""
from analysis.comminution import comminuted_comparison_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    csvs = {None: list(sm.input.virgin)}
    for level, path in zip(sm.params.comminuted_levels_Pa, sm.input.comminuted):
        csvs.setdefault(level, []).append(path)
    table = comminuted_comparison_outputs(csvs, sm.params.seed, sm.output.table, sm.output.figure)
    print(table[table.kind == "secant"].to_string(index=False))
