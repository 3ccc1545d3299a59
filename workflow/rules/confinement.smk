# Step 3: confinement of every realization to sigma_c in a walled box (internal compaction)
# and in a periodic cell; then the ensemble summary table and its figure.

rule confine:
    input:
        f"{RESULTS}/realizations/n{{n}}/r{{r}}.h5",
    output:
        state=f"{RESULTS}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.h5",
        restart=f"{RESULTS}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.restart",
        summary=f"{RESULTS}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.summary.csv",
        history=f"{RESULTS}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.history.csv",
    params:
        # what the run depends on (a change reruns it); the scene file's content is tracked
        # through its hash
        scene_file=lambda wc: STUDY["scenes"][wc.boundary],
        scene_hash=lambda wc: config_hash(SCENES[wc.boundary]),
        material_file=STUDY["material"],
        seed=STUDY["seed"],
        bins=f"{STUDY['property_bins']['youngs_modulus']} {STUDY['property_bins']['friction']}",
        sigma_c=lambda wc: pressure_from_label(wc.sigma),
        study=NAME,
    log:
        f"{LOGS}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.log",
    benchmark:
        f"{BENCH}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=lambda wc: mpi_tasks(int(wc.n)),
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli confine --tasks {resources.tasks}"
        " --realization {input} --scene-file {params.scene_file} --material-file {params.material_file}"
        " --sigma-c {params.sigma_c} --study {params.study} --seed {params.seed} --bins {params.bins}"
        " --realization-index {wildcards.r} --state {output.state} --restart {output.restart}"
        " --summary {output.summary} --history {output.history} --log {log}"


rule ensemble_summary:
    localrule: True  # a gathering rule (Snakefile)
    input:
        ensemble_paths(f"{RESULTS}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.summary.csv",
                       boundary=["box", "periodic"], sigma=PRESSURES),
    output:
        table=f"{RESULTS}/tables/confinement_summary.csv",
        statistics=f"{RESULTS}/tables/confinement_ensemble_statistics.csv",
        figure=report(f"{RESULTS}/figures/window_size_and_porosity.png",
                      caption="../report/window_size_and_porosity.rst", category="Ensembles"),
    log:
        f"{LOGS}/ensemble_summary.log",
    benchmark:
        f"{BENCH}/ensemble_summary.tsv"
    script:
        "../scripts/ensemble_summary.py"
