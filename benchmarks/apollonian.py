"""Benchmark: cost and completeness of dem.apollonian.apollonian_packing.

For each ratio R / min_radius: number of fragments, wall and CPU time of one call,
solid fraction sum (r/R)^3, and the fitted number–radius exponent d of
N(r > x) ~ x^-d over x in [min_radius, fit_span * min_radius] (literature value for the
3D Apollonian packing: 2.4739, Borkovec, De Paris & Peikert 1994).

Usage:
    python benchmarks/apollonian.py [OUT.csv] [--ratios 10 30 100 200] [--fit-span 10]

Writes one row per ratio: ratio, n_fragments, wall_s, cpu_s, solid_fraction,
fit_lo_over_R, fit_hi_over_R, d_fit (empty when the range is under a factor 2),
d_literature, host.
"""

import argparse
import csv
import os
import platform
import time

import numpy as np

from dem.apollonian import apollonian_packing

LITERATURE_DIMENSION = 2.4739


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/apollonian.csv")
    ap.add_argument("--ratios", nargs="+", type=float, default=[10, 30, 100, 200])
    ap.add_argument("--fit-span", type=float, default=10.0,
                    help="fit N(r > x) on x in [min_radius, fit_span * min_radius]")
    args = ap.parse_args(argv)
    rows = []
    for ratio in args.ratios:
        radius = 1.0
        min_radius = radius / ratio
        t0, c0 = time.perf_counter(), time.process_time()
        _, r = apollonian_packing(radius, min_radius)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        lo, hi = min_radius, min(args.fit_span * min_radius, 0.2 * radius)
        x = np.geomspace(lo, hi, 25)
        count = np.array([(r >= xx).sum() for xx in x])
        # Too short a range to fit: leave the cell empty rather than write NaN.
        d_fit = float(-np.polyfit(np.log(x), np.log(count), 1)[0]) if hi > 2 * lo and count[-1] > 0 else ""

        rows.append({
            "ratio": ratio, "n_fragments": r.size, "wall_s": round(wall, 4), "cpu_s": round(cpu, 4),
            "solid_fraction": float(np.sum((r / radius) ** 3)),
            "fit_lo_over_R": lo / radius, "fit_hi_over_R": hi / radius,
            "d_fit": d_fit, "d_literature": LITERATURE_DIMENSION, "host": platform.node(),
        })
        print(rows[-1])
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
