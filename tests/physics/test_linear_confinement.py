"""A scene with the linear (Cundall–Strack) contact law runs a whole confinement: LAMMPS gets
``hooke`` springs, the servo reaches sigma_c, and the run-health time-step check measures the
step against the linear law's own contact time pi sqrt(m*/k_n), not the Rayleigh time that
bounds the step of Hertz contacts (measured against that, the check reports another ratio)."""
import numpy as np
import pytest

from conftest import scene_copy


@pytest.mark.slow
def test_linear_contact_confinement_reaches_sigma_c_with_its_own_time_step(tmp_path, eglin):
    from dem.confine import confine
    from dem.material import sample_grains

    scene = scene_copy("periodic_confine")
    scene["numerics"]["mass_scaling_quantile"] = 0.0  # the linear law's contact time follows sqrt(m)
    scene["contact"] = {"normal": "linear", "reference_radius_m": 2.0e-4, "reference_overlap": 1.0e-3}
    grains = sample_grains(eglin, np.random.default_rng(3), 150)
    result = confine(grains, eglin, scene, 1.0e6, {"youngs_modulus": 2, "friction": 2}, seed=1,
                     workdir=tmp_path, progress=lambda m: None)
    assert any(c.startswith("pair_coeff 1 1 hooke") for c in result.commands)
    s = result.summary
    assert abs(s["mean_stress_Pa"] - 1.0e6) / 1.0e6 < scene["equilibrium"]["stress_tolerance"]
    assert s["lost_atoms"] == 0
    # the step is dt_safety times the contact time of the lightest pair on the stiffest spring
    assert s["health_max_time_step_ratio"] == pytest.approx(scene["numerics"]["dt_safety"], rel=1e-6)
