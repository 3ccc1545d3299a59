"""SUBC traction in LAMMPS: the per-atom force array follows the grains, a load change acts at once."""
import numpy as np

from conftest import fcc_block_data
from dem.config import load_config
from dem.engine import AtomTypes, rayleigh_time_step
from dem.micro_run import MicroRun, isotropic

RADIUS, DENSITY, YOUNGS, POISSON = 0.5e-3, 2650.0, 70e9, 0.17
SIGMA_C = 1.0e6


def _fcc_block(tmp_path, root, cells=3):
    """A block of cells^3 FCC unit cells of touching equal spheres under SUBC at SIGMA_C."""
    data, bounds = fcc_block_data(tmp_path, RADIUS, DENSITY, cells)
    types = AtomTypes(np.array([YOUNGS]), np.array([0.0]), POISSON, 0.5)
    scene = load_config(root / "inputs/scenes/subc_probe.yaml", "scene")
    scene["effects"] = ["cundall_damping"]
    dt = rayleigh_time_step(RADIUS, DENSITY, YOUNGS, POISSON, scene["numerics"]["dt_safety"])
    return MicroRun.from_data_file(data, bounds, types, scene, DENSITY, SIGMA_C, dt, stress=isotropic(SIGMA_C),
                                   progress=lambda s: None)


def _local(run):
    lmp = run.engine.lmp
    n = lmp.extract_global("nlocal")
    ids = np.asarray(lmp.numpy.extract_atom("id")[:n], dtype=np.int64) - 1
    applied = np.array(lmp.numpy.fix_external_get_force("boundary_traction")[:n])
    return ids, applied, np.array(lmp.numpy.extract_atom("f")[:n])


def _by_id(run, n):
    f = np.zeros((n, 3))
    f[run.coupling.caps.ids] = run.coupling.boundary_forces()
    return f


def test_traction_array_follows_grains_through_sorting(tmp_path, root):
    """Sorting on other bins permutes the local atoms; each grain keeps its f_q exactly."""
    with _fcc_block(tmp_path, root) as run:
        n = run.engine.natoms
        before, _, _ = _local(run)  # the order in which the first surface's forces were written
        # re-sort on finer bins at every step (sorting happens when neighbour lists are rebuilt)
        run.engine.run_commands([f"atom_modify sort 1 {1.3 * RADIUS:.6g}", "neigh_modify delay 0 every 1 check no"])
        run.engine.run(0)
        run.coupling.skin = 1e9  # no surface update: the array keeps those values
        run.advance(100)
        ids, applied, _ = _local(run)
        assert run.coupling.n_updates == 1
        assert not np.array_equal(ids, before)  # the sort really permuted them
        assert np.abs(applied).max() > 0
        assert np.array_equal(applied, _by_id(run, n)[ids])


def test_load_change_is_added_to_the_current_forces(tmp_path, root):
    """A new SUBC stress (set_load) writes the new f_q and adds f_new - f_old to the forces the
    next run starts from (it continues without LAMMPS' set-up), so no step feels the old load."""
    with _fcc_block(tmp_path, root) as run:
        run.advance(50)
        n = run.engine.natoms
        ids, _, f0 = _local(run)
        old = _by_id(run, n)[ids]
        run.set_load(stress=isotropic(2.0 * SIGMA_C))
        ids1, applied, f1 = _local(run)
        assert np.array_equal(ids1, ids)
        new = _by_id(run, n)[ids]
        scale = np.abs(new).max()
        assert scale > 0 and np.abs(new - old).max() > 0.4 * scale  # the load (and surface) changed
        np.testing.assert_allclose(applied, new, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(f1 - f0, new - old, rtol=0, atol=1e-9 * scale)
