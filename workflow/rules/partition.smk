# Ch. 3 "iterative domain partitioning" and ch. 5: one confined periodic realization of the
# study's partition.n_grains is cut into k^3 subdomains; each becomes a realization (SUBC
# confinement at sigma_c from the cut, then the KUBC strain probes); periodic cells of the
# same grain count, drawn as fresh realizations, get the periodic-cell strain probes; the two
# modulus distributions are compared (mean, spread, Wasserstein distance, KS test).
#
# KUBC, not the full KUBC + SUBC set: the periodic probe prescribes a strain and measures the
# contact stress, as KUBC does, so the comparison is like with like at half the probe cost;
# SUBC stress probes of the small free aggregates a partition gives (tens of grains in the
# ci study) do not reach equilibrium reliably.

PART = STUDY.get("partition")
PARTITION_TARGETS = []

if PART:
    PART_SIGMA = pressure_label(PART["confinement_Pa"])
    PART_K = PART["k"]
    PART_PARENT = f"{RESULTS}/confined/periodic/{PART_SIGMA}/n{PART['n_grains']}/r{PART['parent_realization']}"
    # periodic cells hold the mean grain count of a subdomain
    PART_CELL_N = max(2, round(PART["n_grains"] / PART_K ** 3))
    PART_SUBDOMAINS = list(range(PART_K ** 3))
    PARTITION = f"{RESULTS}/partition"

    wildcard_constraints:
        s=r"\d+",

    rule partition_parent:
        input:
            f"{PART_PARENT}.h5",
        output:
            states=expand(f"{PARTITION}/subdomains/s{{s}}.h5", s=PART_SUBDOMAINS),
            table=f"{PARTITION}/subdomains.csv",
        params:
            study=study_subset("seed"),
            material_path=STUDY["material"],
            scene=SCENES["periodic"],
            k=PART_K,
        log:
            f"{LOGS}/partition/partition_parent.log",
        benchmark:
            f"{BENCH}/partition/partition_parent.tsv"
        script:
            "../scripts/partition_parent.py"

    rule partition_subdomain_probes:
        input:
            f"{PARTITION}/subdomains/s{{s}}.h5",
        output:
            f"{PARTITION}/probes/subdomain/s{{s}}.csv",
        params:
            study=study_subset("seed"),
            material_path=STUDY["material"],
            subc_scene=SCENES["subc"],
            probe_scene=SCENES["kubc_probe"],
        log:
            f"{LOGS}/partition/subdomain/s{{s}}.log",
        benchmark:
            f"{BENCH}/partition/subdomain/s{{s}}.tsv"
        script:
            "../scripts/partition_subdomain_probes.py"

    rule partition_periodic_probes:
        input:
            state=f"{RESULTS}/confined/periodic/{{sigma}}/n{{n}}/r{{r}}.h5",
            restart=f"{RESULTS}/confined/periodic/{{sigma}}/n{{n}}/r{{r}}.restart",
        output:
            f"{PARTITION}/probes/periodic/{{sigma}}/n{{n}}/r{{r}}.csv",
        params:
            study=study_subset("seed"),
            material_path=STUDY["material"],
            scene=SCENES["periodic_probe"],
            sigma_c=lambda wc: pressure_from_label(wc.sigma),
        log:
            f"{LOGS}/partition/periodic/{{sigma}}/n{{n}}/r{{r}}.log",
        benchmark:
            f"{BENCH}/partition/periodic/{{sigma}}/n{{n}}/r{{r}}.tsv"
        script:
            "../scripts/partition_periodic_probes.py"

    rule partition_comparison:
        input:
            partition=expand(f"{PARTITION}/probes/subdomain/s{{s}}.csv", s=PART_SUBDOMAINS),
            periodic=expand(f"{PARTITION}/probes/periodic/{PART_SIGMA}/n{PART_CELL_N}/r{{r}}.csv",
                            r=range(PART["realizations"])),
        output:
            table=report(f"{PARTITION}/partition_versus_periodic.csv", caption="../report/partition_table.rst",
                         category="Partitioning"),
            figure=report(f"{PARTITION}/partition_versus_periodic.png", caption="../report/partition_figure.rst",
                          category="Partitioning"),
        log:
            f"{LOGS}/partition/partition_comparison.log",
        benchmark:
            f"{BENCH}/partition/partition_comparison.tsv"
        script:
            "../scripts/partition_comparison.py"

    PARTITION_TARGETS = rules.partition_comparison.output
