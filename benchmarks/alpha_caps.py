"""Benchmark: wall time per alpha-shape boundary update (dem.boundary.alpha.alpha_caps), per phase.

Packing: jittered cubic lattice (spacing 1 mm, jitter +-0.2 spacing, radii uniform in
[0.4, 0.65] spacing, overlaps allowed), n = round(N^(1/3)) sites per side.

Three kinds of update per size, each timed `--repeats` times on the same positions:

* ``first`` — no previous boundary (the first update of a run): the occupancy-grid shell;
* ``seeded`` — the update of a running coupling (dem.boundary.micro): the previous boundary,
  that of the packing with every grain displaced by `--move` times its radius in a random
  direction (half the default boundary skin of inputs/scenes/subc_confine.yaml), seeds the
  shell through ``near``;
* ``refresh`` — the approximate update dem.boundary.alpha.refresh_caps: the facets of that
  previous boundary kept, their caps recomputed at the current positions (no triangulation).
  Its error is given beside its time: ``traction_error`` = ||f - f_exact||_2 / ||f_exact||_2
  over all grains, f_q = sigma . A_q for an isotropic sigma (so that of the area vectors, the
  definition of benchmarks/subc_coupling.py), f_exact from the exact boundary of the current
  positions (alpha_caps); ``traction_error_stale`` the same for the previous boundary used
  unchanged (what a coupling applies between updates); ``boundary_changed`` the fraction of
  the exact boundary grains that the kept facets miss or add; ``volume_error`` |V / V_exact - 1|.

The target column is the wall time per update asked of a 1e5 / 1e6 / 5e6-grain boundary on one
core (issue 17: 0.3 / 1.5 / 8 s).  Where `--check-full` allows it, the row also gives the
largest difference from the full triangulation (shell=False) of the same positions: boundary
sets equal, max |A - A_full| / max |A_full|, |V / V_full - 1| (the fast paths must agree to
rounding).

Usage:
    python benchmarks/alpha_caps.py [OUT.csv] [--sizes 1e4 1e5 1e6 5e6] [--repeats 5]
        [--modes first seeded refresh] [--move 0.05] [--check-full 1e5]

All four default sizes take about 5 min on one idle core of this machine (5e6: about 25 s per
exact update, 2 GB peak memory, one timed call per kind); ``refresh`` adds one exact update
per size, its reference.  At load 11 to 15 the sizes 1e5, 1e6 and 5e6 took 12 min.

Writes one row per size and kind: n_grains, n_boundary, mode, path (the computation that gave
the result: near / grid / full), n_triangulated (grains in its triangulation), repeats, median_s, min_s, max_s (wall), target_s, cpu_median_s
(CPU time of this process), the median wall and CPU time of each phase (<phase>_s,
<phase>_cpu_s; phases in dem.boundary.alpha.PHASES), the check against the full
triangulation, volume_m3, closure (|sum A| / sum |A|), peak_rss_gb (of the process so far),
1-minute load average, host.
"""

import argparse
import csv
import os
import platform
import resource
import statistics
import time

import numpy as np

from dem.boundary.alpha import PHASES, alpha_caps, refresh_caps

#: wall time per boundary update asked for in issue 17 (one core), s, by number of grains
TARGETS_S = {100_000: 0.3, 1_000_000: 1.5, 5_000_000: 8.0}


def packing(n_target, seed=0, spacing=1e-3):
    """Jittered cubic lattice with random radii; positions (N,3) m, radii (N,) m."""
    n = max(2, round(n_target ** (1 / 3)))
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = (g + rng.uniform(-0.2, 0.2, g.shape)) * spacing
    r = rng.uniform(0.4, 0.65, len(x)) * spacing
    return x, r


def previous_positions(x, r, move, seed=1):
    """Positions (N,3) m of an earlier update: each grain moved by move * r in a random direction."""
    d = np.random.default_rng(seed).normal(size=x.shape)
    d *= (move * r / np.linalg.norm(d, axis=1))[:, None]
    return x - d


def target_for(n):
    """Target wall time (s) for an aggregate of n grains (nearest listed size within 15 %)."""
    for size, t in TARGETS_S.items():
        if abs(n / size - 1) < 0.15:
            return t
    return float("nan")


