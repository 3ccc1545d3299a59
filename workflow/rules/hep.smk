# Ch. 6: the HEP continuum model — library fit response, then genetic-algorithm calibration
# to the DEM ensemble curves of the finite-strain stage (bulk SOGA with pairwise sweeps on the
# isotropic crush-up curve, deviatoric SOGA per confinement and NSGA-II on the CTC curves,
# per-realization bulk fits on every realization's own isotropic curve).

HEP = STUDY["hep"]
HEP_DIR = f"{RESULTS}/hep"
HEP_CURVES = HEP.get("curves", {})
HEP_N = HEP_CURVES.get("n_grains", max(FS["sizes"]))
if HEP_N not in FS["sizes"]:
    sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'hep.curves.n_grains': {HEP_N} is not one of "
                     f"finite_strain.sizes {FS['sizes']} (the calibrations read that ensemble's curves)\n")
    sys.exit(1)
HEP_ISOTROPIC = f"{CURVES}/{HEP_CURVES.get('isotropic', 'isotropic_crushing')}_n{HEP_N}"
HEP_CTC = f"{CURVES}/{HEP_CURVES.get('ctc', 'ctc_crushing')}_n{HEP_N}.csv"
# Worker processes of a GA step: the study's hep.settings.n_workers, or with 0 every core the job
# is given (--cores locally, which caps it; the profile's set-threads on a cluster).
HEP_THREADS = HEP["settings"].get("n_workers", 1) or (workflow.cores if isinstance(workflow.cores, int) else 1)


rule hep_library_curves:
    input:
        HEP["library"],
    output:
        report_figures(f"{HEP_DIR}/library", "../report/hep_library.rst", "HEP model"),
    params:
        settings=HEP["settings"],
    log:
        f"{LOGS}/hep/library.log",
    benchmark:
        f"{BENCH}/hep/library.tsv"
    script:
        "../scripts/hep_step.py"


rule hep_bulk_calibration:
    input:
        curves=f"{HEP_ISOTROPIC}.csv",
        library=HEP["library"],
    output:
        report_figures(f"{HEP_DIR}/bulk", "../report/hep_bulk.rst", "HEP model"),
    params:
        settings=HEP["settings"],
    log:
        f"{LOGS}/hep/bulk.log",
    benchmark:
        f"{BENCH}/hep/bulk.tsv"
    threads: HEP_THREADS
    script:
        "../scripts/hep_step.py"


use rule hep_bulk_calibration as hep_deviatoric_calibration with:
    input:
        curves=HEP_CTC,
        bulk=f"{HEP_DIR}/bulk",
    output:
        report_figures(f"{HEP_DIR}/deviatoric", "../report/hep_deviatoric.rst", "HEP model"),
    log:
        f"{LOGS}/hep/deviatoric.log",
    benchmark:
        f"{BENCH}/hep/deviatoric.tsv"


use rule hep_deviatoric_calibration as hep_moga_calibration with:
    output:
        report_figures(f"{HEP_DIR}/moga", "../report/hep_moga.rst", "HEP model"),
    log:
        f"{LOGS}/hep/moga.log",
    benchmark:
        f"{BENCH}/hep/moga.tsv"


use rule hep_deviatoric_calibration as hep_realization_calibration with:
    input:
        curves=f"{HEP_ISOTROPIC}_realizations.csv",
        bulk=f"{HEP_DIR}/bulk",
    output:
        report_figures(f"{HEP_DIR}/realizations", "../report/hep_realizations.rst", "HEP model"),
    log:
        f"{LOGS}/hep/realizations.log",
    benchmark:
        f"{BENCH}/hep/realizations.tsv"


# NSGA-II trades the confinements' losses against each other: it needs two or more
HEP_MOGA = [rules.hep_moga_calibration.output] if len(FS["ctc_confinements_Pa"]) > 1 else []


rule hep:
    input:
        rules.hep_library_curves.output,
        rules.hep_bulk_calibration.output,
        rules.hep_deviatoric_calibration.output,
        HEP_MOGA,
        rules.hep_realization_calibration.output,
