"""Benchmark: SUBC-coupled versus bare LAMMPS throughput on one dense 1e4-grain block, per skin.

Packing: round(N / k^3) Eglin grains confined in a periodic cell to sigma_c (scene
inputs/scenes/periodic_confine.yaml), replicated k^3 times and written as a box-shaped block
(dem.benchmark.confined_block).  The block is held under SUBC at sigma_c I with the scene
inputs/scenes/subc_confine.yaml until that scene's equilibrium (the workflow's SUBC stage;
its steps and wall time are one row), and the equilibrated state is written as a restart.

From that restart, in this one process, with the repeats interleaved over the variants (each
repeat starts again from the restart, so every variant times the same trajectory; the fastest
repeat is kept, by CPU time of this process: other processes on a shared machine add wall
time, and only ever add time):

* ``bare LAMMPS`` — the coupled model run by one ``run`` command: the boundary forces of the
  surface at the start held by LAMMPS (fix external), no surface update, no Python in the
  loop.  The block stays loaded, so its contacts (coordination) are those of the coupled
  runs: this is the reference of ``throughput_vs_bare``;
* ``free block`` — the same model without the coupling fixes, one ``run`` command; nothing
  holds the block, it springs apart within a few hundred steps, loses its contacts
  (coordination at the end) and so runs faster: no reference for the same packing, shown for
  what it is; ``free block + zero traction array`` adds a fix external of zeros to show the
  cost of the fix itself;
* ``subc skin=s`` — dem.micro_run.MicroRun.advance with boundary_skin s (check every
  check_interval steps, the scene's rule); ``subc skin=s own-radius`` — the same with each
  grain's own radius in the skin rule instead of max(r, rbar) (the rule before this
  benchmark); ``subc_probe numerics`` — the numerics of inputs/scenes/subc_probe.yaml (its
  skin, a check every 50 steps, constant damping) on the same state.

Accuracy of each skin (from separate, untimed runs of the same steps from the restart):

* ``traction_error_mean/max`` — before each update decision, the boundary forces in force
  f_q = sigma A_q (stale caps) against those of a surface recomputed from the current
  positions: ||f_stale - f_fresh||_2 / ||f_fresh||_2 over all grains, mean and max over checks;
* ``applied_stress_error_max`` — max over checks of max_ij |sigma_eff - sigma|_ij / sigma_c,
  sigma_eff = (1/V) sum_q f_q (x) x_q the stress the held forces apply to the current
  configuration (x_q: cap points moved with their grains; V: current enclosed volume);
* ``contact_stress_error`` — max_ij |sigma_contact - sigma|_ij / sigma_c at the end;
  ``contact_stress_vs_tightest`` — the same against the tightest skin's end state.

Rows also give the alpha_caps time per update on this block (median of repeats), with and
without the previous boundary as the shell seed.

Usage:
    python benchmarks/subc_coupling.py [OUT.csv] [--n-grains 10000] [--replicate 2]
        [--sigma-c 1e6] [--skins 0.025 0.05 0.1 0.2 0.4] [--steps 2000] [--warmup 200]
        [--repeats 3] [--workdir DIR]
"""
from __future__ import annotations

import argparse
import copy
import os
import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd

from dem.benchmark import confined_block
from dem.boundary import for_scene
from dem.boundary.alpha import alpha_caps
from dem.boundary.micro import coupling_commands
from dem.accuracy import timed as dem_timed
from dem.config import load_config
from dem.engine import Engine, ghost_cutoff_command, restart_commands
from dem.material import Material
from dem.micro_run import MicroRun, isotropic

ROOT = Path(__file__).resolve().parents[1]


def equilibrated_restart(material, block, scene, sigma_c, path) -> dict:
    """SUBC-confine the block to the scene's equilibrium; write the restart; return a row."""
    run = MicroRun.from_data_file(block["data"], block["bounds"], block["types"], scene, material.density, sigma_c,
                                  block["time_step"], stress=isotropic(sigma_c), progress=lambda m: None)
    with run:
        final, cpu, wall = dem_timed(lambda: run.equilibrate(label="benchmark"))
        run.write_restart(str(path))
        x, r = run.coupling.positions()
        caps = run.coupling.caps
    return {"variant": "subc confinement stage", "n_grains": len(r), "steps": run.step, "cpu_s": cpu, "wall_s": wall,
            "atom_steps_per_cpu_s": len(r) * run.step / cpu, "atom_steps_per_s": len(r) * run.step / wall, "updates_per_1000_steps": 1000 * run.coupling.n_updates / run.step,
            "skin": scene["numerics"]["boundary_skin"], "n_boundary": caps.n_boundary,
            "status": f"from release to unbalanced ratio {final['unbalanced_force_ratio']:.3g} "
                      f"(p = {final['mean_stress_Pa'] / 1e6:.4f} MPa)"}, (x, r, caps.ids)


