"""Rule partition_subdomain_probes: a batch of subdomains of one k, each held at sigma_c under SUBC
and probed under KUBC and SUBC; resumable (a ledger of the finished subdomains)."""
from dem.partition import run_subdomain_probes_rule

sm = snakemake  # noqa: F821
run_subdomain_probes_rule(list(sm.params.states), sm.params.study, sm.params.material_path, list(sm.params.probe_scenes),
                          sm.output[0], sm.log[0])
