# Steps 1-2 of the ab-initio realizations: the source model and the draws from it.

rule source_model:
    output:
        f"{RESULTS}/source/source_model.h5",
    params:
        study=study_subset("seed", "source", "material"),
        material=MATERIAL,
    log:
        f"{LOGS}/source_model.log",
    benchmark:
        f"{BENCH}/source_model.tsv"
    script:
        "../scripts/source_model.py"


rule realization:
    input:
        rules.source_model.output,
    output:
        f"{RESULTS}/realizations/n{{n}}/r{{r}}.h5",
    params:
        study=study_subset("seed"),
    log:
        f"{LOGS}/realizations/n{{n}}/r{{r}}.log",
    benchmark:
        f"{BENCH}/realizations/n{{n}}/r{{r}}.tsv"
    script:
        "../scripts/realization.py"
