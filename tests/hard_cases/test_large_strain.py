"""Isotropic compression to 24 % volumetric strain under SUBC and under KUBC (dissertation
Fig. 5.36): the run completes with every grain kept and a closed surface at every update."""
import math

import numpy as np
import pytest

from conftest import subc_confined_restart
from dem.config import load_config
from dem.micro_run import MicroRun, isotropic

BINS = {"youngs_modulus": 3, "friction": 3}
SIGMA_C = 5.0e6          # Pa
N_GRAINS = 300
VOLUMETRIC_STRAIN = 0.24  # Fig. 5.36
STEPS = 30_000            # compression steps (KUBC); SUBC stops when the strain is reached
# |sum A_q| / sum |A_q| of alpha_caps is at rounding level for a closed 2-chain (its own
# tests ask 1e-10); 1e-9 leaves room for the larger coordinates of a compressed aggregate.
CLOSURE = 1e-9


@pytest.fixture(scope="module")
def confined_restart(tmp_path_factory, eglin):
    return subc_confined_restart(tmp_path_factory.mktemp("large_strain"), eglin, N_GRAINS, SIGMA_C, BINS, seed=5)


def _scene(root, boundary):
    scene = load_config(root / f"inputs/scenes/{boundary}_probe.yaml", "scene")
    scene["numerics"]["check_interval"] = 100
    return scene


def _check_surface_history(run):
    closure = run.coupling.closure
    assert len(closure) > 3, "the surface must have been recomputed during the compression"
    assert all(c["closure"] < CLOSURE for c in closure)
    assert all(c["volume_m3"] > 0 and c["n_boundary"] >= 4 for c in closure)


@pytest.mark.slow
def test_kubc_isotropic_compression_24_percent(confined_restart, eglin, root):
    """KUBC: L = log(J^(1/3)) I / T with J = 0.76 over STEPS steps; the grid's det F is the
    prescribed J within 1 % (the grid follows the reference boundary grains, which leave the
    kinematic set as the boundary is re-found, so F is exact only up to their later motion)."""
    scene = _scene(root, "kubc")
    with MicroRun(confined_restart[0], scene, eglin.density, SIGMA_C, types=confined_restart[1], progress=lambda m: None) as run:
        target_j = 1.0 - VOLUMETRIC_STRAIN
        rate = math.log(target_j) / 3.0 / (STEPS * run.time_step)
        run.set_load(velocity_gradient=rate * np.eye(3))
        run.advance(STEPS)
        run.set_load(velocity_gradient=np.zeros((3, 3)))
        j = float(np.linalg.det(run.deformation_gradient()))
        assert run.engine.natoms == N_GRAINS
        _check_surface_history(run)
    assert j == pytest.approx(target_j, rel=0.01)


@pytest.mark.slow
def test_subc_isotropic_compression_24_percent(confined_restart, eglin, root):
    """SUBC: the applied pressure grows geometrically (2 % per 100 steps) until the grid's
    det F reaches 0.76; every grain is kept and the surface closes at every update."""
    scene = _scene(root, "subc")
    with MicroRun(confined_restart[0], scene, eglin.density, SIGMA_C, types=confined_restart[1], stress=isotropic(SIGMA_C),
                  progress=lambda m: None) as run:
        p, j = SIGMA_C, 1.0
        for _ in range(3000):
            j = float(np.linalg.det(run.deformation_gradient()))
            if j <= 1.0 - VOLUMETRIC_STRAIN:
                break
            p *= 1.02
            run.set_load(stress=isotropic(p))
            run.advance(100)
        assert run.engine.natoms == N_GRAINS
        _check_surface_history(run)
    assert j <= 1.0 - VOLUMETRIC_STRAIN, f"compression stopped at J = {j:.3f}, p = {p:.3g} Pa"
