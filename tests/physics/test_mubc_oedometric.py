"""MUBC as a scene: the oedometric increment of inputs/scenes/mubc_oedometric.yaml on a confined
random packing keeps the lateral strain at zero and the axial stress at the applied one."""
import copy

import numpy as np
import pytest

from conftest import subc_confined_restart
from dem.config import load_config
from dem.oedometric import mubc_increment, mubc_start

BINS = {"youngs_modulus": 3, "friction": 3}
SIGMA_C = 5.0e6  # Pa
N_GRAINS = 200


@pytest.fixture(scope="module")
def scene(root):
    return load_config(root / "inputs/scenes/mubc_oedometric.yaml", "scene")


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin):
    """(restart, AtomTypes) of N_GRAINS Eglin grains box-confined, then SUBC-confined at SIGMA_C."""
    return subc_confined_restart(tmp_path_factory.mktemp("mubc"), eglin, N_GRAINS, SIGMA_C, BINS, seed=3)


@pytest.fixture(scope="module")
def increment(confined, eglin, scene):
    """The scene's increment from the confined packing, through the same start and driver as a
    workflow run (dem.oedometric)."""
    start = mubc_start(confined[0], scene, SIGMA_C, eglin.density, types=confined[1], progress=lambda m: None)
    return mubc_increment(start, SIGMA_C)


def test_scene_is_oedometric(scene):
    """The scene file holds x and y kinematic and z in traction (what the other tests rely on)."""
    assert scene["boundary"] == "mubc" and scene["boundary_settings"]["kinematic_axes"] == ["x", "y"]


def test_lateral_strain_stays_zero(increment):
    """Rows x and y of F (F_xx - 1, F_yy - 1 and the shears F_xy, F_xz, F_yx, F_yz) within 1e-6.

    F follows the reference boundary grains (dem.measure.AncillaryGrid); under MUBC their x and
    y velocities are the prescribed zero and their x and y forces are taken by the boundary, so
    their x and y coordinates do not change at all, and interior grains do not enter F.  The
    residual is round-off (1e-16); 1e-6 is the issue's bound and two orders below the axial
    strain of the increment (about 3e-4), so a lateral component left free (a wrong setforce
    component, a velocity not reset, a reference grain let go) fails it.  Row z is the response.
    """
    F = increment.F
    assert np.abs(F[:2] - np.eye(3)[:2]).max() < 1e-6
    # the increment did load the aggregate: an axial compression far above the lateral bound
    assert F[2, 2] - 1.0 < -1.0e-5


def test_axial_stress_is_the_applied_one(increment, scene):
    """Contact-based sigma_zz equals the applied -(1 + increment) sigma_c within 1 %.

    The contact-based average (1/V) sum over grains of f (x) lever (dem.micro_run.contact_stress)
    is the measure that depends on equilibrium: the Love-Weber sum of the applied tractions
    gives sigma_zz exactly by construction (sum x_q (x) A_q = V I), whatever the grains do.  The
    two differ by (1/V) sum_p r_p (x) x_p over the net forces r_p on the grains (the kinematic
    components of boundary grains are zero: their reaction is minus their contact force), at
    most N mean|r_p| R / V against a stress of about N z f_c d / (6 V) (f_c the mean contact
    normal force, d the mean diameter, z contacts per grain, R the largest distance of a
    grain from the centroid; z = 4.5 and R = 4.6 d on this packing), i.e. at most
    6 R / (z d) ~ 6 times the unbalanced-force ratio mean|r_p| / f_c: the scene's tolerance
    1e-3 bounds the error by ~0.6 %, inside the 1 %.
    """
    tol = scene["equilibrium"]["unbalanced_force_tolerance"]
    assert tol <= 1.5e-3  # 6 x tol must stay under the 1 % (see above)
    assert increment.unbalanced < tol
    target = -(1.0 + scene["numerics"]["mubc_stress_increment"]) * SIGMA_C
    assert increment.applied[2, 2] == pytest.approx(target, rel=1e-12)
    assert abs(increment.contact[2, 2] / target - 1.0) < 0.01
    # the lateral reactions (stored contact forces of the kinematic directions) are the forces
    # the boundary applies: the two stress measures agree on the whole tensor, by the same bound
    assert np.abs(increment.contact - increment.love_weber).max() < 0.01 * SIGMA_C
    assert increment.n_grains == N_GRAINS


def test_lateral_stress_is_the_k0_response(increment):
    """The held lateral boundary takes part of the axial increment: 0 < K0 < 1 with
    K0 = d sigma_xx / d sigma_zz (and yy) of an elastic-frictional packing (nu in (0, 0.5))."""
    d = increment.contact - increment.contact_start
    for i in (0, 1):
        k0 = d[i, i] / d[2, 2]
        assert 0.0 < k0 < 1.0, (i, k0)


def test_scene_alpha_sets_the_boundary(confined, eglin, scene):
    """The scene's boundary_settings.alpha_radius_factor is the probe of the run's surface:
    alpha = (factor rbar)^2 at every update, and a smaller probe finds more boundary grains
    (it enters surface dimples the default (4 rbar)^2 bridges)."""
    counts = {}
    for factor in (scene["boundary_settings"]["alpha_radius_factor"], 2.0):
        sc = copy.deepcopy(scene)
        sc["boundary_settings"]["alpha_radius_factor"] = factor
        with mubc_start(confined[0], sc, SIGMA_C, eglin.density, types=confined[1], progress=lambda m: None)() as run:
            r = run.engine.gather("radius", 1)
            assert run.coupling.alpha == pytest.approx((factor * r.mean()) ** 2, rel=1e-12, abs=0.0)
            assert run.coupling.kinematic_axes == (True, True, False)
            counts[factor] = run.coupling.caps.n_boundary
    assert counts[2.0] > counts[scene["boundary_settings"]["alpha_radius_factor"]]
