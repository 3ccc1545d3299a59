# Ch. 6: the HEP continuum model — library fit response, then genetic-algorithm calibration
# to ensemble curves (bulk SOGA with pairwise sweeps, deviatoric SOGA per confinement, NSGA-II,
# per-realization bulk fits).  Until the finite-strain stage provides DEM ensemble curves the
# calibrations read stand-in curves made from a known parameter set (rule hep_synthetic_curves).

HEP = STUDY["hep"]
HEP_DIR = f"{RESULTS}/hep"


def hep_rule_dir(step):
    return report(directory(f"{HEP_DIR}/{step}"), patterns=["{name}.png"],
                  caption=f"../report/hep_{step}.rst", category="HEP model")


rule hep_library_curves:
    input:
        HEP["library"],
    output:
        hep_rule_dir("library"),
    params:
        settings=HEP["settings"],
    log:
        f"{LOGS}/hep/library.log",
    benchmark:
        f"{BENCH}/hep/library.tsv"
    script:
        "../scripts/hep_step.py"


rule hep_synthetic_curves:
    input:
        HEP["library"],
    output:
        directory(f"{HEP_DIR}/synthetic"),
    params:
        settings=HEP["settings"],
    log:
        f"{LOGS}/hep/synthetic.log",
    benchmark:
        f"{BENCH}/hep/synthetic.tsv"
    script:
        "../scripts/hep_step.py"


rule hep_bulk_calibration:
    input:
        curves=f"{HEP_DIR}/synthetic",
        library=HEP["library"],
    output:
        hep_rule_dir("bulk"),
    params:
        settings=HEP["settings"],
    log:
        f"{LOGS}/hep/bulk.log",
    benchmark:
        f"{BENCH}/hep/bulk.tsv"
    script:
        "../scripts/hep_step.py"


use rule hep_bulk_calibration as hep_deviatoric_calibration with:
    input:
        curves=f"{HEP_DIR}/synthetic",
        bulk=f"{HEP_DIR}/bulk",
    output:
        hep_rule_dir("deviatoric"),
    log:
        f"{LOGS}/hep/deviatoric.log",
    benchmark:
        f"{BENCH}/hep/deviatoric.tsv"


use rule hep_deviatoric_calibration as hep_moga_calibration with:
    output:
        hep_rule_dir("moga"),
    log:
        f"{LOGS}/hep/moga.log",
    benchmark:
        f"{BENCH}/hep/moga.tsv"


use rule hep_deviatoric_calibration as hep_realization_calibration with:
    output:
        hep_rule_dir("realizations"),
    log:
        f"{LOGS}/hep/realizations.log",
    benchmark:
        f"{BENCH}/hep/realizations.tsv"


rule hep:
    input:
        rules.hep_library_curves.output,
        rules.hep_bulk_calibration.output,
        rules.hep_deviatoric_calibration.output,
        rules.hep_moga_calibration.output,
        rules.hep_realization_calibration.output,
