"""Rule accuracy_ensemble_run: the confinement of one realization of the ensemble-size sweep."""
from dem.accuracy import run_accuracy_ensemble_rule

sm = snakemake  # noqa: F821
run_accuracy_ensemble_rule(dict(sm.params.settings), sm.params.material_path, dict(sm.params.scene),
                           int(sm.wildcards.i), sm.output[0], sm.log[0])
