# Cluster runs through the Snakemake SLURM executor plugin:
#   snakemake --profile workflow/profiles/slurm --configfile inputs/studies/paper.yaml
# Resources per rule live here (not in the rules), as the Snakemake docs advise.  Runtimes of
# the LAMMPS rules: twice the largest job's wall time from the cost model (python
# benchmarks/cost_model.py: laws fitted to the demo run's benchmark files, extrapolated to 5e6
# grains), capped at two days; a job that outlives its limit is resubmitted (retries) and
# resumes from its checkpoints or probe ledger in <output>.work/.  Memory stays at 2 GB per
# rank: at the demo's n <= 1e3 a job's peak memory is the interpreter's ~190 MB, so its growth
# with n is not measured there (a 1e4/1e5 run of the scaling study would measure it).  The LAMMPS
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
  # no cpus_per_task here: the plugin then asks for a job's threads as --cpus-per-task
set-resources:
  source_model:
    mem_mb: 16000
    runtime: 240
  confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 1843
  subc_confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 1015
  moduli_probes:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 1554
  comminuted_source:  # the comminuted ensembles reuse the rules above under these names
    mem_mb: 16000
    runtime: 240
  comminuted_confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 1610
  comminuted_subc_confine:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 682
  comminuted_moduli_probes:
    mpi: "srun"
    mem_mb_per_cpu: 2000
    runtime: 1525
  isotropic_path:
    mpi: "srun"
    mem_mb: 4000
    runtime: 2880
  ctc_path:
    mpi: "srun"
    mem_mb: 4000
    runtime: 60
  internal_porosity_path:
    mpi: "srun"
    mem_mb: 4000
    runtime: 205
  partition_periodic_probes:
    mpi: "srun"
  partition_subdomain_probes:
    mpi: "srun"
  hep_bulk_calibration:
    runtime: 120
  hep_realization_calibration:
    runtime: 240
# The GA steps run hep.settings.n_workers processes, with 0 as many as the job's threads: the
# plugin asks SLURM for that many CPUs (cpus_per_task follows threads).
set-threads:
  hep_bulk_calibration: 16
  hep_deviatoric_calibration: 16
  hep_moga_calibration: 16
  hep_realization_calibration: 16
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
