"""Rule internal_porosity_variants: double-porosity variants of the isotropic crush-up, table and figure."""
from analysis.finite_strain import internal_porosity_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    table = internal_porosity_outputs(sm.params.values, list(sm.input), sm.output.table, sm.output.figure)
    print(table.to_string(index=False))
