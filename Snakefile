# Mesoscale sand study: LAMMPS DEM ensembles -> micro-boundaries -> homogenization -> HEP.
#
#   snakemake --cores 2                                        # the demo study (default)
#   snakemake --cores 2 --configfile inputs/studies/ci.yaml    # the CI study
#   snakemake --profile workflow/profiles/slurm --configfile inputs/studies/paper.yaml
#   snakemake --cores 2 --config seed=7                        # the demo study, one key changed
#
# Snakemake loads the workflow profile profiles/default (local settings) by itself.
# Every input (study, its material card, its scenes) is validated against the schemas in
# workflow/schemas before the DAG is built (workflow/rules/common.smk): a bad input, an
# unknown key included, stops here with one message.
#
# Rules marked `localrule: True` gather tables and figures from many small files (seconds
# each): on a cluster they run where the Snakemake main process runs, not as SLURM jobs, whose
# queue wait costs more than they do.  The cost of building the DAG of a study is measured by
# benchmarks/dag_build.py (benchmarks/out/dag_build.csv).
import sys

DEFAULT_STUDY = "inputs/studies/demo.yaml"  # the study when no --configfile is given


include: "workflow/rules/common.smk"
include: "workflow/rules/ensembles.smk"
include: "workflow/rules/confinement.smk"
include: "workflow/rules/micro_boundaries.smk"
include: "workflow/rules/homogenization.smk"
include: "workflow/rules/finite_strain.smk"
include: "workflow/rules/partition.smk"
include: "workflow/rules/hep.smk"
include: "workflow/rules/accuracy.smk"
include: "workflow/rules/benchmarks.smk"
include: "workflow/rules/comminuted.smk"


rule all:
    input:
        rules.ensemble_summary.output,
        rules.subc_summary.output,
        rules.homogenization.output,
        rules.finite_strain.input,
        rules.hep.input,
        COMMINUTED_OUTPUTS,
        PARTITION_TARGETS,
        rules.accuracy.input,  # what each numerical knob costs in time (README, "Numerical knobs")
    default_target: True
