"""Mixed-boundary (MUBC) stress increments from a confined state; the oedometric test.

From the SUBC-confined state at sigma_c I (a LAMMPS restart), a :class:`dem.micro_run.MicroRun`
continues under the scene's MUBC: the kinematic directions of the boundary grains
(scene field ``boundary_settings.kinematic_axes``) are held at zero velocity (L = 0), the other
directions carry the traction f_q = sigma . A_q.  The run starts at sigma = -sigma_c I, the
state it was confined at, so the boundary change alone loads nothing; the compression on the
traction directions is then raised by ``numerics.mubc_stress_increment`` sigma_c in
``numerics.probe_substeps`` equal steps over ``numerics.probe_ramp_steps``, held for
``numerics.probe_hold_steps`` and then until the scene's unbalanced-force tolerance holds.

With kinematic axes x and y this is the oedometric (K0) test: no lateral strain, the axial
stress applied, the lateral stresses the aggregate's response (the boundary's reactions).

Stresses are Cauchy, tension positive (Pa); strains come from the ancillary grid's F relative
to the start (:meth:`dem.micro_run.MicroRun.deformation_gradient`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dem.boundary.micro import boundary_settings
from dem.micro_run import MicroRun, isotropic
from dem.probes import check_probe_scene, checked_start, hold_and_equilibrate
from dem.scene import Scene


def mubc_target_stress(scene: Scene | dict, sigma_c: float) -> np.ndarray:
    """Applied Cauchy stress (3,3) Pa at the end of the increment: -sigma_c I with the traction
    directions compressed by the increment, -(1 + mubc_stress_increment) sigma_c.  The
    kinematic directions' entries are those of the confinement; the boundary carries no
    traction there (dem.boundary.micro.BoundaryCoupling.boundary_forces)."""
    traction = ~np.asarray(boundary_settings(scene).kinematic_axes, dtype=bool)
    stress = isotropic(sigma_c)
    stress[traction, traction] *= 1.0 + float(Scene.of(scene).numerics.mubc_stress_increment)
    return stress


@dataclass
class MubcIncrement:
    """Measures at the start and at the end (equilibrium) of an MUBC increment.

    applied: (3,3) Pa applied stress at the end (traction directions); contact, love_weber:
    (3,3) Pa contact-based average and Love-Weber sum of the boundary forces at the end;
    contact_start: (3,3) Pa contact-based stress at the start; F: (3,3) deformation gradient
    from the start to the end; unbalanced: unbalanced-force ratio at the end; steps; updates:
    boundary surface updates during the increment; n_grains.
    """

    applied: np.ndarray
    contact: np.ndarray
    love_weber: np.ndarray
    contact_start: np.ndarray
    F: np.ndarray
    unbalanced: float
    steps: int
    updates: int
    n_grains: int


def mubc_start(restart_file, scene: dict, sigma_c: float, density: float, *, types, log_path=None,
               progress=print, expected_virial=None, written_by: str = "the rule that wrote it"):
    """Factory of fresh MicroRuns at the confined state of ``restart_file`` under ``scene``'s MUBC,
    loaded at -sigma_c I.  types: the model's dem.engine.AtomTypes (the pair model is issued
    again after the restart is read); expected_virial, written_by: as dem.probes.restart_start."""
    check_probe_scene(scene, "mubc")

    def start():
        return checked_start(MicroRun(str(restart_file), scene, density, sigma_c, log_path, stress=isotropic(sigma_c),
                                      progress=progress, types=types), expected_virial, restart_file, written_by)
    return start


def mubc_increment(start, sigma_c: float, tolerance: float | None = None) -> MubcIncrement:
    """One MUBC stress increment (module docstring) on the run ``start()`` returns (closed after).

    sigma_c: the confinement (Pa) the run starts at; tolerance: unbalanced-force tolerance
    (default the scene's equilibrium.unbalanced_force_tolerance).
    """
    run = start()
    try:
        n = check_probe_scene(run.scene, "mubc")
        F0, contact0, step0, updates0 = run.deformation_gradient(), run.contact_stress(), run.step, \
            run.coupling.n_updates
        base, target = run.coupling.stress.copy(), mubc_target_stress(run.scene, sigma_c)
        subs = int(n.probe_substeps)
        for j in range(1, subs + 1):
            run.set_load(stress=base + (j / subs) * (target - base), velocity_gradient=np.zeros((3, 3)))
            run.advance(max(1, int(n.probe_ramp_steps) // subs))
        row = hold_and_equilibrate(run, "MUBC increment", tolerance)
        return MubcIncrement(run.coupling.stress.copy(), run.contact_stress(), run.love_weber_stress(), contact0,
                             run.deformation_gradient() @ np.linalg.inv(F0), float(row["unbalanced_force_ratio"]),
                             run.step - step0, run.coupling.n_updates - updates0, int(run.engine.natoms))
    finally:
        run.close()