def bare_engine(restart, scene, types) -> Engine:
    """The restart's model without the micro-boundary coupling, set up as MicroRun sets it up."""
    num = scene["numerics"]
    drop = set(coupling_commands("subc"))
    eng = Engine(None)
    eng.run_commands([c for c in restart_commands(restart, for_scene(dict(scene, boundary="subc")), scene["effects"],
                                                  num, 1.0e-6, types=types)
                      if c not in drop])
    r = eng.gather("radius", 1)
    skin = num["neighbor_skin"] * 2.0 * float(r.mean())
    eng.command(f"neighbor {skin:.10g} bin")
    eng.command(ghost_cutoff_command(float(r.max()), skin))
    eng.run(0)
    return eng


def scene_with_skin(scene, skin):
    s = copy.deepcopy(scene)
    s["numerics"]["boundary_skin"] = float(skin)
    return s


def open_coupled(restart, scene, material, sigma_c, types, own_radius=False) -> MicroRun:
    run = MicroRun(str(restart), scene, material.density, sigma_c, stress=isotropic(sigma_c), types=types,
                   progress=lambda m: None)
    run.coupling.skin_mean_floor = not own_radius
    return run


def timed(fn) -> tuple[float, float]:
    """(CPU seconds of this process, wall seconds) of fn() (:func:`dem.accuracy.timed`)."""
    return dem_timed(fn)[1:]


def coordination(engine) -> float:
    """Mean contacts per grain now (a fresh force evaluation; untimed)."""
    engine.command("run 0 post no")
    return engine.compute_scalar("coordination")


def stress_error(sigma, applied, sigma_c) -> float:
    return float(np.abs(np.asarray(sigma) - applied).max() / sigma_c)


def accuracy(restart, scene, material, sigma_c, types, steps, warmup, own_radius=False) -> dict:
    """Untimed run with the staleness of the held boundary forces sampled before every check."""
    applied = isotropic(sigma_c)
    run = open_coupled(restart, scene, material, sigma_c, types, own_radius)
    samples = []
    coupling = run.coupling
    check = coupling.maybe_update

    def sampled(step):
        # before the rule decides: the forces in force against a fresh surface at this state
        x, r = coupling.positions()
        fresh = alpha_caps(x, r, alpha=coupling.alpha)
        f_fresh = np.zeros_like(x)
        f_fresh[fresh.ids] = fresh.area @ applied.T
        f_held = np.zeros_like(x)
        f_held[coupling.caps.ids] = coupling.boundary_forces()
        moved = x[coupling.caps.ids] - coupling.positions_at_update[coupling.caps.ids]
        points = coupling.caps.centroid + moved
        held = f_held[coupling.caps.ids]
        sigma_eff = np.einsum("qi,qj->ij", held, points) / fresh.volume
        samples.append((np.linalg.norm(f_held - f_fresh) / np.linalg.norm(f_fresh),
                        stress_error(0.5 * (sigma_eff + sigma_eff.T), applied, sigma_c)))
        return check(step)

    with run:
        run.advance(warmup)
        coupling.maybe_update = sampled
        run.advance(steps)
        coupling.maybe_update = check
        sigma = run.contact_stress()
    t = np.array(samples)
    return {"traction_error_mean": float(t[:, 0].mean()), "traction_error_max": float(t[:, 0].max()),
            "applied_stress_error_max": float(t[:, 1].max()), "contact_stress": sigma,
            "contact_stress_error": stress_error(sigma, applied, sigma_c)}


