"""Strong scaling of a periodic granular run on 1 and 2 MPI ranks (issue: MPI scale path).

A periodic cell of N0 grains is confined to sigma_c, then replicated k^3 times (periodic cells
tile seamlessly) to a dense packing of about 1e5 grains; the same number of steps runs on each
rank count.  Writes a CSV: ranks, grains, steps, wall time, atom-steps/s, speed-up, efficiency.

usage: python benchmarks/mpi_scaling.py [OUT.csv] [--n0 1600] [--replicate 4] [--steps 200] [--ranks 1 2]
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/mpi_scaling.csv")
    ap.add_argument("--n0", type=int, default=1600)
    ap.add_argument("--replicate", type=int, default=4)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--sigma-c", type=float, default=5e6)
    args = ap.parse_args()

    from dem.benchmark import dense_packing
    from dem.config import load_config
    from dem.material import Material
    material = Material.from_yaml(ROOT / "inputs/materials/eglin_sand.yaml")
    scene = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")
    mpiexec = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or "mpiexec"
    rows = []
    with tempfile.TemporaryDirectory() as work:
        cmds, confinement = dense_packing(material, scene, args.n0, args.sigma_c,
                                          {"youngs_modulus": 3, "friction": 3}, 1, work)
        commands = Path(work) / "commands.json"
        commands.write_text(json.dumps(cmds))
        for ranks in args.ranks:
            out = subprocess.run([mpiexec, "-n", str(ranks), sys.executable, "-m", "dem.cli", "replicated-run",
                                  "--commands", str(commands), "--replicate", str(args.replicate),
                                  "--steps", str(args.steps)], capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append({"ranks": ranks, **r, "atom_steps_per_s": r["n_grains"] * r["steps"] / r["wall_time_s"]})
    table = pd.DataFrame(rows)
    base = table.wall_time_s.iloc[0] * table.ranks.iloc[0]
    table["speed_up"] = table.wall_time_s.iloc[0] / table.wall_time_s
    table["parallel_efficiency"] = base / (table.wall_time_s * table.ranks)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
