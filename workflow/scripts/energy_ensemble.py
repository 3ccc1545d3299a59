"""Rule energy_ensemble: mean and spread of every energy book over the audited realizations."""
from analysis.energy import ensemble_energy_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    table = ensemble_energy_outputs(sm.params.runs, list(sm.input), sm.output.table, sm.output.figure)
    print(table[["scene", "confinement_Pa", "n", "point", "realizations", "work_J_mean", "work_J_std",
                 "relative_residual_mean"]].to_string(index=False))
