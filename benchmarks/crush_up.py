"""Cost of an isotropic crush-up at several comminution limits d_min (issue: crushing).

One realization is confined in a periodic cell to 5 MPa, then compressed with crushing through
the given levels (default 20, 50, 100 MPa) once per d_min.  Writes a CSV: d_min, wall time,
steps, grains and crushed-mass fraction at each level, final time step.

usage: python benchmarks/crush_up.py [OUT.csv] [--n 1000] [--d-min 0.15e-3 0.10e-3] [--levels 20e6 50e6 100e6]
"""
import argparse
import copy
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/crush_up.csv")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--d-min", type=float, nargs="+", default=[0.15e-3, 0.10e-3])
    ap.add_argument("--levels", type=float, nargs="+", default=[20e6, 50e6, 100e6])
    args = ap.parse_args()

    from dem.config import load_config
    from dem.confine import confine
    from dem.material import Material, sample_grains
    from dem.paths import PeriodicPath
    material = Material.from_yaml(ROOT / "inputs/materials/eglin_sand.yaml")
    periodic = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")
    crushing = load_config(ROOT / "inputs/scenes/isotropic_crushing.yaml", "scene")
    grains = sample_grains(material, np.random.default_rng(1), args.n)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        restart = str(Path(work) / "confined.restart")
        confined = confine(grains, material, periodic, 5e6, {"youngs_modulus": 3, "friction": 3}, 1, work,
                           restart_path=restart, progress=lambda m: None)
        for d_min in args.d_min:
            scene = copy.deepcopy(crushing)
            scene["crushing"]["d_min"] = d_min
            t0 = time.perf_counter()
            with PeriodicPath(restart, scene, material, confined.arrays, seed=1, progress=lambda m: None) as run:
                result = run.isotropic(args.levels)
            row = {"n_grains": args.n, "d_min_m": d_min, "wall_time_s": time.perf_counter() - t0,
                   "steps": result.summary["steps"], "final_time_step_s": result.history["time_step_s"].iloc[-1]
                   if "time_step_s" in result.history else np.nan}
            for snap in result.psd_snapshots:
                if str(snap["stage"]).startswith("load"):
                    level = f"{snap['target_pressure_Pa'] / 1e6:g}MPa"
                    row[f"grains_{level}"] = len(snap["diameter"])
                    row[f"crushed_mass_fraction_{level}"] = snap["crushed_mass_fraction"]
            rows.append(row)
    table = pd.DataFrame(rows)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
