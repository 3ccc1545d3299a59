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

from dem.boundary import Periodic, check_boundary
from dem.confine import confine
from dem.engine import AtomTypes, Engine, mass_scaling, rayleigh_time_step, setup_commands, write_data_file
from dem.material import Material
from dem.scene import Scene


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
    check_boundary(scene, Periodic.names, "the dense packing (a periodic cell) needs")
    arrays = confined.arrays
    # the confinement's own types, grain densities and initial time step (a periodic cell keeps
    # the sampled radii: mass scaling and the Rayleigh time follow them)
    types_table = AtomTypes.from_state(arrays, material.poisson_ratio, material.restitution)
    num = Scene.of(scene).numerics
    densities, r_dt = mass_scaling(0.5 * np.asarray(grains["diameter"], dtype=float), material.density,
                                   num.mass_scaling_quantile)
    dt = rayleigh_time_step(r_dt, material.density, float(types_table.youngs_modulus.max()), material.poisson_ratio,
                            num.dt_safety)
    order = arrays["id"] - 1
    data = workdir / "dense.data"
    write_data_file(data, arrays["position"], arrays["radius"], arrays["type"], densities[order],
                    arrays["box"], types_table.n_types)
    cmds = setup_commands(Periodic(), arrays["box"], str(data), types_table, Scene.of(scene).effects, num,
                          dt, num.neighbor_skin * float(np.mean(arrays["diameter"])))
    return cmds, row


def throughput_rows(material: Material, scene: dict, n: int, steps: int, sigma_c: float, bins: dict,
                    seed: int, workdir) -> list[dict]:
    """Rows: confinement time of the packing itself, bare LAMMPS and engine throughput."""
    workdir = Path(workdir)
    cmds, confinement = dense_packing(material, scene, n, sigma_c, bins, seed, workdir)
    rows = [confinement]
    interval = Scene.of(scene).numerics.check_interval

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
            eng.contact_stress()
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


def confined_block(material: Material, scene: dict, n: int, sigma_c: float, bins: dict, seed: int, workdir,
                   replicate: int = 1) -> dict:
    """A dense block of about n grains at sigma_c (Pa) as a LAMMPS data file, for free-aggregate runs.

    round(n / replicate^3) sampled grains are confined in a periodic cell with ``scene``
    (periodic); the cell, replicated ``replicate``^3 times (seamless, at the same stress), is
    written with its grains wrapped into the box, so under a non-periodic boundary it is a
    box-shaped block whose faces have lost their periodic partners.  Returns data (path),
    bounds (3,2) m, types (AtomTypes), time_step (s, the scene's safety on the Rayleigh time
    of the mass-scaled grains), n_grains, and confine_wall_s.
    """
    from dem.material import sample_grains

    if replicate < 1:
        raise ValueError(f"replicate must be >= 1, got {replicate}")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    grains = sample_grains(material, np.random.default_rng(seed), max(8, round(n / replicate ** 3)))
    t0 = time.perf_counter()
    res = confine(grains, material, scene, sigma_c, bins, seed, workdir / "confine", progress=lambda m: None)
    wall = time.perf_counter() - t0
    a = res.arrays
    order = np.argsort(a["id"])
    radii, positions, atype = a["radius"][order], a["position"][order], a["type"][order]
    types = AtomTypes.from_state(a, material.poisson_ratio, material.restitution)
    num = Scene.of(scene).numerics
    densities, r_dt = mass_scaling(radii, material.density, num.mass_scaling_quantile)
    dt = rayleigh_time_step(r_dt, material.density, float(types.youngs_modulus.max()), material.poisson_ratio,
                            num.dt_safety)
    cell = workdir / "cell.data"
    write_data_file(cell, positions, radii, atype, densities, np.asarray(a["box"], dtype=float), types.n_types)
    with Engine(None) as eng:
        eng.run_commands(setup_commands(Periodic(), np.asarray(a["box"], dtype=float), str(cell), types,
                                        Scene.of(scene).effects, num, dt, num.neighbor_skin * 2.0 * float(radii.mean())))
        if replicate > 1:
            eng.command(f"replicate {replicate} {replicate} {replicate}")
        eng.run(0)
        x, r = eng.gather("x", 3), eng.gather("radius", 1)
        kind, mass, bounds = eng.gather("type", 1, int), eng.gather("rmass", 1), eng.box()
    data = workdir / "block.data"
    write_data_file(data, x, r, kind, mass / (4.0 / 3.0 * np.pi * r ** 3), bounds, types.n_types)
    return {"data": str(data), "bounds": bounds, "types": types, "time_step": dt, "n_grains": len(r),
            "confine_wall_s": wall}
