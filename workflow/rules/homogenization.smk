# Ch. 5 "Computational homogenization without fragmentation": moduli probes under KUBC
# (upper bound) and SUBC (lower bound) from every SUBC-confined realization, then bound
# ratios, RVE size, Weibull fits and histograms of the apparent moduli.

rule moduli_probes:
    input:
        restart=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.restart",
        state=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.h5",
    output:
        f"{RESULTS}/probes/{{sigma}}/n{{n}}/r{{r}}.csv",
    params:
        scene_files=f"{STUDY['scenes']['kubc_probe']} {STUDY['scenes']['subc_probe']}",
        scene_hashes=[config_hash(SCENES["kubc_probe"]), config_hash(SCENES["subc_probe"])],
        material_file=STUDY["material"],
        sigma_c=lambda wc: pressure_from_label(wc.sigma),
        study=NAME,
    log:
        f"{LOGS}/probes/{{sigma}}/n{{n}}/r{{r}}.log",
    benchmark:
        f"{BENCH}/probes/{{sigma}}/n{{n}}/r{{r}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=lambda wc: mpi_tasks(int(wc.n)),
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli moduli-probes --tasks {resources.tasks}"
        " --state {input.state} --restart {input.restart} --scene-files {params.scene_files}"
        " --material-file {params.material_file} --sigma-c {params.sigma_c} --study {params.study}"
        " --realization-index {wildcards.r} --output {output} --log {log}"


HOMOG = f"{RESULTS}/homogenization"


rule homogenization:
    localrule: True  # a gathering rule (Snakefile)
    input:
        ensemble_paths(f"{RESULTS}/probes/{{sigma}}/n{{n}}/r{{r}}.csv", sigma=PRESSURES),
    output:
        moduli=f"{HOMOG}/moduli.csv",
        removed=f"{HOMOG}/grubbs_removed.csv",
        ratios=report(f"{HOMOG}/bound_ratios.csv", caption="../report/bound_ratios_table.rst", category="Homogenization"),
        rve=report(f"{HOMOG}/rve_size.csv", caption="../report/rve_table.rst", category="Homogenization"),
        weibull=f"{HOMOG}/moduli_weibull_fits.csv",
        violations=report(f"{HOMOG}/kubc_below_subc.csv", caption="../report/violations.rst",
                          category="Homogenization"),
        ratio_figure=report(f"{HOMOG}/bound_ratios.png", caption="../report/bound_ratios.rst",
                            category="Homogenization"),
        rve_figure=report(f"{HOMOG}/rve_size.png", caption="../report/rve_size.rst", category="Homogenization"),
        effective_figure=report(f"{HOMOG}/effective_moduli.png", caption="../report/effective_moduli.rst",
                                category="Homogenization"),
        weibull_secant=report(f"{HOMOG}/moduli_weibull_secant.png", caption="../report/moduli_weibull.rst",
                              category="Homogenization"),
        weibull_tangent=report(f"{HOMOG}/moduli_weibull_tangent.png", caption="../report/moduli_weibull.rst",
                               category="Homogenization"),
        histograms=report(directory(f"{HOMOG}/histograms"), patterns=["{name}.png"],
                          caption="../report/moduli_histograms.rst", category="Homogenization"),
    params:
        delta=STUDY["rve_delta"],
        seed=STUDY["seed"],
        reference=STUDY["rve_reference"],
    log:
        f"{LOGS}/homogenization.log",
    benchmark:
        f"{BENCH}/homogenization.tsv"
    script:
        "../scripts/homogenization.py"