def alpha_rows(x, r, ids, repeats) -> list[dict]:
    rows = []
    for label, kw in (("alpha_caps per update (occupancy-grid shell)", {}),
                      ("alpha_caps per update (previous boundary as shell seed)", {"near": ids})):
        alpha_caps(x, r, **kw)
        times = np.array([timed(lambda: alpha_caps(x, r, **kw)) for _ in range(repeats)])
        rows.append({"variant": label, "n_grains": len(r), "repeats": repeats, "cpu_s": float(np.median(times[:, 0])),
                     "wall_s": float(np.median(times[:, 1])), "status": "ok (median per call)"})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/subc_coupling.csv")
    ap.add_argument("--n-grains", type=int, default=10_000)
    ap.add_argument("--replicate", type=int, default=2, help="periodic cell copies per direction")
    ap.add_argument("--sigma-c", type=float, default=1.0e6, help="confinement, Pa")
    ap.add_argument("--skins", type=float, nargs="+", default=[0.025, 0.05, 0.1, 0.2, 0.4])
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per repeat")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=20201)
    ap.add_argument("--material", default=str(ROOT / "inputs/materials/eglin_sand.yaml"))
    ap.add_argument("--workdir", default=None)
    args = ap.parse_args(argv)

    out = Path(args.out)
    work = Path(args.workdir) if args.workdir else out.with_suffix(".work")
    material = Material.from_yaml(args.material)
    periodic = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")
    subc = load_config(ROOT / "inputs/scenes/subc_confine.yaml", "scene")
    default_skin = subc["numerics"]["boundary_skin"]
    skins = sorted(set(args.skins) | {default_skin})
    block = confined_block(material, periodic, args.n_grains, args.sigma_c, {"youngs_modulus": 3, "friction": 3},
                           args.seed, work, args.replicate)
    restart = work / "subc_equilibrium.restart"
    stage, (x, r, ids) = equilibrated_restart(material, block, subc, args.sigma_c, restart)
    rows = [stage]
    print(f"[subc] {stage['status']}: {stage['steps']} steps in {stage['cpu_s']:.1f} s CPU", flush=True)
    rows += alpha_rows(x, r, ids, 2 * args.repeats + 1)
    types = block["types"]

    probe = load_config(ROOT / "inputs/scenes/subc_probe.yaml", "scene")
    # (label, scene, own-radius skin rule); all from the same restart
    variants = [("bare LAMMPS", subc, False), ("free block", None, False),
                ("free block + zero traction array", None, False)]
    variants += [(f"subc skin={s:g}", scene_with_skin(subc, s), False) for s in skins]
    variants += [(f"subc skin={default_skin:g} own-radius", subc, True),
                 (f"subc_probe numerics skin={probe['numerics']['boundary_skin']:g}", probe, False)]
    timings = {v[0]: [] for v in variants}
    updates, contacts = {}, {}
    for _ in range(args.repeats):
        for label, scene, own in variants:
            if label.startswith("free block"):
                with bare_engine(str(restart), subc, types) as eng:
                    if label.endswith("array"):
                        eng.run_commands(["fix zero_traction all external pf/array 1",
                                          "fix_modify zero_traction energy no virial no"])
                        eng.run(0)
                    eng.run(args.warmup, setup=False)
                    timings[label].append(timed(lambda: eng.run(args.steps, setup=False)))
                    contacts[label] = coordination(eng)
                continue
            with open_coupled(restart, scene, material, args.sigma_c, types, own) as run:
                run.advance(args.warmup)
                if label == "bare LAMMPS":
                    timings[label].append(timed(lambda: run.engine.run(args.steps, setup=False)))
                else:
                    u0 = run.coupling.n_updates
                    timings[label].append(timed(lambda: run.advance(args.steps)))
                    updates[label] = run.coupling.n_updates - u0
                contacts[label] = coordination(run.engine)
        print("[subc] repeat (CPU s): " + ", ".join(f"{k} {v[-1][0]:.2f}" for k, v in timings.items()), flush=True)

    n = len(r)
    bare_cpu = min(t[0] for t in timings["bare LAMMPS"])
    bare_wall = min(t[1] for t in timings["bare LAMMPS"])
    acc = {}
    for label, scene, own in variants:
        if label.startswith("subc"):
            acc[label] = accuracy(restart, scene, material, args.sigma_c, types, args.steps, args.warmup, own)
            print(f"[subc] accuracy {label}: traction error {acc[label]['traction_error_mean']:.2e}", flush=True)
    tight = acc[f"subc skin={skins[0]:g}"]["contact_stress"]
    for label, scene, own in variants:
        cpu = min(t[0] for t in timings[label])
        wall = min(t[1] for t in timings[label])
        row = {"variant": label, "n_grains": n, "steps": args.steps, "repeats": args.repeats, "cpu_s": cpu,
               "wall_s": wall, "atom_steps_per_cpu_s": n * args.steps / cpu, "atom_steps_per_s": n * args.steps / wall,
               "throughput_vs_bare": bare_cpu / cpu, "throughput_vs_bare_wall": bare_wall / wall,
               "coordination_end": contacts[label],
               "skin": scene["numerics"]["boundary_skin"] if label.startswith("subc") else np.nan,
               "check_interval": scene["numerics"]["check_interval"] if label.startswith("subc") else np.nan,
               "skin_rule": ("own radius" if own else "max(radius, mean radius)") if label.startswith("subc") else "",
               "updates_per_1000_steps": 1000 * updates[label] / args.steps if label in updates else np.nan,
               "status": "ok"}
        if label in acc:
            a = acc[label]
            row.update({k: a[k] for k in ("traction_error_mean", "traction_error_max", "applied_stress_error_max",
                                          "contact_stress_error")})
            row["contact_stress_vs_tightest"] = stress_error(a["contact_stress"], tight, args.sigma_c)
        rows.append(row)

    df = pd.DataFrame(rows)
    df["sigma_c_Pa"] = args.sigma_c
    df["default_skin"] = default_skin
    df["load_average_1min"] = os.getloadavg()[0]
    df["host"] = f"{platform.node()} ({os.cpu_count()} cpu)"
    df["date_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    cols = [c for c in ("variant", "cpu_s", "wall_s", "throughput_vs_bare", "coordination_end", "updates_per_1000_steps",
                        "traction_error_mean", "applied_stress_error_max", "contact_stress_error",
                        "contact_stress_vs_tightest") if c in df]
    print(df[cols].to_string(index=False))


if __name__ == "__main__":
    main()
