"""Rule subc_confine: replace the walls of a box-confined realization by SUBC at sigma_c."""
from dem.stages import run_subc_confinement_rule

sm = snakemake  # noqa: F821
run_subc_confinement_rule(sm.input.state, sm.input.restart, sm.params.study, sm.params.material_path,
                          sm.params.scene, sm.params.sigma_c, dict(sm.output), sm.log[0])
