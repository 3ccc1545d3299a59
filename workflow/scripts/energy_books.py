"""Rule energy_books: energy books of one audited isotropic, one CTC and one isotropic crushing run."""
from analysis.finite_strain import energy_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    for p in energy_outputs(sm.input.isotropic, sm.input.ctc, sm.output[0], sm.input.isotropic_crushing):
        print(p)
