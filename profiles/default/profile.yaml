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
# over 10 s: one timer per chain every 10 s.  Not a minute: the timer is not a daemon thread,
# so Snakemake exits only when the last one fires; under "6000/1m" every local run sat idle for
# a minute after its last job (60 two-second jobs on 2 cores: 134 s wall under 6000/1m, 77 s
# under 1000/10s, 75 s under 100/1s; main-process CPU 3.8, 3.9 and 4.6 s).  (A workflow-profile
# key: it applies to cluster runs as well, where it allows bursts of 1000 submissions in 10 s.)
max-jobs-per-timespan: "1000/10s"
