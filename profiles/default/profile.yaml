# Local runs.  Snakemake loads this workflow profile by itself on every run: it looks for
# profiles/default beside the Snakefile (`--workflow-profile none` turns it off).  It is also
# loaded under `--profile workflow/profiles/slurm`, so it sets nothing the cluster profile needs
# to set (resources live there and in the rules).
# No `cores:` here: it would also cap the threads of every cluster job; local commands give
# --cores (the README's do).
printshellcmds: true
rerun-incomplete: true
keep-going: false
show-failed-logs: true
