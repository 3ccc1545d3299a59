"""Helper run under mpiexec by test_mpi.py: SUBC coupling from a restart, boundary forces out.

usage: python mpi_boundary_forces.py RESTART SCENE.yaml SIGMA_C OUT.npz
Writes (rank 0) the per-grain boundary force arrays gathered by id after the first update
and after 500 coupled steps, and the number of alpha-shape computations each rank made.
"""
import sys
from pathlib import Path

import numpy as np

import dem.boundary.micro as micro
from dem.config import load_config
from dem.engine import AtomTypes
from dem.material import Material
from dem.micro_run import MicroRun, isotropic
from dem.state import mpi_rank, read_state

restart, scene_file, sigma_c, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
scene = load_config(scene_file, "scene")
# count this rank's alpha-shape computations (rank 0 alone should make them)
computations = [0]
compute_surface = micro.alpha_caps


def counted_alpha_caps(*args, **kwargs):
    computations[0] += 1
    return compute_surface(*args, **kwargs)


micro.alpha_caps = counted_alpha_caps
# the confinement's state beside its restart holds the atom types (restarts need the pair model issued again)
material = Material.from_yaml(Path(__file__).resolve().parents[2] / "inputs/materials/eglin_sand.yaml")
types = AtomTypes.from_state(read_state(restart.replace(".restart", ".h5"))[0], material.poisson_ratio,
                             material.restitution)
run = MicroRun(restart, scene, 2720.0, sigma_c, None, stress=isotropic(sigma_c), progress=lambda m: None, types=types)
first = np.column_stack([run.engine.gather(f"d_bf{a}", 1) for a in "xyz"])
ids_first = run.coupling.caps.ids.copy()
run.advance(500)
later = np.column_stack([run.engine.gather(f"d_bf{a}", 1) for a in "xyz"])
positions = run.engine.gather("x", 3)
computations_by_rank = run.engine.all_rows(np.array([[float(computations[0])]]))[:, 0]
n_updates = run.coupling.n_updates
run.close()
if mpi_rank() == 0:
    np.savez(out, first=first, ids_first=ids_first, later=later, positions=positions,
             computations_by_rank=computations_by_rank, n_updates=n_updates)
