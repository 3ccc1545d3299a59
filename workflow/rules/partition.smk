# Ch. 3 "iterative domain partitioning" and ch. 5: one confined periodic realization of the
# study's partition.n_grains is cut into k^3 subdomains for every k of partition.k; each
# subdomain becomes a realization at the periodic cells' stress: its cut state (below sigma_c,
# the contacts across the faces are gone) is held under SUBC traction -sigma_c I until its
# contact stress is sigma_c within the SUBC probe scene's stress tolerance, and from that
# state come the KUBC strain probes and the SUBC stress probes (dem.partition.probe_subdomain,
# dem.probes.run_probes).  Periodic cells of the same grain count, drawn as fresh
# realizations, get the periodic-cell strain probes; per k and per boundary (KUBC, SUBC) the
# two modulus distributions are compared (mean, spread, Wasserstein distance, KS test), the
# held stress of both beside every row.
#
# A subdomain whose hold or probes do not reach the probe scene's tolerances (small SUBC
# aggregates: the traction at the grain centres has a net moment, whose rigid-body
# acceleration the unbalanced-force ratio counts) gives rows with status 'hold_unsettled' /
# 'probe_unsettled' and nan moduli; the comparison counts and leaves them out.
#
# The subdomain counts (k^3) are known when the DAG is built: the subdomains of one k are
# probed in ceil(k^3 / partition.subdomains_per_job) jobs (default one), each looping over its
# subdomains, since a job's start-up (~2.3 s) costs more than a small subdomain's probes.  A
# job commits each finished subdomain's rows to a ledger (dem.run.Ledger) in <output>.work, so
# a killed job, run again, probes only the rest (tests/reliability/test_partition_resume.py).

PART = STUDY.get("partition")
PARTITION_TARGETS = []

