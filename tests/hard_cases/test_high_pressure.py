"""Hard case: isotropic compression of a small periodic packing to 400 MPa without crushing."""
import copy
import math

import numpy as np
import pytest

from dem.confine import confine
from dem.material import sample_grains
from dem.paths import PeriodicPath

BINS = {"youngs_modulus": 2, "friction": 2}


def test_isotropic_to_400_mpa_stays_sound(root, tmp_path, eglin, periodic_scene, record_property):
    """300 grains from 5 to 50 and 400 MPa (no crushing): every recorded number finite, no grain
    lost, every stage ends at its target, kinetic energy bounded, overlaps reported.

    Kinetic bound: KE below 1e-4 of p V, the work scale of the cell; a quasi-static path at
    inertial number 1e-3 has KE/(pV) of order I^2 = 1e-6, a blow-up reaches order 1.
    Overlap: reported (record_property 'max_overlap_over_radius'); asserted below 0.5 of the
    smaller radius, the point where a contact could swallow the smaller grain's centre region.
    """
    grains = sample_grains(eglin, np.random.default_rng(8), 300)
    restart = tmp_path / "confined.restart"
    confined = confine(grains, eglin, periodic_scene, 5.0e6, BINS, seed=2, workdir=tmp_path / "w",
                       restart_path=str(restart), progress=lambda m: None)
    from dem.config import load_config
    scene = copy.deepcopy(load_config(root / "inputs/scenes/isotropic.yaml", "scene"))
    state = confined.arrays
    with PeriodicPath(restart, scene, eglin, state, progress=lambda m: None) as path:
        result = path.isotropic([5.0e6, 50.0e6, 400.0e6], [])
        path.engine.run_commands(["compute hp_dist all pair/local dist cutoff radius",
                                  "compute hp_ids all property/local patom1 patom2 cutoff radius"])
        path.engine.run(0)
        dist = np.array(path.engine.lmp.numpy.extract_compute("hp_dist", 2, 1))
        tags = np.array(path.engine.lmp.numpy.extract_compute("hp_ids", 2, 2)).astype(int)
        radius = path.engine.gather("radius", 1)
        natoms = path.engine.natoms
    hist = result.history
    numeric = hist.select_dtypes(include=[np.number]).drop(columns=["unbalanced_force_ratio"])
    assert np.all(np.isfinite(numeric.to_numpy()))
    assert natoms == len(state["id"])
    assert np.all(hist["n_grains"] == len(state["id"]))
    ends = hist[hist.get("stage_end", False) == True]  # noqa: E712
    tol = scene["equilibrium"]["stress_tolerance"]
    assert np.allclose(ends["mean_stress_Pa"], [5.0e6, 50.0e6, 400.0e6], rtol=tol)
    ke_ratio = hist["kinetic_energy_J"] / (hist["mean_stress_Pa"] * hist["volume_m3"])
    assert ke_ratio.max() < 1e-4
    i, j = tags[:, 0] - 1, tags[:, 1] - 1
    overlap = radius[i] + radius[j] - dist
    ratio = overlap / np.minimum(radius[i], radius[j])
    record_property("max_overlap_over_radius", float(ratio.max()))
    record_property("mean_overlap_over_radius", float(ratio.mean()))
    record_property("volumetric_strain_at_400MPa", float(ends["volumetric_strain"].iloc[-1]))
    print(f"400 MPa: max overlap / smaller radius {ratio.max():.3f}, mean {ratio.mean():.3f}, "
          f"volumetric strain {ends['volumetric_strain'].iloc[-1]:.4f}, porosity {ends['porosity'].iloc[-1]:.4f}")
    assert np.all(overlap > 0)  # 'cutoff radius' lists touching pairs only
    assert ratio.max() < 0.5
    # denser at every level (no crushing: porosity only falls)
    assert np.all(np.diff(ends["porosity"].to_numpy()) < 0)
