"""Rule accuracy_base: the shared start (box or periodic confinement) of SUBC or crushing runs."""
from dem.accuracy import run_accuracy_base_rule

sm = snakemake  # noqa: F821
run_accuracy_base_rule(dict(sm.params.settings), sm.params.material_path, dict(sm.params.scenes), sm.wildcards.kind,
                       sm.output.restart, sm.output.state, sm.log[0])
