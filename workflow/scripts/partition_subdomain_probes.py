"""Rule partition_subdomain_probes: one subdomain as a realization (SUBC confinement, KUBC probes)."""
from dem.partition import run_subdomain_probes_rule

sm = snakemake  # noqa: F821
run_subdomain_probes_rule(sm.input[0], sm.params.study, sm.params.material_path, sm.params.subc_scene,
                          sm.params.probe_scene, sm.output[0], sm.log[0])
