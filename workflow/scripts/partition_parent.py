"""Rule partition_parent: cut the confined periodic parent into k^3 subdomain states."""
from dem.partition import run_partition_rule

sm = snakemake  # noqa: F821
run_partition_rule(sm.input[0], sm.params.study, sm.params.material_path, sm.params.scene, int(sm.params.k),
                   list(sm.output.states), sm.output.table, sm.log[0])
