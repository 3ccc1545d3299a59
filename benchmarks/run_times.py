"""The measured times of a workflow run, as the README's timing table shows them.

usage: python benchmarks/run_times.py STUDY [--root DIR] [--markdown]
       python benchmarks/run_times.py STUDY --predict DIR [--cores 2]

Reads the benchmark files Snakemake wrote for every job of the study
(``benchmarks/out/<study>/**.tsv``: wall seconds ``s``, ``cpu_time``, ``max_rss`` MiB) and the
newest Snakemake log of the run (``.snakemake/log/*.snakemake.log``: start and end stamps of
the run), and prints the run's wall time, the number of jobs, their summed wall and CPU time,
and the ten rules with the most job time.  With ``--markdown`` it prints the README row and the
per-rule table instead.  The README's numbers come from this script on a fresh clone, never by hand.

Snakemake samples a job's CPU time every 0.5 s for its first 15 s of wall time and every 30 s
after that, and the file keeps the last sample: a job that ran 44 s is booked with its CPU at
15 s.  ``cpu_full_s`` extrapolates the last sample to the job's end at the rate the job
had until then (:func:`cpu_to_end`); the raw ``cpu_time`` sum is a lower bound.

``--predict DIR`` costs the study as it is now (its dry-run DAG from the inputs here) with the
jobs measured in the finished run of the same study in DIR: a job whose benchmark file is in DIR
costs its ``cpu_full_s``, any other job the median of its kind's measured jobs (rule and
non-copy wildcards, ``cost_model.law_key``), or of its rule's.  It prints, per stage, the jobs and
CPU seconds measured and predicted, the critical path, and the wall time of a greedy schedule of
the jobs on ``--cores`` cores (longest remaining chain first, job CPU as its wall time, the
Snakemake main process left out): a prediction of a run on an otherwise idle machine.
"""
from __future__ import annotations

import argparse
import datetime as dt
import heapq
import re
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cost_model import critical_path, job_dependencies, law_key  # noqa: E402
from dag_build import dry_run_jobs  # noqa: E402

# Snakemake's benchmark sampling (snakemake.benchmark: BENCHMARK_INTERVAL_SHORT, the number of
# short samples, BENCHMARK_INTERVAL)
SHORT_INTERVAL_S, SHORT_SAMPLES, LONG_INTERVAL_S = 0.5, 31, 30.0
STAMP = re.compile(r"^\[(\w{3} \w{3}\s+\d+ \d\d:\d\d:\d\d \d{4})\]", re.M)


