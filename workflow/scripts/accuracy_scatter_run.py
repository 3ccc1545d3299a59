"""Rule accuracy_scatter_run: the SUBC default run of one more realization (realization scatter)."""
from dem.accuracy import run_accuracy_scatter_rule

sm = snakemake  # noqa: F821
run_accuracy_scatter_rule(dict(sm.params.settings), sm.params.material_path, dict(sm.params.scenes),
                          int(sm.wildcards.i), sm.output[0], sm.log[0])
