"""How long Snakemake takes to build a study's DAG: a dry run per study, timed.

usage: python benchmarks/dag_build.py [STUDY ...] [--root DIR] [--graph DIR]

Dry-runs each study (default: ci, demo, paper) with ``snakemake -n --quiet rules`` from the
project directory ``--root`` (the paper study through the cluster profile
workflow/profiles/slurm, as a cluster invocation builds it; the others through the default
profile) and appends one row per study to ``benchmarks/out/dag_build.csv``: study, profile,
jobs, wall s, CPU s of the Snakemake process (user + system, from the OS), the machine (host,
CPU count, load average at the start: the machine may be shared, the CPU time is the number to
compare) and the Snakemake version.

``--graph DIR`` writes instead the study's job graph as ``DIR/<study>.dag.txt``: every job
(rule, wildcards, outputs) and every dependency edge between jobs, one per line, sorted (from
the job list of ``snakemake -n -F``), so that two versions of the workflow can be compared
with ``diff``: the same lines, the same jobs, outputs and dependencies.
"""
from __future__ import annotations

import argparse
import csv
import os
import platform
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

STUDIES = ("ci", "demo", "paper")
CLUSTER_STUDIES = {"paper"}  # dry-run through the SLURM profile (the cost the issue is about)
TABLE = Path("benchmarks/out/dag_build.csv")
COLUMNS = ["study", "profile", "jobs", "wall_s", "cpu_s", "host", "cpus", "load_1min", "snakemake", "date"]
COUNT = re.compile(r"^(\w+)\s+(\d+)\s*$", re.M)  # a line of Snakemake's job statistics


def project_env(root: Path) -> dict:
    """The environment of a Snakemake run in ``root``: its own ``dem`` and ``analysis`` first."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(root / "workflow"), str(root)])}


def snakemake_version() -> str:
    from importlib.metadata import version
    return version("snakemake")


def snakemake_command(study: str, *args: str) -> list[str]:
    cmd = [sys.executable, "-m", "snakemake", *args, "--configfile", f"inputs/studies/{study}.yaml"]
    if study in CLUSTER_STUDIES:
        cmd += ["--profile", "workflow/profiles/slurm"]
    return cmd


def dry_run(study: str, root: Path) -> dict:
    """One timed dry run of ``study`` in ``root``: a row of the table (wall and CPU s of the
    Snakemake process, the job count of its job statistics) plus ``rules``, the job count per
    rule.  Raises RuntimeError with the end of Snakemake's stderr if the dry run fails."""
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(snakemake_command(study, "-n", "--quiet", "rules"), cwd=root, env=project_env(root),
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"dry run of {study} failed:\n{out.stderr[-3000:]}")
    counts = dict(COUNT.findall(out.stdout))  # the statistics are printed twice: the same table
    if "total" not in counts:
        raise RuntimeError(f"dry run of {study}: no job statistics in its output")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"study": study, "profile": "slurm" if study in CLUSTER_STUDIES else "default",
            "jobs": int(counts.pop("total")), "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
            "host": platform.node(), "cpus": os.cpu_count(), "load_1min": round(load, 2),
            "snakemake": snakemake_version(), "date": time.strftime("%Y-%m-%d %H:%M"),
            "rules": {rule: int(n) for rule, n in counts.items()}}


def append_row(row: dict, table: Path) -> None:
    """Append ``row`` to the CSV ``table`` (header written with the first row)."""
    table.parent.mkdir(parents=True, exist_ok=True)
    new = not table.exists()
    with table.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerow(row)


def dry_run_jobs(study: str, root: Path, profile: str | None = None) -> list[dict]:
    """Every job of ``study``'s DAG, from the job list of ``snakemake -n -F`` (run in ``root``,
    through ``profile`` if given, else the default one): dicts with ``rule``, ``wildcards``
    (the printed text), ``wildcard`` (name -> value), ``input`` and ``output`` (lists of paths),
    ``benchmark`` (path or None), ``threads`` (int) and ``resources`` (name -> text, as
    Snakemake prints them).  Raises RuntimeError with the end of Snakemake's stderr if the dry
    run fails."""
    cmd = [sys.executable, "-m", "snakemake", "-n", "-F", "--cores", "1", "--configfile", f"inputs/studies/{study}.yaml"]
    if profile:
        cmd += ["--profile", profile]
    out = subprocess.run(cmd, cwd=root, env=project_env(root), capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"dry run of {study} failed:\n{out.stderr[-3000:]}")
    jobs = []
    for line in out.stdout.splitlines():
        head = re.match(r"(?:local)?rule (\w+):$", line)
        if head:
            jobs.append({"rule": head.group(1), "wildcards": "", "wildcard": {}, "input": [], "output": [],
                         "benchmark": None, "threads": 1, "resources": {}})
            continue
        field = re.match(r"    (input|output|wildcards|benchmark|threads|resources): (.*)$", line)
        if not (field and jobs):
            continue
        key, value = field.groups()
        job = jobs[-1]
        if key == "wildcards":
            job["wildcards"] = value
            job["wildcard"] = dict(item.split("=", 1) for item in value.split(", ") if "=" in item)
        elif key in ("input", "output"):
            job[key] = value.split(", ")
        elif key == "benchmark":
            job["benchmark"] = value
        elif key == "threads":
            job["threads"] = int(value)
        else:
            job["resources"] = dict(item.split("=", 1) for item in value.split(", ") if "=" in item)
    if not jobs:
        raise RuntimeError(f"dry run of {study}: no jobs in its output")
    return jobs


def job_name(job: dict) -> str:
    """A job named by its rule and wildcards (independent of job ids)."""
    return f"{job['rule']} [{job['wildcards']}]"


def job_graph(study: str, root: Path) -> list[str]:
    """Sorted lines of the study's DAG, independent of job ids and of the order of the
    printout: ``job <rule> [<wildcards>] -> <output files, sorted>`` for every job and
    ``edge <job> <- <job producing one of its inputs>`` for every dependency (from
    :func:`dry_run_jobs`; a job is named by its rule and wildcards)."""
    jobs = dry_run_jobs(study, root)
    names = [job_name(job) for job in jobs]
    producer = {path: name for job, name in zip(jobs, names) for path in job["output"]}
    lines = {f"job {name} -> {' '.join(sorted(job['output']))}" for job, name in zip(jobs, names)}
    lines |= {f"edge {name} <- {producer[path]}" for job, name in zip(jobs, names) for path in job["input"]
              if path in producer}
    return sorted(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("studies", nargs="*", default=list(STUDIES))
    parser.add_argument("--root", default=".", help="project directory to run in (default: here)")
    parser.add_argument("--graph", metavar="DIR", help="write each study's sorted job graph to DIR instead")
    args = parser.parse_args(argv)
    root = Path(args.root).resolve()
    for study in args.studies:
        if args.graph:
            lines = job_graph(study, root)
            path = Path(args.graph) / f"{study}.dag.txt"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text("\n".join(lines) + "\n")
            print(f"{study}: {sum(line.startswith('job ') for line in lines)} jobs -> {path}")
            continue
        row = dry_run(study, root)
        append_row(row, root / TABLE)
        print(", ".join(f"{k}={row[k]}" for k in COLUMNS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
