# What accuracy costs in time: each numerical knob swept alone on one reference realization,
# the error of the results against the tightest setting beside the CPU time, a Pareto figure
# per knob and the knee of each curve next to the current default.  SUBC runs (the boundary
# knobs, alpha among them) are also probed for E, G, K and the bound ratios (accuracy.moduli);
# the realization scatter of each quantity (ensemble block; scatter_realizations for SUBC)
# stands beside its error.
#   snakemake --cores 2 accuracy
# One job per knob value (the unchanged scene, the default of every knob swept on it, runs
# once and is shared); SUBC and crushing values continue one shared start each (box or periodic
# confinement); one job per ensemble realization and per SUBC scatter realization; a local
# rule gathers the table and figures.
# Snakemake's outputs are the only cache: an interrupted sweep reruns only the unfinished values.
from dem.accuracy import (DEFAULT_RUN, PROBE_SCENES, base_kind, ensemble_sizes, plan_runs, scatter_indices,
                          study_plan, with_moduli)

ACC = STUDY["accuracy"]
ACC_DIR = f"{RESULTS}/accuracy"
# the study's scenes under the names the accuracy block speaks of (dem.accuracy.scene_for)
ACC_SCENES = {"periodic": SCENES["periodic"], "box": SCENES["box"], "subc": SCENES["subc"],
              "crushing": SCENES["isotropic_crushing"], "kubc_probe": SCENES["kubc_probe"],
              "subc_probe": SCENES["subc_probe"]}
try:
    ACC_RUNS = plan_runs(study_plan(ACC, ACC_SCENES))
except ValueError as err:
    sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'accuracy': {err}\n")
    sys.exit(1)
ACC_ENSEMBLE = list(range(max(ensemble_sizes(ACC), default=0)))
ACC_SCATTER = scatter_indices(ACC)
# the probe scenes of a SUBC run's moduli (None: not probed)
ACC_PROBE_SCENES = {name: ACC_SCENES[name] for name in PROBE_SCENES.values()} if with_moduli(ACC) else None
# the settings a measurement depends on (a change to knee_tolerance or the ensemble block
# reruns only the gathering; moduli reaches the SUBC runs as their probe scenes)
ACC_RUN_SETTINGS = {k: ACC[k] for k in ("n_grains", "sigma_c_Pa", "seed", "property_bins", "crushing_level_Pa")
                    if k in ACC}

localrules: accuracy_study, accuracy

# MPI ranks of the sweep's runs (from the study's mpi.min_grains, as every LAMMPS stage): the
# reference realization's grains; the ensemble block's realizations may have their own count
ACC_TASKS = mpi_tasks(int(ACC["n_grains"]))
ACC_ENSEMBLE_TASKS = mpi_tasks(int((ACC.get("ensemble") or {}).get("n_grains", ACC["n_grains"])))


rule accuracy_base:
    output:
        restart=f"{ACC_DIR}/base/{{kind}}.restart",
        state=f"{ACC_DIR}/base/{{kind}}.h5",
    wildcard_constraints:
        kind="subc|crushing",
    params:
        settings=as_json(ACC_RUN_SETTINGS),
        material_path=STUDY["material"],
        scenes=lambda w: as_json({k: ACC_SCENES[k] for k in ({"subc": ["box"], "crushing": ["crushing"]}[w.kind])}),
    log:
        f"{LOGS}/accuracy/base_{{kind}}.log",
    benchmark:
        f"{BENCH}/accuracy/base_{{kind}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=ACC_TASKS,
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli accuracy-base --tasks {resources.tasks}"
        " --settings {params.settings:q} --material-file {params.material_path} --scenes {params.scenes:q}"
        " --kind {wildcards.kind} --restart {output.restart} --state {output.state} --log {log}"


