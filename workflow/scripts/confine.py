"""Rule confine: confine one realization to sigma_c in a walled box or a periodic cell."""
from dem.confine import run_confinement_rule

sm = snakemake  # noqa: F821
run_confinement_rule(
    realization_path=sm.input[0], study=sm.params.study, material_path=sm.params.material_path,
    scene=sm.params.scene, sigma_c=sm.params.sigma_c, realization=int(sm.wildcards.r),
    outputs=dict(sm.output), log_path=sm.log[0])
