# Throughput benchmark: bare LAMMPS versus the engine on the same dense packing.
# Run it with:  snakemake --cores 1 benchmark

rule benchmark_throughput:
    output:
        f"{RESULTS}/benchmarks/throughput.csv",
    params:
        study=study_subset("seed", "property_bins", "benchmark"),
        material_path=STUDY["material"],
        scenes={"box": SCENES["box"], "periodic": SCENES["periodic"]},
    log:
        f"{LOGS}/benchmarks/throughput.log",
    benchmark:
        f"{BENCH}/benchmark_throughput.tsv"
    script:
        "../scripts/benchmark_throughput.py"


rule benchmark:
    input:
        rules.benchmark_throughput.output,
