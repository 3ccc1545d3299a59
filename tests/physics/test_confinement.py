"""Box (internal compaction) and periodic confinement reach sigma_c at equilibrium (n = 1e3)."""
import numpy as np
import pytest

from dem.cloud import draw_realization, write_source_model
from dem.confine import confine

BINS = {"youngs_modulus": 3, "friction": 3}


@pytest.fixture(scope="module")
def realization(tmp_path_factory, eglin):
    src = tmp_path_factory.mktemp("source") / "source.h5"
    write_source_model(src, eglin, 50_000, seed=11, chunk=20_000)
    return draw_realization(src, 1000, seed=11, realization=0)


@pytest.mark.slow
@pytest.mark.parametrize("scene_name", ["box_scene", "periodic_scene"])
@pytest.mark.parametrize("sigma_c", [1.0e6, 5.0e6])
def test_confinement_reaches_target_at_equilibrium(request, tmp_path, realization, eglin, scene_name, sigma_c):
    """Mean stress within 1 % of sigma_c and the scene's equilibrium criteria met.

    1 % is the issue's tolerance; the scene asks for 0.5 %, so a pass here is not luck of the
    last check.  Independently of the servo's own bookkeeping, the final state is re-measured.
    """
    scene = request.getfixturevalue(scene_name)
    result = confine(realization, eglin, scene, sigma_c, BINS, seed=5, workdir=tmp_path, progress=lambda m: None)
    s = result.summary
    assert abs(s["mean_stress_Pa"] - sigma_c) / sigma_c < 0.01
    assert s["unbalanced_force_ratio"] < scene["equilibrium"]["unbalanced_force_tolerance"]
    assert s["lost_atoms"] == 0
    # grains keep their sampled sizes (box: after the similarity rescale)
    np.testing.assert_allclose(result.arrays["radius"], 0.5 * result.arrays["diameter"], rtol=2e-3)
    # a dense packing, not a gas: porosity of a sand-like polydisperse packing
    assert 0.30 < s["porosity"] < 0.50
    assert s["coordination_number"] > 2.0
