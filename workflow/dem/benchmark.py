"""Throughput benchmark: bare LAMMPS versus the engine's own loop on the same dense packing.

Both runs start from the same confined periodic packing, with the same emitted pair model,
integrator and damping.  The bare run is one ``run N`` command; the engine run advances the
same N steps the way the confinement hold does (check-interval chunks with a stress
measurement between them).  Throughput is atom-steps per second of wall time.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from dem.confine import _Confinement, confine
from dem.engine import Engine, setup_commands, write_data_file
from dem.material import Material


def _dense_packing(material: Material, scene: dict, n: int, sigma_c: float, bins: dict, seed: int, workdir: Path):
    rng = np.random.default_rng(seed)
    from dem.material import sample_grains
    grains = sample_grains(material, rng, n)
    t0 = time.perf_counter()
    result = confine(grains, material, scene, sigma_c, bins, seed, workdir, progress=print)
    return grains, result, time.perf_counter() - t0


def dense_packing(material: Material, scene: dict, n: int, sigma_c: float, bins: dict, seed: int,
                  workdir) -> tuple[list[str], dict]:
    """Confine n sampled grains in a periodic cell; return (LAMMPS set-up commands of the dense
    packing from a data file in ``workdir``, a row describing the confinement run)."""
    workdir = Path(workdir)
    grains, confined, t_confine = _dense_packing(material, scene, n, sigma_c, bins, seed, workdir / "confine")
    row = {"case": "confinement", "n_grains": n, "steps": confined.summary["steps"], "wall_time_s": t_confine,
           "atom_steps_per_s": n * confined.summary["steps"] / t_confine,
           "note": f"periodic confinement to {sigma_c / 1e6:g} MPa from a loose placement"}
    setup = _Confinement(grains, material, scene, sigma_c, bins, seed, workdir / "setup", None, lambda m: None)
    types_table, densities, dt = setup.types, setup.densities, setup.dt
    setup.engine.close()
    arrays = confined.arrays
    order = arrays["id"] - 1
    data = workdir / "dense.data"
    write_data_file(data, arrays["position"], arrays["radius"], arrays["type"], densities[order],
                    arrays["box"], types_table.n_types)
    cmds = setup_commands("periodic", arrays["box"], str(data), types_table, scene["effects"], scene["numerics"],
                          dt, scene["numerics"]["neighbor_skin"] * float(np.mean(arrays["diameter"])))
    return cmds, row


def throughput_rows(material: Material, scene: dict, n: int, steps: int, sigma_c: float, bins: dict,
                    seed: int, workdir) -> list[dict]:
    """Rows: confinement time of the packing itself, bare LAMMPS and engine throughput."""
    workdir = Path(workdir)
    cmds, confinement = dense_packing(material, scene, n, sigma_c, bins, seed, workdir)
    rows = [confinement]
    interval = scene["numerics"]["check_interval"]

    with Engine(str(workdir / "bare.lammps")) as bare:
        bare.run_commands(cmds)
        bare.run(0)
        t0 = time.perf_counter()
        bare.run(steps)
        t_bare = time.perf_counter() - t0
    rows.append({"case": "bare LAMMPS", "n_grains": n, "steps": steps, "wall_time_s": t_bare,
                 "atom_steps_per_s": n * steps / t_bare, "note": "one run command"})

    with Engine(str(workdir / "engine.lammps")) as eng:
        eng.run_commands(cmds)
        eng.run(0)
        t0 = time.perf_counter()
        for _ in range(max(1, steps // interval)):
            eng.run(interval, setup=False)
            eng.compute_vector("pressure_virial", 6)
        t_engine = time.perf_counter() - t0
    n_steps = max(1, steps // interval) * interval
    rows.append({"case": "engine", "n_grains": n, "steps": n_steps, "wall_time_s": t_engine,
                 "atom_steps_per_s": n * n_steps / t_engine,
                 "note": f"runs of {interval} steps with a stress measurement between them"})
    ratio = rows[2]["atom_steps_per_s"] / rows[1]["atom_steps_per_s"]
    rows.append({"case": "engine / bare", "n_grains": n, "steps": steps, "wall_time_s": np.nan,
                 "atom_steps_per_s": ratio, "note": "ratio of throughputs (target >= 0.9)"})
    return rows


def confinement_timing_rows(material: Material, scenes: dict, n: int, sigma_c: float, bins: dict, seed: int,
                            workdir) -> list[dict]:
    """Wall time of a full confinement of n grains to sigma_c for each scene (box, periodic)."""
    from dem.material import sample_grains
    grains = sample_grains(material, np.random.default_rng(seed), n)
    rows = []
    for name, scene in scenes.items():
        t0 = time.perf_counter()
        result = confine(grains, material, scene, sigma_c, bins, seed, Path(workdir) / name, progress=print)
        wall = time.perf_counter() - t0
        rows.append({"case": f"confinement {name}", "n_grains": n, "steps": result.summary["steps"],
                     "wall_time_s": wall, "atom_steps_per_s": n * result.summary["steps"] / wall,
                     "note": f"to {sigma_c / 1e6:g} MPa, porosity {result.summary['porosity']:.3f}"})
    return rows


def replicated_run_seconds(commands: list[str], replicate: int, steps: int, log_path=None) -> tuple[int, float]:
    """Run a dense periodic packing replicated ``replicate``^3 times for ``steps`` steps.

    Under mpiexec every rank calls this; returns (grains, wall seconds of the run command).
    Periodic cells tile seamlessly, so a confined cell replicated is a dense packing of
    replicate^3 times as many grains at the same stress, without confining it again.
    """
    with Engine(log_path) as eng:
        at = next(i for i, c in enumerate(commands) if c.startswith("read_data")) + 1
        eng.run_commands(commands[:at] + [f"replicate {replicate} {replicate} {replicate}"] + commands[at:])
        eng.run(0)
        t0 = time.perf_counter()
        eng.run(steps)
        return eng.natoms, time.perf_counter() - t0
