"""Rule entry points of the micro-boundary stages: read inputs, run, write every output.

Rule scripts stay a few lines: they map snakemake's inputs, params and outputs onto one of
these functions.  Outputs are written atomically (temporary name, then rename).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dem.boundary.alpha import write_surface_vtk
from dem.dump_series import series_dir
from dem.engine import AtomTypes
from dem.material import Material
from dem.provenance import logging_to, provenance
from dem.run import Ledger, clear_workdir
from dem.state import atomic_path, read_state, write_state, write_text
from dem.tables import write_table


def run_moduli_probes_rule(state_path, restart_path, study_name: str, material_path, scenes: list, sigma_c: float,
                           realization: int, output, log_path) -> list[dict]:
    """The KUBC and SUBC probe sets of one SUBC-confined realization (its state HDF5 and restart)
    to a CSV of probe rows (dem.probes.run_probes); LAMMPS logs go to ``<log>.lammps.*``.  The
    settled restart and every finished probe are committed to ``<output>.work/`` (dem.run.Ledger):
    a job killed and run again probes only what is missing; the folder goes once the CSV is written."""
    from dem.probes import PROBES, probe_fingerprint, run_probes

    with logging_to(log_path):
        material = Material.from_yaml(material_path)
        state, attrs = read_state(state_path)
        types = AtomTypes.from_state(state, material.poisson_ratio, material.restitution)
        virial = json.loads(attrs["contact_virial_J"])
        workdir = Path(output).with_suffix(".work")
        ledger = Ledger(workdir, probe_fingerprint(restart_path, scenes, sigma_c, material.density, PROBES, types,
                                                   restart_virial=virial))
        rows, _ = run_probes(restart_path, scenes, sigma_c, material.density, log_path=f"{log_path}.lammps",
                             types=types, restart_virial=virial, written_by="rule subc_confine",
                             base={"study": study_name, "realization": int(realization)}, ledger=ledger)
        write_table(output, rows)
        clear_workdir(workdir)
    return rows


def run_subc_confinement_rule(box_state, box_restart, study: dict, material_path, scene: dict, sigma_c: float,
                              outputs: dict, log_path) -> None:
    """Walls -> SUBC at sigma_c I.  outputs: state, restart, history, summary, surface (VTK), grains (dump).

    Checkpoints go to ``<state>.work/`` (dem.micro_run.subc_confine): a killed job run again
    resumes from the last one; the folder is removed once the outputs are written."""
    from dem.micro_run import subc_confine
    from dem.run import clear_workdir

    with logging_to(log_path):
        grains, attrs = read_state(box_state)
        box_summary = json.loads(attrs["summary"])
        material = Material.from_yaml(material_path)
        types = AtomTypes.from_state(grains, material.poisson_ratio, material.restitution)
        workdir = Path(outputs["state"]).with_suffix(".work")
        run, final = subc_confine(box_restart, scene, sigma_c, material.density, log_path=f"{log_path}.lammps",
                                  types=types, dump_dir=series_dir(outputs["state"]), workdir=workdir)
        try:
            stress = run.contact_stress()
            love_weber = run.love_weber_stress()
            arrays = run.state_arrays()
            order = arrays["id"] - 1
            for key in ("diameter", "youngs_modulus", "friction_angle_deg", "survival_draw", "source_index"):
                if key in grains:
                    arrays[key] = np.asarray(grains[key])[order]
            arrays["type_youngs_modulus"], arrays["type_friction"] = types.youngs_modulus, types.friction_coefficient
            n = len(order)
            summary = {"study": study["study"], "realization": int(attrs.get("realization", -1)), "boundary": "subc",
                       "n_grains": n, "sigma_c_Pa": sigma_c, "volume_m3": run.volume(),
                       # porosity and window size are those of the box-confined state: the
                       # alpha-shape volume cuts through the boundary grains, so a porosity
                       # from it would need their clipped volumes
                       "porosity": box_summary["porosity"], "window_size_m": box_summary["window_size_m"],
                       "contact_mean_stress_Pa": float(-np.trace(stress) / 3.0),
                       "contact_deviator_norm_Pa": float(np.linalg.norm(stress - np.trace(stress) / 3.0 * np.eye(3))),
                       "love_weber_mean_stress_Pa": float(-np.trace(love_weber) / 3.0),
                       "n_boundary": final["n_boundary"], "boundary_updates": final["boundary_updates"],
                       "unbalanced_force_ratio": final["unbalanced_force_ratio"], "steps": run.step,
                       "lost_atoms": n - run.engine.natoms, **run.health.summary()}
            meta = provenance(study, scene, n_grains=n, sigma_c_Pa=sigma_c, lammps_version=run.engine.version,
                              realization=summary["realization"])
            # what a read of the restart must give back (dem.engine.check_restart_read)
            virial = run.engine.contact_virial()
            write_state(outputs["state"], arrays, {**meta, "summary": summary,
                                                   "contact_virial_J": json.dumps(virial.tolist())})
            with atomic_path(outputs["restart"]) as tmp:
                run.engine.command(f"write_restart {tmp}")
            with atomic_path(outputs["grains"]) as tmp:
                run.engine.command(f"write_dump all custom {tmp} id type radius x y z vx vy vz modify sort id")
            with atomic_path(outputs["surface"]) as tmp:
                write_surface_vtk(run.coupling.caps, tmp)
            write_text(f"{log_path}.in", "\n".join(run.engine.commands) + "\n")
            write_table(outputs["history"], run.history)
            write_table(outputs["summary"], [summary])
            print(f"SUBC at {sigma_c / 1e6:g} MPa: contact mean stress {summary['contact_mean_stress_Pa'] / 1e6:.4f} MPa, "
                  f"{summary['n_boundary']} boundary grains, {run.step} steps")
        finally:
            run.close()
        clear_workdir(workdir)
