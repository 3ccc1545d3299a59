"""Crushing paths of a small periodic cell (slow, LAMMPS): the volume split of a real crush-up
sums to its measured ln(V0/V) with a replacement loss the solid books explain, and the energy
audit of a CTC run with crushing closes with the crushing term (the workflow audits crushing
CTC paths too)."""
import numpy as np
import pytest

from conftest import periodic_confined_restart, scene_copy

from analysis.energy import closure
from analysis.finite_strain import crushing_volume_split

BINS = {"youngs_modulus": 2, "friction": 2}
SIGMA_C = 5.0e6  # Pa, confinement of the cell the paths start from


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin, periodic_scene):
    """200 grains confined in a periodic cell to 5 MPa, with the restart of that state."""
    return periodic_confined_restart(tmp_path_factory.mktemp("crush_split"), eglin, periodic_scene, 200, SIGMA_C,
                                     BINS)


def _crushing_scene(name):
    scene = scene_copy(name)
    # d_min 0.2 mm instead of the scene's 0.1 mm keeps the fragment count and the run small
    scene["crushing"]["d_min"] = 0.2e-3
    return scene


@pytest.mark.slow
def test_volume_split_of_a_crush_up(eglin, confined):
    """Isotropic crushing from 5 to 60 MPa (no audit)."""
    from dem.paths import PeriodicPath

    restart, state = confined
    with PeriodicPath(restart, _crushing_scene("isotropic_crushing"), eglin, state, seed=4,
                      progress=lambda m: None) as path:
        hist = path.isotropic([60.0e6], []).history
    assert hist["n_broken"].iloc[-1] > 0
    s = crushing_volume_split(hist)
    parts = s["pore_compaction_strain"] + s["replacement_loss_strain"] + s["released_pore_strain"]
    # the parts are logs of volume ratios that multiply to V0/V: equal to round-off
    np.testing.assert_allclose(parts, hist["volumetric_strain"], rtol=0, atol=1e-12)
    # no internal porosity in the scene: nothing is released, and the whole fall of the
    # sphere volume is replacement loss
    np.testing.assert_allclose(s["released_pore_strain"], 0.0, atol=1e-12)
    sphere = (1.0 - hist["porosity"]) * hist["volume_m3"]
    np.testing.assert_allclose(s["replacement_loss_m3"], sphere.iloc[0] - sphere, rtol=1e-9,
                               atol=1e-9 * sphere.iloc[0])
    # replacement loss appears exactly where grains broke, and it is a real part of the strain
    broke = hist["n_broken"].to_numpy() > 0
    assert np.all(s["replacement_loss_m3"].to_numpy()[~broke] == 0.0)
    assert s["replacement_loss_strain"].iloc[-1] > 0.0
    assert 0.0 < s["pore_compaction_strain"].iloc[-1] < hist["volumetric_strain"].iloc[-1]
    np.testing.assert_allclose(s["inter_granular_porosity"] + s["intra_granular_porosity"], hist["total_porosity"],
                               rtol=0, atol=1e-12)


@pytest.mark.slow
def test_energy_books_close_ctc_with_crushing(eglin, confined):
    """CTC at 30 MPa with crushing (isotropic 5 -> 30 MPa, then 1 % axial strain), sampled every
    5 steps (about 20 s): grains break and the books close with the crushing term."""
    from dem.paths import PeriodicPath

    restart, state = confined
    with PeriodicPath(restart, _crushing_scene("ctc_crushing"), eglin, state, seed=4, progress=lambda m: None,
                      energy_every=5) as path:
        hist = path.ctc(30.0e6, axial_strain=0.01).history
        replacements = path.audit.replacements
    assert hist["n_broken"].iloc[-1] > 0 and replacements > 0
    c = closure(hist)
    # the energy-audit issue's bound: |W - (stored + kinetic + dissipated)| below 5 % of W
    # (measured 0.30 %; 0.35 % sampling every step at 40 MPa to 2 %)
    assert c["work_J"] > 0 and c["relative_residual"] < 0.05, c
    # the crushing term is needed to close them: measured 4.5 % of the work, fifteen times the
    # residual, so the books without it would be off by more than the residual allows
    assert c["dissipated_crushing_J"] > 5 * abs(c["residual_J"])
    assert closure(hist[hist["stage"] == "shear"])["relative_residual"] < 0.05
