# What accuracy costs in time: each numerical knob swept alone on one reference realization,
# the error of the results against the tightest setting beside the CPU time, a Pareto figure
# per knob and the knee of each curve next to the current default.
#   snakemake --cores 1 accuracy

ACC = STUDY["accuracy"]


rule accuracy_study:
    output:
        table=f"{RESULTS}/accuracy/accuracy.csv",
        defaults=report(f"{RESULTS}/accuracy/defaults.csv", caption="../report/accuracy_defaults.rst",
                        category="Accuracy and cost"),
        figures=report(directory(f"{RESULTS}/accuracy/figures"), patterns=["{name}.png"],
                       caption="../report/accuracy_pareto.rst", category="Accuracy and cost"),
    params:
        settings=ACC,
        material_path=STUDY["material"],
        scenes={"periodic": STUDY["scenes"]["periodic"], "box": STUDY["scenes"]["box"],
                "subc": STUDY["scenes"]["subc"], "crushing": STUDY["scenes"]["isotropic_crushing"]},
    log:
        f"{LOGS}/accuracy.log",
    benchmark:
        f"{BENCH}/accuracy.tsv"
    script:
        "../scripts/accuracy.py"


rule accuracy:
    input:
        rules.accuracy_study.output,
