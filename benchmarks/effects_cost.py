"""Benchmark: cost per time step of each contact effect on one dense periodic packing.

One realization of the material is confined once in a periodic cell (scene
inputs/scenes/periodic_confine.yaml) to the confinement; the confined positions go to a data
file, and every variant — no effects, friction, friction+rolling, friction+cohesion (DMT),
friction+Cundall damping, SUBC coupling (scene inputs/scenes/subc_confine.yaml) — is set up
from it with dem.engine.setup_commands and timed over the same steps in this one process
(dem.accuracy.effects_cost).  With --crushing, an isotropic compression with crushing
(scene inputs/scenes/isotropic_crushing.yaml) to --crushing-level is timed as well and its
cost per step is added as one more row.

Usage:
    python benchmarks/effects_cost.py [OUT.csv] [--n-grains 2000] [--steps 5000] [--warmup 500]
        [--repeats 5] [--sigma-c 1e6] [--surface-energy 0.1] [--rolling 1e3 0 0.1]
        [--crushing --crushing-level 50e6]

Rows: variant, effects, n_grains, steps, repeats, cpu_s, wall_s, us_per_step (wall),
cpu_us_per_step, atom_steps_per_s (wall), atom_steps_per_cpu_s, relative_to_none (CPU time per
step over that of 'none': on a shared machine wall time also counts other processes' time
slices), status, plus the 1-minute load average and host.  The crushing row is one loading
path (servo, breakage checks, replacements; the grain count grows), so its cost per step is
an average over the path, with n_grains the final count.
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd

from dem.accuracy import effects_cost
from dem.config import load_config
from dem.material import Material, sample_grains

ROOT = Path(__file__).resolve().parents[1]


def crushing_row(material, grains, sigma_c, level, bins, seed, workdir) -> dict:
    """Cost per step of an isotropic compression with crushing from sigma_c to ``level`` (Pa)."""
    from dem.accuracy import knob_sweep
    scene = load_config(ROOT / "inputs/scenes/isotropic_crushing.yaml", "scene")
    d_min = scene["crushing"]["d_min"]
    row = knob_sweep(grains, material, scene, sigma_c, "crushing.d_min", [d_min], bins, seed, workdir,
                     path_level_Pa=level, progress=lambda m: None)[0]
    return {"variant": f"friction+cundall_damping+crushing (isotropic to {level:.3g} Pa)",
            "effects": "+".join(scene["effects"]), "n_grains": int(row["n_grains"]), "steps": row["steps"],
            "repeats": 1, "cpu_s": row["cpu_s"], "wall_s": row["wall_s"],
            "us_per_step": 1e6 * row["wall_s"] / row["steps"], "cpu_us_per_step": 1e6 * row["cpu_s"] / row["steps"],
            "atom_steps_per_s": row["n_grains"] * row["steps"] / row["wall_s"],
            "atom_steps_per_cpu_s": row["n_grains"] * row["steps"] / row["cpu_s"],
            "status": f"ok (a loading path: includes servo, breakage checks and replacements; "
                      f"crushed mass fraction {row['crushed_mass_fraction']:.4f})"}


def write(rows, out: Path, load: float) -> pd.DataFrame:
    df = pd.DataFrame(rows)
    df["load_average_1min"] = load
    df["host"] = platform.node()
    df["date_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    return df


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/effects_cost.csv")
    ap.add_argument("--n-grains", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--warmup", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sigma-c", type=float, default=1.0e6, help="confinement, Pa")
    ap.add_argument("--seed", type=int, default=20201)
    ap.add_argument("--surface-energy", type=float, default=0.1, help="DMT surface energy, J/m^2")
    ap.add_argument("--viscoelastic-damping", type=float, default=0.0, help="eta_n0 of the cohesive model's viscoelastic damping (1/(s m))")
    ap.add_argument("--rolling", type=float, nargs=3, default=[1.0e3, 0.0, 0.1],
                    metavar=("STIFFNESS", "DAMPING", "FRICTION"), help="rolling sds parameters (SI)")
    ap.add_argument("--crushing", action="store_true", help="also time an isotropic path with crushing")
    ap.add_argument("--crushing-level", type=float, default=50.0e6, help="Pa")
    ap.add_argument("--material", default=str(ROOT / "inputs/materials/eglin_sand.yaml"))
    ap.add_argument("--workdir", default=None)
    args = ap.parse_args(argv)

    material = Material.from_yaml(args.material)
    grains = sample_grains(material, np.random.default_rng(args.seed), args.n_grains)
    scene = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")
    subc = load_config(ROOT / "inputs/scenes/subc_confine.yaml", "scene")
    bins = {"youngs_modulus": 3, "friction": 3}
    out = Path(args.out)
    work = Path(args.workdir) if args.workdir else out.with_suffix(".work")
    rows = effects_cost(material, grains, scene, args.sigma_c, bins, args.seed, work, steps=args.steps,
                        warmup=args.warmup, repeats=args.repeats, cohesion={"surface_energy": args.surface_energy,
                                                                        "viscoelastic_damping": args.viscoelastic_damping},
                        rolling=dict(zip(("stiffness", "damping", "friction"), args.rolling)), subc_scene=subc)
    load = os.getloadavg()[0]
    write(rows, out, load)  # the per-step table stands even if the crushing path fails
    if args.crushing:
        try:
            row = crushing_row(material, grains, args.sigma_c, args.crushing_level, bins, args.seed, work / "crushing")
            base = next(r["cpu_us_per_step"] for r in rows if r["variant"] == "none")
            rows.append({**row, "relative_to_none": row["cpu_us_per_step"] / base})
        except Exception as err:  # recorded in the table: a failed path is a result too
            rows.append({"variant": f"friction+cundall_damping+crushing (isotropic to {args.crushing_level:.3g} Pa)",
                         "effects": "friction+cundall_damping+crushing", "n_grains": args.n_grains, "steps": 0,
                         "status": f"failed: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"})
        df = write(rows, out, load)
    else:
        df = write(rows, out, load)
    print(df[[c for c in ("variant", "n_grains", "cpu_us_per_step", "us_per_step", "atom_steps_per_cpu_s",
                          "relative_to_none", "status") if c in df]].to_string(index=False))


if __name__ == "__main__":
    main()
