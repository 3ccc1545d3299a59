"""Rule partition_subdomain_probes: a batch of subdomains of one k, each held under KUBC and probed."""
from dem.partition import run_subdomain_probes_rule

sm = snakemake  # noqa: F821
run_subdomain_probes_rule(list(sm.params.states), sm.params.study, sm.params.material_path, sm.params.probe_scene,
                          sm.output[0], sm.log[0])
