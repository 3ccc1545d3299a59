# Ch. 3 step 4 / ch. 4: the walls of each box-confined realization are replaced by static
# uniform boundary conditions (SUBC) on the alpha-shape surface at sigma_c I.

rule subc_confine:
    input:
        state=f"{RESULTS}/confined/box/{{sigma}}/n{{n}}/r{{r}}.h5",
        restart=f"{RESULTS}/confined/box/{{sigma}}/n{{n}}/r{{r}}.restart",
    output:
        state=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.h5",
        restart=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.restart",
        history=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.history.csv",
        summary=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.summary.csv",
        surface=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.surface.vtk",
        grains=f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.grains.dump",
    params:
        # what the run depends on (a change reruns it); the scene file's content is tracked
        # through its hash
        study=NAME,
        seed=STUDY["seed"],
        material_file=STUDY["material"],
        scene_file=STUDY["scenes"]["subc"],
        scene_hash=config_hash(SCENES["subc"]),
        sigma_c=lambda wc: pressure_from_label(wc.sigma),
    log:
        f"{LOGS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.log",
    benchmark:
        f"{BENCH}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=lambda wc: mpi_tasks(int(wc.n)),
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli subc-confine --tasks {resources.tasks}"
        " --box-state {input.state} --box-restart {input.restart} --scene-file {params.scene_file}"
        " --material-file {params.material_file} --sigma-c {params.sigma_c} --study {params.study}"
        " --seed {params.seed} --state {output.state} --restart {output.restart} --history {output.history}"
        " --summary {output.summary} --surface {output.surface} --grains {output.grains} --log {log}"


rule subc_summary:
    localrule: True  # a gathering rule (Snakefile)
    input:
        summaries=ensemble_paths(f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.summary.csv", sigma=PRESSURES),
        histories=ensemble_paths(f"{RESULTS}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.history.csv", sigma=PRESSURES),
    output:
        table=f"{RESULTS}/tables/subc_confinement_summary.csv",
        figure=report(f"{RESULTS}/figures/subc_confinement_histories.png",
                      caption="../report/subc_confinement_histories.rst", category="Micro-boundaries"),
    log:
        f"{LOGS}/subc_summary.log",
    benchmark:
        f"{BENCH}/subc_summary.tsv"
    script:
        "../scripts/subc_summary.py"
