"""Benchmark of the HEP single-element driver and the bulk GA calibration.

Usage: python benchmarks/hep.py [OUT_CSV] [--library inputs/hep/dsoil3.yaml] [--workers N]

Rows (one per case): case, wall time [s] (median over repeats for the single-element paths),
repeats, target [s], and a detail column (path length, loss, evaluations).  Targets: one
isotropic single-element path < 5 ms; the nine-parameter bulk GA on the demo curves
< 120 s: on the demo study's DEM ensemble curve (``--dem-curve``, default
results/demo/curves/isotropic_crushing_n500.csv when the demo study has been run; started from
the library fit, as the workflow's bulk step) and on a demo-like curve made from known
constants (which also reports the parameter error).  No assertion is made on the times; the
table records them.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import calibrate as cal
from analysis import hep

ROOT = Path(__file__).resolve().parents[1]


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def demo_truth(lib: hep.HEPParams) -> hep.HEPParams:
    """Demo-like known constants (Region 1 present, void closure at 600 MPa)."""
    return lib.replace(K_0=800e6, P_1=10e6, K_1=300e6, mu_2=0.2, P_2=150e6, K_2=2500e6,
                       mu_c=0.3, P_c=600e6, K_c=15000e6)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(ROOT / "results" / "benchmarks" / "hep.csv"))
    ap.add_argument("--library", default=str(ROOT / "inputs" / "hep" / "dsoil3.yaml"))
    ap.add_argument("--workers", type=int, nargs="*", default=[1, 2],
                    help="worker counts for the GA case (0 = all cores)")
    ap.add_argument("--pop-size", type=int, default=60)
    ap.add_argument("--n-gen", type=int, default=100)
    ap.add_argument("--dem-curve", default=str(ROOT / "results" / "demo" / "curves" / "isotropic_crushing_n500.csv"),
                    help="DEM ensemble isotropic curve (skipped when the file does not exist)")
    args = ap.parse_args(argv)

    lib = hep.load_params(args.library)
    rows = []
    iso = hep.isotropic_path(lib, points_per_leg=60)
    hep.single_element(lib, iso)  # warm-up
    t = _median_time(lambda: hep.single_element(lib, iso), 50)
    rows.append(dict(case="isotropic_single_element_path", seconds=t, repeats=50, target_seconds=5e-3,
                     detail=f"{iso.stretch.shape[0]} steps, 6 unload-reload cycles to 400 MPa"))
    ea = np.linspace(0.0, 0.1, 101)
    ctc = hep.ctc_path(lib, 20e6, ea)
    t = _median_time(lambda: hep.single_element(lib, ctc), 5)
    rows.append(dict(case="ctc_single_element_path", seconds=t, repeats=5, target_seconds=np.nan,
                     detail=f"{ctc.stretch.shape[0]} steps, 20 MPa confinement, 10 % axial strain"))
    batch = hep.stack_params(lib, {"VCURL": np.linspace(0.1, 0.45, args.pop_size)})
    ctcb = hep.ctc_path(batch, 20e6, ea)
    t = _median_time(lambda: hep.single_element(batch, ctcb), 3)
    rows.append(dict(case="ctc_single_element_batch", seconds=t, repeats=3, target_seconds=np.nan,
                     detail=f"batch of {args.pop_size} parameter sets"))

    truth = demo_truth(lib)
    curves = cal.synthetic_curves(truth, "isotropic", final_pressure_Pa=800e6, points_per_leg=30)
    start = truth.replace(K_0=1.2 * truth.K_0, P_1=0.85 * truth.P_1, K_1=1.15 * truth.K_1, mu_2=0.9 * truth.mu_2,
                          P_2=1.1 * truth.P_2, K_2=0.85 * truth.K_2, mu_c=1.05 * truth.mu_c,
                          P_c=0.9 * truth.P_c, K_c=1.2 * truth.K_c)
    cases = [("synthetic", curves, start, truth)]
    dem_curve = Path(args.dem_curve)
    if dem_curve.exists():
        cases.append(("dem_curve", pd.read_csv(dem_curve), lib, None))
    else:
        print(f"{dem_curve} not found: run the demo study for the DEM-curve case")
    for label, table, begin, known in cases:
        for nw in args.workers:
            for polish in (False, True):
                s = dict(pop_size=args.pop_size, n_gen=args.n_gen, seed=0, n_workers=nw, polish=polish)
                t0 = time.perf_counter()
                with cal._worker_pool(cal._n_workers(s)) as pool:
                    res = cal.calibrate_bulk(table, begin, s, pool=pool)
                t = time.perf_counter() - t0
                detail = (f"pop {args.pop_size}, {len(res['history'])} generations, "
                          f"{int(res['history']['n_eval'].iloc[-1])} evaluations, {len(table)} curve points, "
                          f"loss {res['loss_start']:.3e} -> {res['loss']:.3e}")
                if known is not None:
                    errs = [abs(getattr(res["params"], hep.SOURCE_NAMES[n]) / getattr(known, hep.SOURCE_NAMES[n]) - 1)
                            for n in hep.BULK_NAMES]
                    detail += f", max parameter error {max(errs):.2e}"
                rows.append(dict(case=f"bulk_ga_nine_parameters_{label}_workers{nw}{'_polish' if polish else ''}",
                                 seconds=t, repeats=1, target_seconds=120.0, detail=detail))
    df = pd.DataFrame(rows)
    df["machine"] = f"{platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}"
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    print(df.to_string(index=False))
    return df


if __name__ == "__main__":
    main()
