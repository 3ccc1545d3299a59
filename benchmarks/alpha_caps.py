"""Benchmark: median wall time of dem.boundary.alpha.alpha_caps on dense polydisperse packings.

Packing: jittered cubic lattice (spacing 1 mm, jitter +-0.2 spacing, radii uniform in
[0.4, 0.65] spacing, overlaps allowed), n = round(N^(1/3)) sites per side.

Usage:
    python benchmarks/alpha_caps.py [OUT.csv] [--sizes 1e4 1e5 1e6] [--repeats 5] [--shell auto|on|off]

Writes one row per size: n_grains, n_boundary, repeats, median_s, min_s, max_s (wall),
cpu_median_s, cpu_min_s (CPU time of this process), volume_m3, closure (|sum A| / sum |A|),
shell mode, 1-minute load average, host.
"""

import argparse
import csv
import os
import platform
import statistics
import time

import numpy as np

from dem.boundary.alpha import alpha_caps


def packing(n_target, seed=0, spacing=1e-3):
    """Jittered cubic lattice with random radii; positions (N,3) m, radii (N,) m."""
    n = max(2, round(n_target ** (1 / 3)))
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = (g + rng.uniform(-0.2, 0.2, g.shape)) * spacing
    r = rng.uniform(0.4, 0.65, len(x)) * spacing
    return x, r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/alpha_caps.csv")
    ap.add_argument("--sizes", nargs="+", type=float, default=[1e4, 1e5, 1e6])
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per size (fewer for N >= 1e6)")
    ap.add_argument("--shell", choices=["auto", "on", "off"], default="auto")
    args = ap.parse_args(argv)
    shell = {"auto": None, "on": True, "off": False}[args.shell]

    # warm-up: imports and first-call allocations are not part of the per-call cost
    x, r = packing(1000)
    alpha_caps(x, r)

    rows = []
    for size in args.sizes:
        x, r = packing(int(size))
        reps = args.repeats if len(r) < 500_000 else max(1, min(args.repeats, 3))
        times, cpu = [], []
        for _ in range(reps):
            c0, t0 = time.process_time(), time.perf_counter()
            caps = alpha_caps(x, r, shell=shell)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        amag = np.linalg.norm(caps.area, axis=1).sum()
        row = dict(
            n_grains=len(r),
            n_boundary=caps.n_boundary,
            repeats=reps,
            median_s=statistics.median(times),
            min_s=min(times),
            max_s=max(times),
            # CPU time of this process: on a shared machine wall time also counts other
            # processes' time slices (numpy/CGAL run on one thread here)
            cpu_median_s=statistics.median(cpu),
            cpu_min_s=min(cpu),
            volume_m3=caps.volume,
            closure=np.linalg.norm(caps.area.sum(0)) / amag,
            shell=args.shell,
            # other work on the host inflates wall times; record it beside them
            load_avg_1min=os.getloadavg()[0],
            host=f"{platform.node()} ({os.cpu_count()} cpu)",
        )
        rows.append(row)
        print(", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()), flush=True)

    d = os.path.dirname(args.out)
    if d:
        os.makedirs(d, exist_ok=True)
    with open(args.out, "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)


if __name__ == "__main__":
    main()
