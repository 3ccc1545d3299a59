"""The measured times of a workflow run, as the README's timing table shows them.

usage: python benchmarks/run_times.py STUDY [--root DIR] [--markdown]

Reads the benchmark files Snakemake wrote for every job of the study
(``benchmarks/out/<study>/**.tsv``: wall seconds ``s``, ``cpu_time``, ``max_rss`` MiB) and the
newest Snakemake log of the run (``.snakemake/log/*.snakemake.log``: start and end stamps of
the run), and prints the run's wall time, the number of jobs, their summed wall and CPU time,
and the ten rules with the most job time.  With ``--markdown`` it prints the README row and the
per-rule table instead.  The README's numbers come from this script on a fresh clone, never by hand.
"""
from __future__ import annotations

import argparse
import datetime as dt
import re
import sys
from pathlib import Path

import pandas as pd

STAMP = re.compile(r"^\[(\w{3} \w{3}\s+\d+ \d\d:\d\d:\d\d \d{4})\]", re.M)


def job_table(root: Path, study: str) -> pd.DataFrame:
    """One row per job benchmark file: rule folder, wall s, CPU s, peak RSS MiB."""
    rows = []
    base = root / "benchmarks/out" / study
    for tsv in sorted(base.rglob("*.tsv")):
        table = pd.read_csv(tsv, sep="\t")
        if table.empty:
            continue
        rel = tsv.relative_to(base)
        stage = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        rows.append({"stage": stage, "job": str(rel), "wall_s": float(table["s"].iloc[-1]),
                     "cpu_s": float(pd.to_numeric(table["cpu_time"], errors="coerce").iloc[-1]),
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study")
    parser.add_argument("--root", default=".", help="project directory of the run (default: here)")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    root = Path(args.root)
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