def last_sample_s(wall_s: float) -> float:
    """Wall time (s) of the last CPU sample Snakemake took of a job that ran ``wall_s``."""
    short_end = SHORT_INTERVAL_S * (SHORT_SAMPLES - 1)  # the first sample is at 0 s
    if wall_s < short_end:
        return SHORT_INTERVAL_S * (wall_s // SHORT_INTERVAL_S)
    return short_end + LONG_INTERVAL_S * ((wall_s - short_end) // LONG_INTERVAL_S)


def cpu_to_end(wall_s: float, cpu_s: float) -> float:
    """CPU seconds of a whole job from its last sample ``cpu_s`` (taken at :func:`last_sample_s`
    of its wall time ``wall_s``), at the job's mean rate until that sample."""
    sampled = last_sample_s(wall_s)
    return cpu_s * wall_s / sampled if sampled > 0 else cpu_s


def job_table(root: Path, study: str) -> pd.DataFrame:
    """One row per job benchmark file: rule folder, wall s, CPU s (the last sample, and
    ``cpu_full_s`` extrapolated to the job's end), peak RSS MiB."""
    rows = []
    base = root / "benchmarks/out" / study
    for tsv in sorted(base.rglob("*.tsv")):
        table = pd.read_csv(tsv, sep="\t")
        if table.empty:
            continue
        rel = tsv.relative_to(base)
        stage = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        wall = float(table["s"].iloc[-1])
        cpu = float(pd.to_numeric(table["cpu_time"], errors="coerce").iloc[-1])
        rows.append({"stage": stage, "job": str(rel), "wall_s": wall, "cpu_s": cpu, "cpu_full_s": cpu_to_end(wall, cpu),
                     "max_rss_MiB": float(pd.to_numeric(table["max_rss"], errors="coerce").iloc[-1])})
    if not rows:
        raise SystemExit(f"no benchmark files under {base}: run the study first")
    return pd.DataFrame(rows)


def run_wall_seconds(root: Path) -> float:
    """Wall time of the newest Snakemake run in ``root``: last stamp minus first stamp of its log."""
    logs = sorted((root / ".snakemake/log").glob("*.snakemake.log"))
    if not logs:
        return float("nan")
    stamps = [dt.datetime.strptime(" ".join(s.split()), "%a %b %d %H:%M:%S %Y")
              for s in STAMP.findall(logs[-1].read_text())]
    return (stamps[-1] - stamps[0]).total_seconds() if len(stamps) > 1 else float("nan")


def greedy_schedule(jobs: list[dict], cost: list[float], cores: int) -> float:
    """Wall time (s) of running ``jobs`` (dry-run job dicts, ``cost`` s each on one core) on
    ``cores`` cores: whenever a core is free it takes the ready job with the longest chain of
    dependent jobs still ahead of it."""
    parents, children, order = job_dependencies(jobs)
    ahead = [0.0] * len(jobs)  # the job plus its longest chain of descendants (s)
    for i in reversed(order):
        ahead[i] = cost[i] + max((ahead[c] for c in children[i]), default=0.0)
    waiting = [len(ps) for ps in parents]
    ready = [(-ahead[i], i) for i in range(len(jobs)) if waiting[i] == 0]
    heapq.heapify(ready)
    running, now = [], 0.0  # (finish time, job)
    while ready or running:
        while ready and len(running) < cores:
            _, i = heapq.heappop(ready)
            heapq.heappush(running, (now + cost[i], i))
        now, i = heapq.heappop(running)
        for c in children[i]:
            waiting[c] -= 1
            if waiting[c] == 0:
                heapq.heappush(ready, (-ahead[c], c))
    return now


def predict(study: str, measured_root: Path, cores: int) -> pd.DataFrame:
    """Per-job CPU seconds of ``study``'s DAG as it is here, from the run in ``measured_root``
    (module docstring): one row per job (stage, rule, measured: whether its own benchmark file
    was found, cpu_full_s), plus the greedy ``cores``-core wall time and the critical path (s)
    in ``.attrs``."""
    jobs = [job for job in dry_run_jobs(study, Path(".").resolve()) if job["rule"] != "all"]
    measured = job_table(measured_root, study).set_index("job")
    base = f"benchmarks/out/{study}/"
    own, by_kind, by_rule = [], {}, {}
    for job in jobs:
        rel = job["benchmark"][len(base):] if job["benchmark"] and job["benchmark"].startswith(base) else None
        value = measured["cpu_full_s"].get(rel) if rel else None
        own.append(value)
        if value is not None:
            by_kind.setdefault(law_key(job), []).append(value)
            by_rule.setdefault(job["rule"], []).append(value)
    rows = []
    for job, value in zip(jobs, own):
        rel = job["benchmark"][len(base):] if job["benchmark"] else job["rule"]
        parts = Path(rel).parts
        cpu = value if value is not None else float(pd.Series(by_kind.get(law_key(job))
                                                              or by_rule.get(job["rule"]) or [0.0]).median())
        rows.append({"stage": parts[0] if len(parts) > 1 else Path(rel).stem, "rule": job["rule"],
                     "measured": value is not None, "cpu_full_s": cpu})
    table = pd.DataFrame(rows)
    cost = table["cpu_full_s"].tolist()
    table.attrs["wall_s"] = greedy_schedule(jobs, cost, cores)
    table.attrs["critical_path_s"] = critical_path(jobs, cost)[0]
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study")
    parser.add_argument("--root", default=".", help="project directory of the run (default: here)")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--predict", metavar="DIR", help="cost the study as it is here with the jobs of the run in DIR")
    parser.add_argument("--cores", type=int, default=2, help="cores of the predicted run (default 2)")
    args = parser.parse_args(argv)
    root = Path(args.root)
    if args.predict:
        before = job_table(Path(args.predict), args.study)
        after = predict(args.study, Path(args.predict), args.cores)
        stages = pd.DataFrame({
            "jobs_measured": before.groupby("stage")["job"].count(),
            "cpu_full_s_measured": before.groupby("stage")["cpu_full_s"].sum(),
            "jobs_predicted": after.groupby("stage")["rule"].count(),
            "cpu_full_s_predicted": after.groupby("stage")["cpu_full_s"].sum()}).fillna(0)
        stages.loc["total"] = stages.sum()
        print(stages.sort_values("cpu_full_s_measured", ascending=False).round(0).astype(int).to_string())
        print(f"measured run: {len(before)} jobs, CPU {before.cpu_s.sum():.0f} s as booked, "
              f"{before.cpu_full_s.sum():.0f} s to the jobs' ends, run wall {run_wall_seconds(Path(args.predict)):.0f} s")
        print(f"predicted: {len(after)} jobs ({(~after.measured).sum()} priced by their kind's median), "
              f"CPU {after.cpu_full_s.sum():.0f} s, critical path {after.attrs['critical_path_s']:.0f} s, "
              f"greedy {args.cores}-core schedule {after.attrs['wall_s']:.0f} s (main process not included)")
        return 0
    jobs = job_table(root, args.study)
    wall = run_wall_seconds(root)
    by_stage = (jobs.groupby("stage").agg(jobs=("job", "count"), wall_s=("wall_s", "sum"), cpu_s=("cpu_s", "sum"),
                                          max_rss_MiB=("max_rss_MiB", "max"))
                .sort_values("wall_s", ascending=False))
    if args.markdown:
        print(f"| {args.study} study end to end ({len(jobs)} jobs) | {wall / 60:.1f} min wall "
              f"({jobs.wall_s.sum() / 60:.1f} min of job wall time, {jobs.cpu_s.sum() / 60:.1f} CPU-min) |")
        print()
        print("| stage | jobs | job wall time (s) | CPU (s) | peak memory (MiB) |")
        print("|---|---|---|---|---|")
        for stage, row in by_stage.head(10).iterrows():
            print(f"| {stage} | {int(row.jobs)} | {row.wall_s:.0f} | {row.cpu_s:.0f} | {row.max_rss_MiB:.0f} |")
    else:
        print(f"study {args.study}: {len(jobs)} jobs, run wall {wall:.0f} s, job wall {jobs.wall_s.sum():.0f} s, "
              f"CPU {jobs.cpu_s.sum():.0f} s")
        print(by_stage.head(10).to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
