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
# Snakemake's scheduler, after each pass, arms a timer of one rate-limit timespan that starts
# another pass, and every finished job starts one more such chain: under the default limit
# (100/1s) a run of N jobs ends with ~N passes a second, which made the main process cost
# about 12 % of the ci study's CPU time.  The same average rate (100 jobs a second) counted
# over a minute: one timer a minute per chain.  (A workflow-profile key: it applies to cluster
# runs as well, where it allows bursts of up to 6000 submissions a minute.)
max-jobs-per-timespan: "6000/1m"