if PART:
    from dem.partition import subdomain_batches

    PART_SIGMA = pressure_label(PART["confinement_Pa"])
    PART_KS = list(PART["k"])
    PART_PARENT = f"{RESULTS}/confined/periodic/{PART_SIGMA}/n{PART['n_grains']}/r{PART['parent_realization']}"
    # periodic cells hold the mean grain count of a subdomain
    PART_CELL_N = {k: max(2, round(PART["n_grains"] / k ** 3)) for k in PART_KS}
    PART_BATCHES = {k: subdomain_batches(k ** 3, PART.get("subdomains_per_job")) for k in PART_KS}
    PARTITION = f"{RESULTS}/partition"
    PART_PERIODIC = {k: [f"{PARTITION}/probes/periodic/{PART_SIGMA}/n{PART_CELL_N[k]}/r{r}.csv"
                         for r in range(PART["realizations"])] for k in PART_KS}
    PART_SUBDOMAIN_PROBES = {k: [f"{PARTITION}/k{k}/probes/b{b}.csv" for b in range(len(PART_BATCHES[k]))]
                             for k in PART_KS}

    wildcard_constraints:
        k=r"\d+",
        b=r"\d+",

    rule partition_parent:
        input:
            f"{PART_PARENT}.h5",
        output:
            # the tables first: the probe jobs' inputs, found by a scan of this list
            tables=[f"{PARTITION}/k{k}/subdomains.csv" for k in PART_KS],
            states=[f"{PARTITION}/k{k}/subdomains/s{s}.h5" for k in PART_KS for s in range(k ** 3)],
        params:
            study=study_subset("seed"),
            material_path=STUDY["material"],
            scene=SCENES["periodic"],
            ks=PART_KS,
        log:
            f"{LOGS}/partition/partition_parent.log",
        benchmark:
            f"{BENCH}/partition/partition_parent.tsv"
        script:
            "../scripts/partition_parent.py"

    # The batch's subdomain states are named in params, its input is the k's subdomain table
    # (written by the same partition_parent job, so the dependency is the same): Snakemake finds
    # the producer of an input file by scanning that rule's outputs one by one, and
    # partition_parent has k^3 of them (5425 in the paper study; 15 M pattern matches per DAG).
    rule partition_subdomain_probes:
        input:
            table=f"{PARTITION}/k{{k}}/subdomains.csv",
        output:
            f"{PARTITION}/k{{k}}/probes/b{{b}}.csv",
        params:
            states=lambda wc: [f"{PARTITION}/k{wc.k}/subdomains/s{s}.h5" for s in PART_BATCHES[int(wc.k)][int(wc.b)]],
            study=study_subset("seed"),
            material_path=STUDY["material"],
            # KUBC first: its secant moduli size the SUBC stress increments (dem.probes)
            probe_scenes=as_json([SCENES["kubc_probe"], SCENES["subc_probe"]]),
        log:
            f"{LOGS}/partition/k{{k}}/subdomain_probes_b{{b}}.log",
        benchmark:
            f"{BENCH}/partition/k{{k}}/subdomain_probes_b{{b}}.tsv"
        resources:
            mpi="mpiexec",
            tasks=lambda wc: mpi_tasks(PART_CELL_N[int(wc.k)]),  # a subdomain holds about PART_CELL_N grains
        shell:
            "{resources.mpi} -n {resources.tasks} python -m dem.cli subdomain-probes --tasks {resources.tasks}"
            " --states {params.states} --study {params.study[study]} --seed {params.study[seed]}"
            " --material-file {params.material_path} --probe-scenes {params.probe_scenes:q} --output {output} --log {log}"

    rule partition_periodic_probes:
        input:
            state=f"{RESULTS}/confined/periodic/{{sigma}}/n{{n}}/r{{r}}.h5",
            restart=f"{RESULTS}/confined/periodic/{{sigma}}/n{{n}}/r{{r}}.restart",
        output:
            f"{PARTITION}/probes/periodic/{{sigma}}/n{{n}}/r{{r}}.csv",
        params:
            study=study_subset("seed"),
            material_path=STUDY["material"],
            scene=as_json(SCENES["periodic_probe"]),
            sigma_c=lambda wc: pressure_from_label(wc.sigma),
        log:
            f"{LOGS}/partition/periodic/{{sigma}}/n{{n}}/r{{r}}.log",
        benchmark:
            f"{BENCH}/partition/periodic/{{sigma}}/n{{n}}/r{{r}}.tsv"
        resources:
            mpi="mpiexec",
            tasks=lambda wc: mpi_tasks(int(wc.n)),
        shell:
            "{resources.mpi} -n {resources.tasks} python -m dem.cli periodic-probes --tasks {resources.tasks}"
            " --state {input.state} --restart {input.restart} --study {params.study[study]} --seed {params.study[seed]}"
            " --material-file {params.material_path} --scene {params.scene:q} --sigma-c {params.sigma_c}"
            " --realization-index {wildcards.r} --output {output} --log {log}"

    rule partition_comparison:
        localrule: True  # a gathering rule (Snakefile)
        input:
            partition=[p for k in PART_KS for p in PART_SUBDOMAIN_PROBES[k]],
            periodic=[p for k in PART_KS for p in PART_PERIODIC[k]],
        output:
            table=report(f"{PARTITION}/partition_versus_periodic.csv", caption="../report/partition_table.rst",
                         category="Partitioning"),
            figure=report(f"{PARTITION}/partition_versus_periodic.png", caption="../report/partition_figure.rst",
                          category="Partitioning"),
        params:
            # the probe tables of each k: its subdomains' and its periodic cells'
            by_k={k: {"partition": PART_SUBDOMAIN_PROBES[k], "periodic": PART_PERIODIC[k]} for k in PART_KS},
        log:
            f"{LOGS}/partition/partition_comparison.log",
        benchmark:
            f"{BENCH}/partition/partition_comparison.tsv"
        script:
            "../scripts/partition_comparison.py"

    PARTITION_TARGETS = rules.partition_comparison.output