def traction_error(caps, exact, n):
    """||A - A_exact||_2 / ||A_exact||_2 over all n grains (area vectors scattered by grain;
    the relative error of the forces sigma . A_q of an isotropic sigma)."""
    a, b = np.zeros((n, 3)), np.zeros((n, 3))
    a[caps.ids] = caps.area
    b[exact.ids] = exact.area
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/alpha_caps.csv")
    ap.add_argument("--sizes", nargs="+", type=float, default=[1e4, 1e5, 1e6, 5e6])
    ap.add_argument("--repeats", type=int, default=5,
                    help="timed calls per size and kind (at most 3 for N >= 5e5, 1 for N >= 2e6)")
    ap.add_argument("--modes", nargs="+", choices=["first", "seeded", "refresh"],
                    default=["first", "seeded", "refresh"])
    ap.add_argument("--move", type=float, default=0.05,
                    help="displacement since the previous update, multiple of the radius")
    ap.add_argument("--check-full", type=float, default=1e5,
                    help="compare with the full triangulation up to this many grains (0: never)")
    args = ap.parse_args(argv)

    # warm-up: imports and first-call allocations are not part of the per-call cost
    x, r = packing(1000)
    alpha_caps(x, r)

    rows = []
    for size in args.sizes:
        x, r = packing(int(size))
        reps = args.repeats if len(r) < 500_000 else max(1, min(args.repeats, 3 if len(r) < 2_000_000 else 1))
        previous = alpha_caps(previous_positions(x, r, args.move), r) \
            if {"seeded", "refresh"} & set(args.modes) else None
        full = alpha_caps(x, r, shell=False) if len(r) <= args.check_full else None
        # the exact boundary of the current positions, the reference of the refresh's error
        exact = (full if full is not None else alpha_caps(x, r, near=previous.ids)) \
            if "refresh" in args.modes else None
        for mode in args.modes:
            near = previous.ids if mode == "seeded" else None
            times, cpu, phases = [], [], []
            for _ in range(reps):
                tm = {}
                c0, t0 = time.process_time(), time.perf_counter()
                if mode == "refresh":
                    caps = refresh_caps(previous, x, r, timings=tm)
                else:
                    caps = alpha_caps(x, r, near=near, timings=tm)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                phases.append(tm)
            amag = np.linalg.norm(caps.area, axis=1).sum()
            row = dict(
                n_grains=len(r),
                n_boundary=caps.n_boundary,
                mode=mode,
                path=phases[-1]["path"],
                # grains in the triangulation that gave the result (the shell's size)
                n_triangulated=phases[-1]["n_triangulated"],
                repeats=reps,
                median_s=statistics.median(times),
                min_s=min(times),
                max_s=max(times),
                target_s=target_for(len(r)),
                # CPU time of this process: on a shared machine wall time also counts other
                # processes' time slices (numpy/CGAL run on one thread here)
                cpu_median_s=statistics.median(cpu),
            )
            row.update({f"{k}_s": statistics.median(p[k] for p in phases) for k in PHASES})
            row.update({f"{k}_cpu_s": statistics.median(p[k + "_cpu"] for p in phases) for k in PHASES})
            if mode == "refresh":
                row.update(traction_error=traction_error(caps, exact, len(r)),
                           traction_error_stale=traction_error(previous, exact, len(r)),
                           boundary_changed=np.setxor1d(caps.ids, exact.ids).size / exact.ids.size,
                           volume_error=abs(caps.volume / exact.volume - 1.0))
            elif full is not None:
                row["same_ids_as_full"] = bool(np.array_equal(caps.ids, full.ids))
                if row["same_ids_as_full"]:
                    amax = np.abs(full.area).max()
                    row["area_diff_rel"] = float(np.abs(caps.area - full.area).max() / amax)
                    row["volume_diff_rel"] = abs(caps.volume / full.volume - 1.0)
            row.update(
                volume_m3=caps.volume,
                closure=np.linalg.norm(caps.area.sum(0)) / amag,
                peak_rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                # other work on the host inflates wall times; record it beside them
                load_avg_1min=os.getloadavg()[0],
                host=f"{platform.node()} ({os.cpu_count()} cpu)",
            )
            rows.append(row)
            print(", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()),
                  flush=True)

    d = os.path.dirname(args.out)
    if d:
        os.makedirs(d, exist_ok=True)
    fields = list(dict.fromkeys(k for row in rows for k in row))
    with open(args.out, "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=fields)
        wr.writeheader()
        wr.writerows(rows)


if __name__ == "__main__":
    main()
