"""Rule partition_parent: cut the confined periodic parent into k^3 subdomain states for every k."""
from dem.partition import run_partition_rule

sm = snakemake  # noqa: F821
run_partition_rule(sm.input[0], sm.params.study, sm.params.material_path, sm.params.scene, list(sm.params.ks),
                   list(sm.output.states), list(sm.output.tables), sm.log[0])
