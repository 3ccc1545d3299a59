"""Run health wired into the runs: a normal run records its invariants within the limits, a
run with a bad setting stops with a message naming the scene field and keeps its last good
state on disk (confinement, finite-strain path, micro-boundary run)."""
import copy
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import periodic_confined_restart, scene_copy
from dem.confine import confine
from dem.health import HealthError, max_overlap_ratio
from dem.material import sample_grains
from dem.paths import PeriodicPath
from dem.state import read_state

BINS = {"youngs_modulus": 2, "friction": 2}
SIGMA_C = 5.0e6
N_GRAINS = 300
HEALTH_KEYS = ("lost_atoms", "overlap_ratio", "kinetic_energy_ratio", "inertial_number", "time_step_ratio")


def _confine(scene, tmp_path, eglin, seed=8):
    grains = sample_grains(eglin, np.random.default_rng(seed), N_GRAINS)
    return confine(grains, eglin, scene, SIGMA_C, BINS, seed=2, workdir=tmp_path / "work", progress=lambda m: None)


@pytest.mark.parametrize("scene_name", ["box_confine", "periodic_confine"])
def test_confinement_summary_carries_health_within_limits(tmp_path, eglin, scene_name):
    """Every worst value finite and within its limit.  Two values are known in advance: the
    time step is dt_safety of the Rayleigh time of the smallest grain (mass scaling keeps R
    sqrt(rho) of the grains below R_q at that of R_q), and the servo caps the strain rate at
    the rate of the scene's inertial number at sigma_c, which it reaches while compacting
    (1 % tolerance: the cap is applied to each axis's rate step by step)."""
    scene = scene_copy(scene_name)
    s = _confine(scene, tmp_path, eglin).summary
    limits = scene["health"]
    assert s["health_checks"] >= 2
    for key in HEALTH_KEYS:
        assert math.isfinite(s[f"health_max_{key}"]), key
        assert s[f"health_max_{key}"] <= limits[f"max_{key}"], key
    assert s["health_max_lost_atoms"] == 0
    assert s["health_max_time_step_ratio"] == pytest.approx(scene["numerics"]["dt_safety"], rel=1e-6)
    i_scene = scene["numerics"]["inertial_number"]
    assert 0.5 * i_scene < s["health_max_inertial_number"] < 1.01 * i_scene
    assert 0.0 < s["health_max_overlap_ratio"] < 0.2  # grains in contact, at 5 MPa far below the limit


def test_too_large_time_step_stops_at_once_with_the_field_and_the_start_state(tmp_path, eglin):
    """dt_safety 0.8 (above the 0.5 limit): the first check fails, the message names
    health.max_time_step_ratio and numerics.dt_safety, and the start state is on disk."""
    scene = scene_copy("periodic_confine")
    scene["numerics"]["dt_safety"] = 0.8
    with pytest.raises(HealthError) as err:
        _confine(scene, tmp_path, eglin)
    e = err.value
    assert e.field == "health.max_time_step_ratio" and e.value == pytest.approx(0.8, rel=1e-6)
    assert "health.max_time_step_ratio" in str(e) and "numerics.dt_safety" in str(e)
    assert Path(e.state_path) == tmp_path / "work" / "last_good.h5"
    arrays, attrs = read_state(e.state_path)
    assert len(arrays["id"]) == N_GRAINS and int(attrs["step"]) == 0
    assert np.isfinite(arrays["position"]).all()


def test_tight_overlap_limit_stops_later_and_keeps_a_state_within_it(tmp_path, eglin):
    """max_overlap_ratio 2e-2 (the confined state reaches about 5e-2): contacts deepen while
    compacting and cross it after some checks; the state kept is that of the last passing
    check, earlier than the failure, and its overlaps (recomputed from the saved arrays) are
    within the limit."""
    scene = scene_copy("periodic_confine")
    scene["health"].update(max_overlap_ratio=2.0e-2, check_every=200)
    with pytest.raises(HealthError) as err:
        _confine(scene, tmp_path, eglin)
    e = err.value
    assert e.field == "health.max_overlap_ratio" and e.value > 2.0e-2
    assert "numerics.dt_safety" in str(e) and "scene 'periodic-confine'" in str(e)
    arrays, attrs = read_state(e.state_path)
    assert 0 < int(attrs["step"]) < e.step
    kept = max_overlap_ratio(arrays["position"], arrays["radius"], arrays["box"], (True, True, True))
    assert kept <= 2.0e-2


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin, periodic_scene):
    return periodic_confined_restart(tmp_path_factory.mktemp("health_path"), eglin, periodic_scene, N_GRAINS,
                                     SIGMA_C, BINS)


def test_path_summary_carries_health_and_a_bad_limit_stops_it(tmp_path, eglin, confined):
    """Isotropic 5 -> 20 MPa: health in the summary within limits, the inertial number at most
    the scene's (the path caps its rate at the current stress); then a kinetic-energy limit
    below the quasi-static level stops the same path at its first check, naming the field."""
    restart, state = confined
    scene = scene_copy("isotropic")
    with PeriodicPath(restart, scene, eglin, state, progress=lambda m: None) as path:
        s = path.isotropic([SIGMA_C, 20.0e6], []).summary
    for key in HEALTH_KEYS:
        assert s[f"health_max_{key}"] <= scene["health"][f"max_{key}"], key
    assert s["health_max_inertial_number"] <= 1.01 * scene["numerics"]["inertial_number"]
    bad = copy.deepcopy(scene)
    bad["health"]["max_kinetic_energy_ratio"] = 1.0e-12
    kept = tmp_path / "iso.last_good.h5"
    with pytest.raises(HealthError) as err:
        with PeriodicPath(restart, bad, eglin, state, progress=lambda m: None, health_path=kept) as path:
            path.isotropic([SIGMA_C, 20.0e6], [])
    assert err.value.field == "health.max_kinetic_energy_ratio"
    assert "numerics.inertial_number" in str(err.value)
    arrays, _ = read_state(kept)
    assert len(arrays["id"]) == N_GRAINS


def test_micro_run_measures_the_lattice_overlap_and_stops_below_it(tmp_path, root):
    """A KUBC block of FCC cells at the uniform overlap delta of 5 MPa: the check at the first
    record gives delta / R to rounding; a limit at half of it stops the run at that record."""
    sys.path.insert(0, str(root / "tests" / "physics"))
    import test_probes as fcc

    run, delta, _, n = fcc._fcc_run(tmp_path, root, "kubc", 2)
    with run:
        run.record()
        assert run.health.summary()["health_max_overlap_ratio"] == pytest.approx(delta / fcc.RADIUS, rel=1e-9)
        assert run.health.summary()["health_max_time_step_ratio"] == pytest.approx(0.2, rel=1e-6)
    (tmp_path / "again").mkdir()
    run, delta, _, n = fcc._fcc_run(tmp_path / "again", root, "kubc", 2)
    run.health.limits = dataclasses.replace(run.health.limits, max_overlap_ratio=0.5 * delta / fcc.RADIUS)
    with run, pytest.raises(HealthError) as err:
        run.record()
    assert err.value.field == "health.max_overlap_ratio"
    # default place of the state: beside the run's LAMMPS log
    assert Path(err.value.state_path) == tmp_path / "again" / "kubc.last_good.h5"
    assert len(read_state(err.value.state_path)[0]["id"]) == n
