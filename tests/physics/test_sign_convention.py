"""One sign convention at every interface (dem.measure): a compressed packing reports tension-
positive tensors (negative diagonal) wherever a tensor leaves a function or enters a table, and
compression-positive scalars under their names (``mean_stress_Pa``, ``q_Pa``, ``sigma_c_Pa``).

Small cells (100 grains) confined to 1 MPa, box (walls) and periodic, and one isotropic path
stage of the periodic cell to 2 MPa."""
import numpy as np
import pandas as pd
import pytest

from conftest import periodic_confined_restart, scene_copy
from dem.confine import confine
from dem.material import sample_grains
from dem.paths import PeriodicPath

BINS = {"youngs_modulus": 2, "friction": 2}
SIGMA_C = 1.0e6   # Pa
N_GRAINS = 100
DIAGONAL = [f"stress_{a}{a}_Pa" for a in "xyz"]
# the means in the tables are the rounded sum of three components divided by 3; relative 1e-15
# covers their rounding and nothing a sign error could hide behind
ROUNDING = 1e-15
JAMMED = 0.5      # fraction of sigma_c above which a row counts as a jammed packing


def _check_table(table, what):
    """Every row of a jammed packing (mean stress at least half of sigma_c) has a negative
    normal stress diagonal, the last row too, and a positive named mean stress equal to -tr/3.
    (Rows of the granular gas early in a confinement are left out: there a separating pair's
    viscous force can pull, and one axis may briefly read a small tension.)"""
    loaded = table[table["mean_stress_Pa"] >= JAMMED * SIGMA_C]
    assert len(loaded) > 0 and loaded.index[-1] == table.index[-1], what
    diag = loaded[DIAGONAL].to_numpy(float)
    assert np.all(diag < 0), f"{what}: a compressed state with a positive normal stress component"
    np.testing.assert_allclose(loaded["mean_stress_Pa"], -diag.mean(axis=1), rtol=ROUNDING, atol=0, err_msg=what)


@pytest.mark.parametrize("scene_name", ["box_confine", "periodic_confine"])
def test_confinement_reports_tension_positive_tensors(tmp_path, eglin, scene_name):
    """The confinement's contact virial (J), its summary's stress columns and its servo history:
    negative diagonal; mean_stress_Pa and sigma_c_Pa positive."""
    grains = sample_grains(eglin, np.random.default_rng(3), N_GRAINS)
    result = confine(grains, eglin, scene_copy(scene_name), SIGMA_C, BINS, seed=1, workdir=tmp_path,
                     progress=lambda m: None)
    assert np.all(result.contact_virial[:3] < 0), result.contact_virial
    summary = pd.DataFrame([result.summary])
    _check_table(summary, f"{scene_name} summary")
    assert summary["sigma_c_Pa"].iloc[0] == SIGMA_C
    # at equilibrium: within the scene's stress tolerance of sigma_c (the servo's criterion)
    tol = scene_copy(scene_name)["equilibrium"]["stress_tolerance"]
    assert abs(summary["mean_stress_Pa"].iloc[0] / SIGMA_C - 1) < tol
    _check_table(pd.DataFrame(result.history), f"{scene_name} history")


def test_path_and_engine_report_tension_positive_tensors(tmp_path, eglin, periodic_scene):
    """An isotropic path stage of a confined periodic cell: the history's stress columns and the
    engine's contact virial (after the stage) have a negative diagonal; the named mean stress
    is positive; q_Pa (axial minus lateral compression) is sigma_xx - sigma_zz."""
    restart, state = periodic_confined_restart(tmp_path, eglin, periodic_scene, N_GRAINS, SIGMA_C, BINS)
    with PeriodicPath(restart, scene_copy("isotropic"), eglin, state, progress=lambda m: None) as path:
        hist = path.isotropic([2.0 * SIGMA_C], []).history
        virial = path.engine.contact_virial()
    _check_table(hist, "isotropic path history")
    np.testing.assert_array_equal(hist["q_Pa"], hist["stress_xx_Pa"] - hist["stress_zz_Pa"])
    assert np.all(virial[:3] < 0), virial
