"""Rule accuracy_run: one knob value (or the shared default run) of the accuracy sweep."""
from dem.accuracy import run_accuracy_run_rule

sm = snakemake  # noqa: F821
base = (sm.input.restart, sm.input.state) if "restart" in sm.input.keys() else None
probe_scenes = None if sm.params.probe_scenes is None else dict(sm.params.probe_scenes)
run_accuracy_run_rule(dict(sm.params.settings), sm.params.material_path, dict(sm.params.scene), sm.params.knob,
                      sm.params.value, base, sm.output[0], sm.log[0], probe_scenes)
