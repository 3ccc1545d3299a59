"""KUBC on a confined random packing: the measured deformation gradient is the prescribed one."""
import numpy as np
import pytest
from scipy.linalg import logm

from conftest import subc_confined_restart
from dem.config import load_config
from dem.micro_run import MicroRun

BINS = {"youngs_modulus": 3, "friction": 3}
SIGMA_C = 5.0e6  # Pa
N_GRAINS = 300


@pytest.fixture(scope="module")
def confined_restart(tmp_path_factory, eglin):
    """A random packing of N_GRAINS Eglin grains, box-confined then SUBC-confined at SIGMA_C."""
    return subc_confined_restart(tmp_path_factory.mktemp("kubc"), eglin, N_GRAINS, SIGMA_C, BINS, seed=3)


def test_kubc_prescribed_isotropic_F(confined_restart, eglin, root):
    """F = (1 - 1e-3) I prescribed as L = log(F) / T on the boundary grains: measured F within 1e-4.

    1e-4 is the issue's tolerance.  The grid follows the reference boundary grains, which
    KUBC moves by the prescribed field, so the residual is the chunk-wise (forward Euler)
    integration of v = L (x - c), of order |log F|^2 / n_chunks, far below 1e-4; a wrong
    centre, a missed spin or velocity reset, or grains left off the kinematic group fail it.
    """
    scene = load_config(root / "inputs/scenes/kubc_probe.yaml", "scene")
    target = (1.0 - 1.0e-3) * np.eye(3)
    with MicroRun(confined_restart[0], scene, eglin.density, SIGMA_C, types=confined_restart[1], progress=lambda m: None) as run:
        steps = 2000
        F0 = run.deformation_gradient()
        sigma0 = run.contact_stress()
        run.set_load(velocity_gradient=np.real(logm(target)) / (steps * run.time_step))
        run.advance(steps)
        run.set_load(velocity_gradient=np.zeros((3, 3)))
        run.equilibrate(label="hold")
        F = run.deformation_gradient() @ np.linalg.inv(F0)
        sigma = run.contact_stress()
        assert run.engine.natoms == N_GRAINS
    assert np.abs(F - target).max() < 1e-4
    # a compression of a packing at 5 MPa raises its mean stress (the response is loaded)
    assert -np.trace(sigma) / 3.0 > -np.trace(sigma0) / 3.0
