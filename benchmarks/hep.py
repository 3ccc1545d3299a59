"""Benchmark of the HEP single-element driver and the bulk GA calibration.

Usage: python benchmarks/hep.py [OUT_CSV] [--library inputs/hep/dsoil3.yaml] [--workers N]
       python benchmarks/hep.py --steps [OUT_CSV] [--study inputs/studies/demo.yaml] [--curves DIR]

Rows (one per case): case, wall time [s] (median over repeats for the single-element paths),
repeats, target [s], and a detail column (path length, loss, evaluations).  Targets: one
isotropic single-element path < 5 ms; the nine-parameter bulk GA on the demo curves
< 120 s: on the demo study's DEM ensemble curve (``--dem-curve``, default
results/demo/curves/isotropic_crushing_n500.csv when the demo study has been run; started from
the library fit, as the workflow's bulk step) and on a demo-like curve made from known
constants (which also reports the parameter error).  No assertion is made on the times; the
table records them.

``--steps``: wall and CPU time of each HEP workflow step (analysis.hep_stage: bulk, deviatoric,
MOGA, per-realization) on one core with a study's ``hep.settings`` (default the demo's).  The
steps read the study's DEM ensemble curves from ``--curves`` (a folder holding
``isotropic.csv``, ``ctc.csv``, ``realizations.csv`` in the curve-table format) when given;
otherwise from demo-shaped stand-ins made by the HEP model itself (:func:`demo_like_curves`:
the demo's curve sizes and strain ranges, a known parameter set, 1 % noise), which cost the GA
the same per evaluation as DEM curves of the same size.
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


def demo_like_curves(lib: hep.HEPParams, *, reference_Pa=5e6, final_Pa=100e6, confinements_Pa=(5e6, 20e6),
                     max_axial_strain=0.08, n_points=101, n_realizations=3, noise=0.01, seed=0) -> dict:
    """Curve tables shaped like the demo's DEM ensemble curves (finite_strain: start 5 MPa,
    isotropic to 100 MPa, CTC at 5 and 20 MPa to 8 % axial strain, 101-point grids, 3
    realizations), made from :func:`demo_truth`: {'isotropic', 'ctc', 'realizations'}."""
    rng = np.random.default_rng(seed)
    truth = demo_truth(lib)

    def iso(p):
        mu_ref = float(hep.invert_loading(p, reference_Pa))
        mu_end = float(hep.invert_loading(p, final_Pa))
        mu_rel = np.linspace(0.0, (1.0 + mu_end) / (1.0 + mu_ref) - 1.0, n_points)
        P, _ = hep.isotropic_response(p, mu_rel, reference_pressure_Pa=reference_Pa)
        ev = mu_rel / (1.0 + mu_rel)
        return pd.DataFrame({"volumetric_strain": ev, "mean_stress_Pa": P * (1.0 + noise * rng.standard_normal(P.size)),
                             "reference_mean_stress_Pa": reference_Pa})
    ctc = cal.synthetic_curves(truth, "ctc", confinements_Pa=confinements_Pa, max_axial_strain=max_axial_strain,
                               n_axial=n_points, noise=noise, seed=seed)
    reals = []
    for r in range(n_realizations):
        f = np.exp(0.05 * rng.standard_normal(3))
        df = iso(truth.replace(K_0=truth.K_0 * f[0], K_1=truth.K_1 * f[1], P_2=truth.P_2 * f[2]))
        df.insert(0, "realization", r)
        reals.append(df)
    return {"isotropic": iso(truth), "ctc": ctc, "realizations": pd.concat(reals, ignore_index=True)}


def step_times(study_yaml, curves_dir=None, out_dir=None, steps=("bulk", "deviatoric", "moga", "realizations"),
               library=None) -> pd.DataFrame:
    """Wall and CPU seconds of each HEP step (analysis.hep_stage) with the study's hep.settings
    on one worker; rows: step, wall_s, cpu_s, curves (where they came from)."""
    import tempfile

    import yaml

    from analysis import hep_stage
    study = yaml.safe_load(Path(study_yaml).read_text())
    settings = dict(study["hep"].get("settings") or {})
    settings["n_workers"] = 1
    library = library or str(ROOT / study["hep"]["library"])
    out_dir = Path(out_dir or tempfile.mkdtemp(prefix="hep_steps_"))
    if curves_dir is not None:
        names = {k: Path(curves_dir) / f"{k}.csv" for k in ("isotropic", "ctc", "realizations")}
        origin = f"DEM curves of {curves_dir}"
    else:
        made = demo_like_curves(hep.load_params(library))
        names = {}
        for k, df in made.items():
            names[k] = out_dir / f"curves_{k}.csv"
            df.to_csv(names[k], index=False)
        origin = "demo-shaped stand-ins (benchmarks/hep.py demo_like_curves)"
    calls = {"bulk": lambda d: hep_stage.bulk_step(names["isotropic"], library, settings, d),
             "deviatoric": lambda d: hep_stage.deviatoric_step(names["ctc"], out_dir / "bulk", settings, d),
             "moga": lambda d: hep_stage.moga_step(names["ctc"], out_dir / "bulk", settings, d),
             "realizations": lambda d: hep_stage.realization_step(names["realizations"], out_dir / "bulk", settings, d)}
    rows = []
    for step in steps:
        d = out_dir / step
        d.mkdir(parents=True, exist_ok=True)
        w0, c0 = time.perf_counter(), time.process_time()
        calls[step](d)
        rows.append(dict(step=step, wall_s=time.perf_counter() - w0, cpu_s=time.process_time() - c0, curves=origin))
        print(f"[hep steps] {step}: {rows[-1]['wall_s']:.1f} s wall, {rows[-1]['cpu_s']:.1f} s CPU", flush=True)
    return pd.DataFrame(rows)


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
    ap.add_argument("--steps", action="store_true", help="time the HEP workflow steps instead (see module docstring)")
    ap.add_argument("--study", default=str(ROOT / "inputs" / "studies" / "demo.yaml"))
    ap.add_argument("--curves", default=None, help="folder with isotropic.csv, ctc.csv, realizations.csv")
    ap.add_argument("--only", nargs="*", default=["bulk", "deviatoric", "moga", "realizations"])
    args = ap.parse_args(argv)

    if args.steps:
        df = step_times(args.study, args.curves, steps=["bulk"] + [s for s in args.only if s != "bulk"])
        df["machine"] = f"{platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}"
        out = Path(args.out if args.out != ap.get_default("out") else ROOT / "results" / "benchmarks" / "hep_steps.csv")
        out.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(out, index=False)
        print(df.to_string(index=False))
        return df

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