rule accuracy_run:
    input:
        unpack(accuracy_base_inputs),
    output:
        f"{ACC_DIR}/runs/{{scene}}/{{run}}.json",
    wildcard_constraints:
        scene="periodic|subc|crushing|box",
        run=r"default|[a-z_][a-z_0-9.]*=[-+.0-9e]+",
    params:
        settings=as_json(ACC_RUN_SETTINGS),
        material_path=STUDY["material"],
        scene=lambda w: as_json(ACC_SCENES[w.scene]),
        # the knob and its value (null, null: the default run)
        knob=lambda w: as_json(list(ACC_RUNS[(w.scene, w.run)])),
        probe_scenes=lambda w: as_json(ACC_PROBE_SCENES if base_kind(ACC_SCENES[w.scene]) == "subc" else None),
        # the shared start it continues ([restart, state]) or null
        base=lambda w, input: as_json([input.restart, input.state] if "restart" in input.keys() else None),
    log:
        f"{LOGS}/accuracy/{{scene}}/{{run}}.log",
    benchmark:
        f"{BENCH}/accuracy/{{scene}}/{{run}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=ACC_TASKS,
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli accuracy-run --tasks {resources.tasks}"
        " --settings {params.settings:q} --material-file {params.material_path} --scene {params.scene:q}"
        " --knob {params.knob:q} --probe-scenes {params.probe_scenes:q} --base {params.base:q}"
        " --output {output} --log {log}"


rule accuracy_ensemble_run:
    output:
        f"{ACC_DIR}/runs/ensemble/{{i}}.json",
    wildcard_constraints:
        i=r"\d+",
    params:
        settings=as_json({**ACC_RUN_SETTINGS, "ensemble": ACC.get("ensemble")}),
        material_path=STUDY["material"],
        scene=as_json(ACC_SCENES["periodic"]),
    log:
        f"{LOGS}/accuracy/ensemble/{{i}}.log",
    benchmark:
        f"{BENCH}/accuracy/ensemble/{{i}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=ACC_ENSEMBLE_TASKS,
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli accuracy-ensemble --tasks {resources.tasks}"
        " --settings {params.settings:q} --material-file {params.material_path} --scene {params.scene:q}"
        " --index {wildcards.i} --output {output} --log {log}"


rule accuracy_scatter_run:
    output:
        f"{ACC_DIR}/runs/scatter_subc/{{i}}.json",
    wildcard_constraints:
        i=r"\d+",
    params:
        settings=as_json({**ACC_RUN_SETTINGS, "moduli": with_moduli(ACC)}),
        material_path=STUDY["material"],
        scenes=as_json({k: ACC_SCENES[k] for k in ("box", "subc", "kubc_probe", "subc_probe")}),
    log:
        f"{LOGS}/accuracy/scatter_subc/{{i}}.log",
    benchmark:
        f"{BENCH}/accuracy/scatter_subc/{{i}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=ACC_TASKS,
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli accuracy-scatter --tasks {resources.tasks}"
        " --settings {params.settings:q} --material-file {params.material_path} --scenes {params.scenes:q}"
        " --index {wildcards.i} --output {output} --log {log}"


rule accuracy_study:
    input:
        runs=[f"{ACC_DIR}/runs/{scene}/{run}.json" for scene, run in ACC_RUNS],
        ensemble=[f"{ACC_DIR}/runs/ensemble/{i}.json" for i in ACC_ENSEMBLE],
        scatter=[f"{ACC_DIR}/runs/scatter_subc/{i}.json" for i in ACC_SCATTER],
    output:
        table=f"{ACC_DIR}/accuracy.csv",
        defaults=report(f"{ACC_DIR}/defaults.csv", caption="../report/accuracy_defaults.rst",
                        category="Accuracy and cost"),
        figures=report(directory(f"{ACC_DIR}/figures"), patterns=["{name}.png"],
                       caption="../report/accuracy_pareto.rst", category="Accuracy and cost"),
    params:
        settings=ACC,
        run_keys=list(ACC_RUNS),
        scenes=ACC_SCENES,
    log:
        f"{LOGS}/accuracy.log",
    benchmark:
        f"{BENCH}/accuracy.tsv"
    script:
        "../scripts/accuracy.py"


rule accuracy:
    input:
        rules.accuracy_study.output,
