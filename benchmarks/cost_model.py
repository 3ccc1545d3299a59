"""What a study costs before it runs: per-rule cost laws fitted to measured jobs, applied to a
study's dry-run DAG (core-hours, critical path, SLURM runtimes and memory per rule).

usage: python benchmarks/cost_model.py [--measured demo] [--bench-root DIR ...] [--study paper]
                                       [--out benchmarks/out/cost_model] [--markdown]

1. The measured jobs: the dry-run job list of the ``--measured`` study (default demo, through
   the default profile) names each job's benchmark file; those found under a ``--bench-root``
   (a project directory a run of that study finished in; default: here) give the job's CPU
   seconds (Snakemake's ``cpu_time``: user + system of the job's processes, the number that
   does not depend on the machine's load; its wall ``s`` where cpu_time is missing), its peak
   memory (``max_rss``, MB) and, from the wildcard ``n``, the grain count.
2. The cost law of each rule: core seconds = c0 + k n^beta, c0 (s) the start-up of a job and
   k n^beta its stepping, non-negative least squares over its measured jobs where it has jobs
   at two grain counts or more.  beta is not fitted but follows from the physics
   (``--exponent``, default 4/3): a time step costs ~n (short-range contacts), and the steps to
   equilibrium, to a probe's end or along a path follow the wave-transit time of the window,
   ~ its edge in grains, n^(1/3).  Small jobs are start-up dominated, so a free power law
   fitted at n <= 1e3 (its exponent ``b_free`` is in the table, as a diagnostic) would
   extrapolate far too cheap.  Peak memory = c + d n (MB).  A rule measured at one grain count
   n0 takes the law of its twin (``comminuted_confine``: ``confine``) scaled to its own jobs, or
   else scales its whole median job as (n / n0)^beta (an upper bound); one without an ``n``
   wildcard costs its median measured job whatever the study.
3. The study's jobs (``--study``, default paper, through the SLURM profile for paper as a
   cluster invocation builds it): each job's core seconds from its rule's law at its ``n``,
   its cores (``resources.tasks`` x threads) and its wall time (core seconds / cores: ideal
   parallel efficiency, an optimistic bound; the mpi_scaling benchmark measures the real one).

Writes ``<out>/fits.csv`` (the law of each rule and the grain counts it was fitted over),
``<out>/<study>_rules.csv`` (jobs, core-hours, largest job wall time, the extrapolation
factor beyond the measured grain counts, and the SLURM runtime and memory that follow: twice
the largest job's wall time, 1.5 times its memory), ``<out>/<study>_slurm_resources.yaml`` (the
``set-resources`` block those give, for the cluster profile), ``<out>/cost_vs_n.png`` and prints
the study's total core-hours and its critical path (the longest chain of dependent jobs in wall
time); ``--markdown`` prints that summary as the README's cost table.  A law extrapolated far beyond its grain counts is flagged; a run of the scaling study at
larger n, passed as another ``--bench-root``, narrows it.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from dag_build import CLUSTER_STUDIES, dry_run_jobs, job_name  # noqa: E402

OUT = Path("benchmarks/out/cost_model")
# SLURM requests from the estimate: room for the machine and the realization scatter
RUNTIME_SAFETY, MEMORY_SAFETY, MIN_RUNTIME_MIN, MIN_MEM_MB = 2.0, 1.5, 10, 1000
# beyond this factor of the largest measured grain count a law is an extrapolation to flag
EXTRAPOLATION_FLAG = 10.0
# machines the wall-time bound is printed for: this workstation, a node, four nodes, a share of a cluster
CORE_COUNTS = (2, 16, 64, 1024)


def read_benchmark(path: Path) -> dict | None:
    """The last row of a Snakemake benchmark TSV as floats (s, cpu_time, max_rss, ...), or None."""
    if not path.is_file():
        return None
    lines = [line.split("\t") for line in path.read_text().splitlines() if line.strip()]
    if len(lines) < 2:
        return None
    row = dict(zip(lines[0], lines[-1]))
    out = {}
    for key, value in row.items():
        try:
            out[key] = float(value)
        except ValueError:
            pass
    return out


def job_cores(job: dict) -> int:
    """The cores a job runs on: its MPI tasks (``resources.tasks``) times its threads."""
    try:
        tasks = int(job["resources"].get("tasks", 1))
    except ValueError:
        tasks = 1
    return max(1, tasks) * max(1, int(job.get("threads", 1)))


def grain_count(job: dict) -> int | None:
    value = job["wildcard"].get("n")
    return int(value) if value is not None and value.isdigit() else None


# wildcards that name a copy of the same work (a realization, a batch), not a different kind
COPY_WILDCARDS = {"n", "r", "i", "b", "s"}


def law_key(job: dict) -> str:
    """A job's kind: its rule and the wildcards that change what it computes (scene, pressure,
    boundary), not the grain count or which realization it is."""
    kind = [f"{k}={v}" for k, v in sorted(job["wildcard"].items()) if k not in COPY_WILDCARDS]
    return f"{job['rule']} [{', '.join(kind)}]" if kind else job["rule"]


def measured_samples(jobs: list[dict], roots: list[Path]) -> dict[str, list[dict]]:
    """rule or kind (:func:`law_key`) -> [{'n', 'core_s', 'rss_mb'}] for the jobs whose
    benchmark file is under a root (every job counts for its rule and for its kind)."""
    samples = defaultdict(list)
    for job in jobs:
        if not job["benchmark"]:
            continue
        for root in roots:
            bench = read_benchmark(root / job["benchmark"])
            if bench is None:
                continue
            core_s = bench.get("cpu_time") or bench.get("s", 0.0) * job_cores(job)
            if core_s > 0:
                sample = {"n": grain_count(job), "core_s": core_s, "rss_mb": bench.get("max_rss", math.nan)}
                samples[job["rule"]].append(sample)
                if law_key(job) != job["rule"]:
                    samples[law_key(job)].append(sample)
            break
    return samples


def fit_law(samples: list[dict], beta: float) -> dict:
    """The cost law of one rule from its samples: c0 (s), k (s per n^beta), beta (core s = c0 +
    k n^beta), ``b_free`` (the exponent of a free log-log fit, a diagnostic), rss c, d (MB =
    c + d n), the grain counts fitted over and the number of jobs.  Without two grain counts:
    c0 = the median job, k = 0."""
    ns = np.array([s["n"] if s["n"] is not None else np.nan for s in samples], float)
    cost = np.array([s["core_s"] for s in samples], float)
    rss = np.array([s["rss_mb"] for s in samples], float)
    known = np.isfinite(ns)
    law = {"jobs": len(samples), "n_min": float(np.nanmin(ns)) if known.any() else math.nan,
           "n_max": float(np.nanmax(ns)) if known.any() else math.nan, "beta": beta,
           "c0": float(np.median(cost)), "k": 0.0, "b_free": math.nan,
           "rss_c": float(np.nanmax(rss)) if np.isfinite(rss).any() else math.nan, "rss_d": 0.0}
    if known.any() and len(np.unique(ns[known])) == 1:
        n0 = float(ns[known][0])
        # start-up and per-grain memory growth from the rules measured at two sizes or more
        # (pool_single_size): scaling all of a small job with n would scale its start-up too
        law.update(c0=math.nan, k=math.nan, n0=n0, median=float(np.median(cost[known])), rss_d=math.nan)
    elif known.any():
        from scipy.optimize import nnls
        design = np.column_stack([np.ones(known.sum()), ns[known] ** beta])
        (c0, k), _ = nnls(design, cost[known])
        b_free, _ = np.polyfit(np.log(ns[known]), np.log(cost[known]), 1)
        law.update(c0=float(c0), k=float(k), b_free=float(b_free))
        good = known & np.isfinite(rss)
        if len(np.unique(ns[good])) >= 2:
            d, c = np.polyfit(ns[good], rss[good], 1)
            law.update(rss_c=float(c), rss_d=float(max(d, 0.0)))
    return law


# a rule that runs another rule's stage on other grains (the comminuted ensembles rerun the
# virgin stages on the crush-up PSD): its law has the shape of that rule's
TWIN_PREFIX = "comminuted_"


def pool_single_size(laws: dict) -> None:
    """Complete the laws fitted at one grain count n0 (c0 NaN).  A rule with a twin fitted at
    several grain counts (``comminuted_confine`` -> ``confine``) takes the twin's law scaled to
    its own median job at n0 (one measurement cannot split start-up from stepping; the twin's
    shape can).  Without one, the whole median job scales as (n / n0)^beta: an upper bound, as a
    SLURM request must be.  Memory: the steepest per-grain growth of the laws fitted at several
    grain counts (MB per grain, an upper bound)."""
    slope = max((law["rss_d"] for law in laws.values() if math.isfinite(law["rss_d"])), default=0.0)
    for key, law in laws.items():
        if math.isfinite(law["c0"]):
            continue
        median, n0 = law.pop("median"), law.pop("n0")
        rule = key.split(" [")[0]
        twin = laws.get(rule[len(TWIN_PREFIX):]) if rule.startswith(TWIN_PREFIX) else None
        if twin is not None and math.isfinite(twin["c0"]) and twin["k"] > 0:
            factor = median / (twin["c0"] + twin["k"] * n0 ** twin["beta"])
            law["c0"], law["k"] = factor * twin["c0"], factor * twin["k"]
        else:
            law["c0"], law["k"] = 0.0, median / n0 ** law["beta"]
        law["rss_d"] = slope


def job_estimate(job: dict, law: dict | None) -> dict:
    """Core seconds, wall seconds (ideal scaling over the job's cores) and peak MB of one job."""
    if law is None:
        return {"core_s": math.nan, "wall_s": math.nan, "rss_mb": math.nan}
    n = grain_count(job)
    core_s = law["c0"] + (law["k"] * n ** law["beta"] if n is not None else 0.0)
    rss = law["rss_c"] + law["rss_d"] * (n or 0)
    return {"core_s": core_s, "wall_s": core_s / job_cores(job), "rss_mb": rss}


def job_dependencies(jobs: list[dict]) -> tuple[list[list[int]], list[list[int]], list[int]]:
    """The job graph of dry-run jobs by index: (parents of each job, sorted; children of each
    job; a topological order, parents before children).  Raises RuntimeError on a cycle."""
    producer = {path: i for i, job in enumerate(jobs) for path in job["output"]}
    parents = [sorted({producer[p] for p in job["input"] if p in producer and producer[p] != i})
               for i, job in enumerate(jobs)]
    children = [[] for _ in jobs]
    indegree = [len(p) for p in parents]
    for i, ps in enumerate(parents):
        for p in ps:
            children[p].append(i)
    order, ready = [], [i for i, d in enumerate(indegree) if d == 0]
    while ready:
        i = ready.pop()
        order.append(i)
        for c in children[i]:
            indegree[c] -= 1
            if indegree[c] == 0:
                ready.append(c)
    if len(order) != len(jobs):
        raise RuntimeError("the job graph has a cycle")
    return parents, children, order


def critical_path(jobs: list[dict], wall: list[float]) -> tuple[float, list[int]]:
    """The longest chain of dependent jobs by wall time: (its length in s, its job indices)."""
    parents, _, order = job_dependencies(jobs)
    finish, before = [0.0] * len(jobs), [None] * len(jobs)
    for i in order:
        start = 0.0
        for p in parents[i]:
            if finish[p] > start:
                start, before[i] = finish[p], p
        finish[i] = start + (wall[i] if math.isfinite(wall[i]) else 0.0)
    last = int(np.argmax(finish))
    chain = [last]
    while before[chain[-1]] is not None:
        chain.append(before[chain[-1]])
    return finish[last], chain[::-1]


def duration(seconds: float) -> str:
    """A wall time in the unit that reads best (s, min, h, days)."""
    if not math.isfinite(seconds):
        return "unknown"
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:,.1f} {unit}"
    return f"{seconds:.0f} s"


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def figure(path: Path, samples: dict, laws: dict, n_max: float) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5))
    for rule, law in sorted(laws.items()):
        if " [" in rule:
            continue  # the kinds of a rule: the figure shows the rule's law
        points = [(s["n"], s["core_s"]) for s in samples[rule] if s["n"] is not None]
        if law["k"] == 0 or not points:
            continue
        n, c = np.array(points, float).T
        line, = ax.loglog(n, c, "o", ms=4)
        grid = np.geomspace(n.min(), max(n_max, n.max()), 50)
        fitted = f"free fit b = {law['b_free']:.2f}" if math.isfinite(law["b_free"]) else "one size"
        ax.loglog(grid, law["c0"] + law["k"] * grid ** law["beta"], "-", color=line.get_color(),
                  label=f"{rule} ({fitted})")
        ax.axvline(n.max(), color=line.get_color(), lw=0.3, ls=":")
    ax.set_xlabel("grains per realization n (-)")
    ax.set_ylabel("CPU time per job (core s)")
    ax.set_title("Measured jobs (points), cost laws c0 + k n^beta (lines),\nextrapolated past the dotted lines", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def hours(value: float) -> str:
    return f"{value:,.0f}" if value >= 10 else f"{value:.2g}"


def print_markdown(args, jobs, rows, total, length, chain, wall) -> None:
    """The README's cost table: totals, the rules with most core-hours, the critical path."""
    print(f"{args.study} study: {len(jobs):,} jobs, {hours(total)} core-hours (cost laws from the {args.measured} "
          f"run's benchmark files, `python benchmarks/cost_model.py --markdown`); at least "
          + ", ".join(f"{duration(max(length, total * 3600.0 / c))} on {c} cores" for c in CORE_COUNTS[1:]) + ".\n")
    print("| rule | jobs | largest n | core-hours | largest job (wall, its cores) | extrapolated |")
    print("|---|---|---|---|---|---|")
    ranked = sorted((r for r in rows if r["core_hours"] != ""), key=lambda r: -float(r["core_hours"]))
    for r in ranked[:8]:
        print(f"| {r['rule']} | {r['jobs']:,} | {r['n_max'] or '-'} | {hours(float(r['core_hours']))} | "
              f"{duration(float(r['largest_job_wall_h']) * 3600.0)} | "
              f"{'x' + format(r['extrapolation_factor'], 'g') if r['flag'] == 'extrapolated' else '-'} |")
    print(f"\nCritical path ({duration(length)}, ideal parallel efficiency): "
          + " → ".join(f"{jobs[i]['rule']} ({duration(wall[i])})" for i in chain))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--measured", default="demo", help="the study whose finished run is measured")
    parser.add_argument("--bench-root", action="append", default=None,
                        help="project directory holding that run's benchmarks/out (repeatable; default: here)")
    parser.add_argument("--study", default="paper", help="the study to cost")
    parser.add_argument("--root", default=".", help="project directory to dry-run in")
    parser.add_argument("--out", default=str(OUT))
    parser.add_argument("--markdown", action="store_true", help="print the README's cost table")
    parser.add_argument("--exponent", type=float, default=4.0 / 3.0,
                        help="beta of the cost law c0 + k n^beta (default 4/3: n per step, n^(1/3) steps)")
    args = parser.parse_args(argv)
    root = Path(args.root).resolve()
    roots = [Path(r).resolve() for r in (args.bench_root or [str(root)])]
    out = Path(args.out)

    samples = measured_samples(dry_run_jobs(args.measured, root), roots)
    if not samples:
        sys.stderr.write(f"no benchmark files of study '{args.measured}' under {', '.join(map(str, roots))}: "
                         f"run it first (README) or name its directory with --bench-root\n")
        return 1
    laws = {rule: fit_law(s, args.exponent) for rule, s in samples.items()}
    pool_single_size(laws)
    write_csv(out / "fits.csv", [{"rule": rule, **{k: (round(v, 6) if isinstance(v, float) else v)
                                                    for k, v in law.items()}} for rule, law in sorted(laws.items())])

    profile = "workflow/profiles/slurm" if args.study in CLUSTER_STUDIES else None
    jobs = dry_run_jobs(args.study, root, profile)
    # a job's own kind where it was measured (a crushing path costs more than a plain one),
    # else its rule's law
    estimates = [job_estimate(job, laws.get(law_key(job), laws.get(job["rule"]))) for job in jobs]
    by_rule = defaultdict(list)
    for job, est in zip(jobs, estimates):
        by_rule[job["rule"]].append((job, est))
    rows, resources, unmeasured = [], {}, []
    for rule, members in sorted(by_rule.items()):
        law = laws.get(rule)  # the rule's law, for the table (estimates use the kind's)
        if law is None:
            unmeasured.append(rule)
        ns = [grain_count(j) for j, _ in members if grain_count(j) is not None]
        wall_max = max((e["wall_s"] for _, e in members), default=math.nan)
        rss_max = max((e["rss_mb"] for _, e in members), default=math.nan)
        factor = (max(ns) / law["n_max"]) if (law and ns and law["k"] and law["n_max"] > 0) else 1.0
        row = {"rule": rule, "jobs": len(members), "n_min": min(ns) if ns else "", "n_max": max(ns) if ns else "",
               "measured_jobs": law["jobs"] if law else 0,
               "extrapolation_factor": round(factor, 1),
               "flag": "extrapolated" if factor > EXTRAPOLATION_FLAG else ("unmeasured" if law is None else ""),
               "core_hours": round(sum(e["core_s"] for _, e in members) / 3600.0, 3) if law else "",
               "largest_job_wall_h": round(wall_max / 3600.0, 4) if law else "",
               "largest_job_rss_mb": round(rss_max, 1) if law else ""}
        if law and math.isfinite(wall_max):
            row["slurm_runtime_min"] = max(MIN_RUNTIME_MIN, math.ceil(RUNTIME_SAFETY * wall_max / 60.0))
            row["slurm_mem_mb"] = max(MIN_MEM_MB, math.ceil(MEMORY_SAFETY * rss_max / 100.0) * 100)
            resources[rule] = {"runtime": row["slurm_runtime_min"], "mem_mb": row["slurm_mem_mb"]}
        else:
            row["slurm_runtime_min"], row["slurm_mem_mb"] = "", ""
        rows.append(row)
    write_csv(out / f"{args.study}_rules.csv", rows)
    with (out / f"{args.study}_slurm_resources.yaml").open("w") as f:
        f.write(f"# set-resources from benchmarks/cost_model.py (measured: {args.measured}); merge into the profile\n")
        f.write("set-resources:\n")
        for rule, res in sorted(resources.items()):
            f.write(f"  {rule}:\n    runtime: {res['runtime']}\n    mem_mb: {res['mem_mb']}\n")
    wall = [e["wall_s"] for e in estimates]
    length, chain = critical_path(jobs, wall)
    figure(out / "cost_vs_n.png", samples, laws,
           max((grain_count(j) or 0) for j in jobs) or 1.0)

    total = sum(e["core_s"] for e in estimates if math.isfinite(e["core_s"])) / 3600.0
    if args.markdown:
        print_markdown(args, jobs, rows, total, length, chain, wall)
        return 0
    print(f"{args.study}: {len(jobs)} jobs, {total:,.1f} core-hours from the laws of '{args.measured}' "
          f"({len(laws)} rules measured)")
    if unmeasured:
        print(f"  not measured (no cost): {', '.join(unmeasured)}")
    flagged = [r["rule"] for r in rows if r["flag"] == "extrapolated"]
    if flagged:
        print(f"  extrapolated more than {EXTRAPOLATION_FLAG:g}x beyond the measured grain counts: {', '.join(flagged)}")
    print(f"  critical path: {duration(length)} of wall time (ideal parallel efficiency), {len(chain)} jobs:")
    for i in chain:
        print(f"    {job_name(jobs[i])}: {duration(wall[i])} on {job_cores(jobs[i])} cores")
    measured = sum(x["core_s"] for k, v in samples.items() if " [" not in k for x in v) / 3600.0
    if args.study == args.measured:
        print(f"  (the measured jobs themselves: {measured:,.2f} core-hours)")
    for cores in CORE_COUNTS:
        print(f"  on {cores} cores: at least {duration(max(length, total * 3600.0 / cores))} "
              f"(the longer of the critical path and core-hours / cores)")
    print(f"  tables and figure in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
