# Cluster runs through the Snakemake SLURM executor plugin:
#   snakemake --profile workflow/profiles/slurm --configfile inputs/studies/paper.yaml
# Resources per rule live here (not in the rules), as the Snakemake docs advise.  The LAMMPS
# rules of large realizations ask for MPI tasks (resources.tasks, set in the rule from the
# study's mpi section); the plugin maps tasks to --ntasks and runs them with srun.
executor: slurm
jobs: 500
latency-wait: 60
rerun-incomplete: true
retries: 1
printshellcmds: true
default-resources:
  slurm_partition: "compute"
  mem_mb: 4000
  # A constant: the SLURM plugin requests no disk, and Snakemake's default disk_mb
  # (twice the input size) stats every input of every job at each DAG build.
  disk_mb: 1000
  runtime: 60
  cpus_per_task: 1
set-resources:
  source_model:
    mem_mb: 16000
    runtime: 240
  confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 720
  subc_confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 720
  moduli_probes:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 720
  comminuted_source:  # the comminuted ensembles reuse the rules above under these names
    mem_mb: 16000
    runtime: 240
  comminuted_confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 720
  comminuted_subc_confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 720
  comminuted_moduli_probes:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 720
  hep_bulk_calibration:
    cpus_per_task: 16
    runtime: 120
  hep_realization_calibration:
    cpus_per_task: 16
    runtime: 240
# Many small realization jobs: drawing a realization takes seconds, so they are grouped
# and submitted 200 to a SLURM job.  The comminuted draws are grouped 10 to a job: Snakemake
# checks a group by walking every job's upstream once per member, so the check costs
# (members)^2 x (upstream jobs); a comminuted draw has ~300 upstream jobs (the crush-up paths,
# their confinements and draws), a virgin draw one (the source model).  At 200 a group that
# check was most of the paper DAG's build time (profiled); at 10 it is ~5 % of it.
groups:
  realization: draw
  comminuted_realization: comminuted_draw  # its own group: it depends on the crush-up of 'draw' jobs
group-components:
  draw: 200
  comminuted_draw: 10
