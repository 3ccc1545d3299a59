"""Rules hep_*: one HEP stage step (tables and figures) into the rule's output folder."""
from analysis import hep_stage
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
out, settings = sm.output[0], dict(sm.params.settings)
if settings.get("n_workers", 1) == 0:
    settings["n_workers"] = sm.threads  # 0: the cores Snakemake gave this job, not the node's
with logging_to(sm.log[0]):
    step = sm.rule.removeprefix("hep_")
    if step == "library_curves":
        hep_stage.library_step(sm.input[0], settings, out)
    elif step == "bulk_calibration":
        hep_stage.bulk_step(sm.input.curves, sm.input.library, settings, out)
    else:
        step_function = {"deviatoric_calibration": hep_stage.deviatoric_step,
                         "moga_calibration": hep_stage.moga_step,
                         "realization_calibration": hep_stage.realization_step}[step]
        step_function(sm.input.curves, sm.input.bulk, settings, out)
