"""Periodic loading paths (dem.paths): CTC lateral stress control, isotropic unload-reload,
strain measures from the cell.  Small cells (400 grains), a few per cent of strain."""
import math

import numpy as np
import pytest

from conftest import periodic_confined_restart, scene_copy
from dem.paths import PeriodicPath

BINS = {"youngs_modulus": 2, "friction": 2}
SIGMA_C = 5.0e6  # Pa, the CTC confinement for the lateral-stress check


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin, periodic_scene):
    """400 grains confined in a periodic cell to 5 MPa, with the restart of that state."""
    return periodic_confined_restart(tmp_path_factory.mktemp("confined"), eglin, periodic_scene, 400, SIGMA_C, BINS)


def test_ctc_lateral_stress_within_one_percent(root, eglin, confined):
    """CTC at 5 MPa: sigma_xx and sigma_yy stay within 1 % of sigma_c at every record of the
    axial stage (3 % axial strain).

    Measured as the contact-virial stress of the cell averaged over each record interval
    (200 steps), from the first record of the axial stage (the isotropic equilibrium it starts
    from) to the last.  1 % is the issue's bound.  The axial stress must rise meanwhile (q > 0
    and growing), else the test would pass on a cell that is not being loaded.
    """
    restart, state = confined
    scene = scene_copy("ctc")
    with PeriodicPath(restart, scene, eglin, state, progress=lambda m: None) as path:
        result = path.ctc(SIGMA_C, axial_strain=0.03)
    shear = result.history[result.history["stage"] == "shear"]
    assert len(shear) > 20
    lateral = np.abs(shear[["lateral_error_x", "lateral_error_y"]].to_numpy())
    assert lateral.max() < 0.01
    # the same numbers from the stress columns (the error columns are not the only record)
    for axis in ("xx", "yy"):
        assert np.all(np.abs(-shear[f"stress_{axis}_Pa"] / SIGMA_C - 1.0) < 0.01)  # tension positive
    assert shear["shear_axial_strain"].iloc[-1] >= 0.03
    q = shear["q_Pa"].to_numpy()
    assert q[-1] > 0.1 * SIGMA_C and q[-1] > q[0]
    # q is the axial minus the lateral compression, sigma_x - sigma_z of the recorded
    # (tension-positive) tensor
    np.testing.assert_allclose(q, shear["stress_xx_Pa"] - shear["stress_zz_Pa"], rtol=0, atol=1e-6 * SIGMA_C)
    # axial strain from the cell: -ln(Lz / Lz at the start of axial loading), and it grows
    assert np.all(np.diff(shear["shear_axial_strain"].to_numpy()) > 0)


def test_isotropic_unload_reload(root, eglin, confined):
    """Load to 20 MPa, unload to 10, reload to 20: every stage ends at its target within the
    scene's stress tolerance on every normal component; the strain measures agree with the
    cell volume; unloading recovers part of the strain and reloading takes it back."""
    restart, state = confined
    scene = scene_copy("isotropic")
    tol = scene["equilibrium"]["stress_tolerance"]
    with PeriodicPath(restart, scene, eglin, state, progress=lambda m: None) as path:
        v0 = float(np.prod(path.length0))
        result = path.isotropic([5.0e6, 20.0e6], unload_levels_Pa=[20.0e6], unload_fraction=0.5)
        natoms = path.engine.natoms
    hist = result.history
    assert natoms == len(state["id"])
    ends = hist[hist.get("stage_end", False) == True]  # noqa: E712
    assert list(ends["stage"]) == ["load_5e+06", "load_2e+07", "unload_2e+07", "reload_2e+07"]
    targets = [5.0e6, 20.0e6, 10.0e6, 20.0e6]
    for (_, row), target in zip(ends.iterrows(), targets):
        for axis in ("xx", "yy", "zz"):
            assert abs(-row[f"stress_{axis}_Pa"] / target - 1.0) < tol  # tension positive
        assert row["unbalanced_force_ratio"] < scene["equilibrium"]["unbalanced_force_tolerance"]
    # F = diag(L/L0): volumetric log strain is ln(V0/V) exactly (rounding only)
    np.testing.assert_allclose(hist["volumetric_strain"], np.log(v0 / hist["volume_m3"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(hist["volumetric_strain"],
                               -(hist["log_strain_x"] + hist["log_strain_y"] + hist["log_strain_z"]),
                               rtol=0, atol=1e-12)
    # porosity from the same volume with a fixed solid volume (no crushing)
    solid = (1.0 - hist["porosity"]) * hist["volume_m3"]
    np.testing.assert_allclose(solid, solid.iloc[0], rtol=1e-12)
    e = ends["volumetric_strain"].to_numpy()
    assert e[1] > e[0]           # compression from 5 to 20 MPa
    assert 0.0 < e[1] - e[2]     # unloading recovers strain...
    assert e[2] > e[0]           # ...but not all of it (plastic compaction above 5 MPa)
    assert e[3] > e[2]           # reloading compresses again
    # time increases with the steps at the recorded time step
    assert np.all(np.diff(hist["time_s"].to_numpy()) >= 0)


def test_bad_input(root, eglin, confined):
    restart, state = confined
    scene = scene_copy("isotropic")
    with PeriodicPath(restart, scene, eglin, state, progress=lambda m: None) as path:
        with pytest.raises(ValueError, match="levels_Pa"):
            path.isotropic([20.0e6, 5.0e6])
        with pytest.raises(ValueError, match="unload_fraction"):
            path.isotropic([5.0e6], [5.0e6], unload_fraction=1.5)
        with pytest.raises(ValueError, match="axial_strain"):
            path.ctc(SIGMA_C, axial_strain=-0.1)
    walls = dict(scene, boundary="walls")
    with pytest.raises(ValueError, match="boundary"):
        PeriodicPath(restart, walls, eglin, state)
    with pytest.raises(ValueError, match="radius"):
        PeriodicPath(restart, scene, eglin, {"id": state["id"]})


def test_rule_entry_point_writes_tables(root, tmp_path, eglin, confined):
    """run_path_rule reads the confined state (HDF5) and restart and writes history and summary
    tables whose last stage ends at the requested level (the scene's stress tolerance)."""
    import pandas as pd

    from dem.paths import run_path_rule
    from dem.state import write_state

    restart, state = confined
    state_path = tmp_path / "state.h5"
    write_state(state_path, state, {"study": "test"})
    scene = scene_copy("isotropic")
    outputs = {"history": tmp_path / "history.csv", "summary": tmp_path / "summary.csv"}
    run_path_rule(state_path, restart, {"study": "test", "seed": 3}, root / "inputs/materials/eglin_sand.yaml",
                  scene, 0, outputs, tmp_path / "path.log", levels_Pa=[5.0e6, 10.0e6], unload_levels_Pa=[])
    hist = pd.read_csv(outputs["history"])
    summary = pd.read_csv(outputs["summary"])
    assert abs(summary["final_mean_stress_Pa"].iloc[0] / 10.0e6 - 1.0) < scene["equilibrium"]["stress_tolerance"]
    assert hist["stage"].iloc[-1] == "load_1e+07"
    assert summary["n_grains"].iloc[0] == len(state["id"])
    bad = dict(scene, path="confine")
    with pytest.raises(ValueError, match="path"):
        run_path_rule(state_path, restart, {"study": "test", "seed": 3}, root / "inputs/materials/eglin_sand.yaml",
                      bad, 0, outputs, tmp_path / "bad.log")
