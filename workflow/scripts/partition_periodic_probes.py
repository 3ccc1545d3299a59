"""Rule partition_periodic_probes: the strain probes of one confined periodic cell."""
from dem.periodic_probe import run_periodic_probes_rule

sm = snakemake  # noqa: F821
run_periodic_probes_rule(sm.input.state, sm.input.restart, sm.params.study, sm.params.material_path,
                         sm.params.scene, sm.params.sigma_c, int(sm.wildcards.r), sm.output[0], sm.log[0])
