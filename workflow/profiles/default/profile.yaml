# Local runs (snakemake picks this profile up from workflow/profiles/default automatically).
cores: 2
printshellcmds: true
rerun-incomplete: true
keep-going: false
show-failed-logs: true
default-resources:
  mpi: "mpiexec"
