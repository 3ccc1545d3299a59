"""Run-health invariants (dem.health) against hand-built cases with known answers."""
import math

import numpy as np
import pytest

from dem import health
from dem.boundary import for_scene
from dem.engine import AtomTypes, Engine, rayleigh_time_step, setup_commands, write_data_file
from dem.state import read_state

DENSITY = 2720.0
NU = 0.17
YOUNGS = 95.9e9


# -- pure functions ----------------------------------------------------------------------

def test_overlap_ratio_of_two_unequal_grains_is_overlap_over_smaller_radius():
    """Grains of radii 1e-4 and 3e-4 m at overlap 2e-6 m: ratio 0.02 to rounding (1e-9)."""
    r = np.array([1.0e-4, 3.0e-4])
    x = np.array([[0.0, 0.0, 0.0], [r.sum() - 2.0e-6, 0.0, 0.0]])
    assert health.max_overlap_ratio(x, r) == pytest.approx(0.02, rel=1e-9)
    # a third grain far away changes nothing; apart, the ratio is 0
    assert health.max_overlap_ratio(np.vstack([x, [[1.0, 1.0, 1.0]]]), np.append(r, 1e-4)) == pytest.approx(0.02, rel=1e-9)
    assert health.max_overlap_ratio(x + [[0, 0, 0], [1e-5, 0, 0]], r) == 0.0


def test_overlap_ratio_across_a_periodic_face_uses_the_minimum_image():
    """The same pair split across the x faces of a periodic cell: the same ratio; without
    periodicity the grains are a cell apart and do not touch."""
    r = np.array([1.0e-4, 3.0e-4])
    edge = 2.0e-3
    bounds = np.array([[0.0, edge]] * 3)
    gap = r.sum() - 2.0e-6
    x = np.array([[0.5e-4, 1e-3, 1e-3], [0.5e-4 - gap + edge, 1e-3, 1e-3]])
    assert health.max_overlap_ratio(x, r, bounds, (True, True, True)) == pytest.approx(0.02, rel=1e-9)
    assert health.max_overlap_ratio(x, r, bounds, (False, False, False)) == 0.0
    # a position a rounding step outside the cell (between re-neighbourings) is wrapped
    x[0, 0] = -1e-12
    x[1, 0] = -1e-12 - gap + edge
    assert health.max_overlap_ratio(x, r, bounds, (True, True, True)) == pytest.approx(0.02, rel=1e-6)


@pytest.mark.parametrize("periodic", [True, False])
def test_overlap_search_by_radius_octaves_matches_all_pairs(eglin, periodic):
    """400 Eglin-sized grains dropped at random (many overlaps, radii over several octaves):
    the octave search finds the same deepest overlap as the check of all N^2 pairs."""
    rng = np.random.default_rng(4)
    r = 0.5 * eglin.diameter.sample(rng, 400)
    edge = float(np.cbrt(4.0 / 3.0 * math.pi * np.sum(r ** 3) / 0.5))
    x = rng.uniform(0.0, edge, (400, 3))
    d = x[:, None, :] - x[None, :, :]
    if periodic:
        d -= edge * np.round(d / edge)
    dist = np.linalg.norm(d, axis=2) + np.eye(400) * 1e9
    brute = np.max((r[:, None] + r[None, :] - dist) / np.minimum(r[:, None], r[None, :]))
    assert r.max() / r.min() > 4.0  # the case spans several octaves
    found = health.max_overlap_ratio(x, r, np.array([[0.0, edge]] * 3), (periodic,) * 3)
    assert found == pytest.approx(brute, rel=1e-12)


def test_strain_rate_of_the_cell_is_objective():
    """F = diag(exp(rate t)) over t gives the rate; a rigid rotation on top changes nothing;
    an isochoric stretch reports its largest principal rate."""
    rate, t = 3.0, 1.0e-3
    f0 = np.eye(3)
    f1 = np.diag(np.exp([-rate * t, 0.5 * rate * t, 0.2 * rate * t]))
    assert health.cell_strain_rate(f0, f1, t) == pytest.approx(rate, rel=1e-12)
    c, s = math.cos(0.3), math.sin(0.3)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert health.cell_strain_rate(f0, rotation @ f1, t) == pytest.approx(rate, rel=1e-10)
    # cell lengths work the same way (diagonal cells)
    assert health.cell_strain_rate(np.diag([1.0, 2.0, 3.0]), np.diag([1.0, 2.0, 3.0]) @ f1, t) == pytest.approx(rate)


def test_inertial_number_and_kinetic_energy_ratio_closed_forms():
    assert health.inertial_number(2.0, 1.0e-3, 4.0e6, 2500.0) == pytest.approx(2.0 * 1.0e-3 * math.sqrt(2500.0 / 4.0e6))
    # the reference stress takes over while the packing carries less
    assert health.kinetic_energy_ratio(1.0, 1.0e5, 1.0e6, 2.0) == pytest.approx(5.0e-7)
    assert health.kinetic_energy_ratio(1.0, 4.0e6, 1.0e6, 2.0) == pytest.approx(1.25e-7)


def test_time_step_ratio_follows_the_grain_with_the_smallest_rayleigh_time():
    """Three grains; the small light one sets T_R.  Mass scaling (density x 16 on it) moves
    the critical grain to the next one, and a soft type modulus lengthens its T_R."""
    r = np.array([1.0e-4, 2.0e-4, 4.0e-4])
    mass = DENSITY * 4.0 / 3.0 * math.pi * r ** 3
    e = np.full(3, YOUNGS)
    t_small = rayleigh_time_step(1.0e-4, DENSITY, YOUNGS, NU, 1.0)
    assert health.time_step_ratio(0.3 * t_small, r, mass, e, NU) == pytest.approx(0.3, rel=1e-12)
    scaled = mass * np.array([16.0, 1.0, 1.0])  # R sqrt(rho): 4e-4 sqrt(rho) > 2e-4 sqrt(rho)
    t_mid = rayleigh_time_step(2.0e-4, DENSITY, YOUNGS, NU, 1.0)
    assert health.time_step_ratio(0.3 * t_mid, r, scaled, e, NU) == pytest.approx(0.3, rel=1e-12)
    soft = np.array([YOUNGS / 100.0, YOUNGS, YOUNGS])  # T_R x 10 on the small grain
    assert health.time_step_ratio(0.3 * t_mid, r, mass, soft, NU) == pytest.approx(0.3, rel=1e-12)


def test_limits_come_from_the_schema_defaults():
    limits = health.health_limits({})
    from dem.config import _schema
    block = _schema("scene")["properties"]["health"]["properties"]
    assert set(limits) == set(block)
    assert all(limits[k] == block[k]["default"] for k in block)
    assert health.health_limits({"health": {"max_overlap_ratio": 0.1}})["max_overlap_ratio"] == 0.1


def test_every_scene_file_states_its_health_limits(root):
    """Each scene carries the health block in full (the limits are read, not guessed)."""
    from dem.config import _schema, read_yaml
    fields = set(_schema("scene")["properties"]["health"]["properties"])
    for path in sorted((root / "inputs/scenes").glob("*.yaml")):
        assert set(read_yaml(path).get("health", {})) == fields, path.name


def test_confinement_checkpoint_does_not_depend_on_the_health_limits():
    """Raising a health limit after a failure resumes from the checkpoint (same fingerprint);
    a changed numerics field does not."""
    from dem.confine import fingerprint
    grains = {"diameter": np.ones(3)}
    scene = {"name": "s", "numerics": {"dt_safety": 0.2}, "health": {"max_overlap_ratio": 0.5}}
    raised = {**scene, "health": {"max_overlap_ratio": 0.9}}
    other = {**scene, "numerics": {"dt_safety": 0.1}}
    bins = {"youngs_modulus": 1, "friction": 1}
    assert fingerprint(grains, scene, 1e6, bins, 1) == fingerprint(grains, raised, 1e6, bins, 1)
    assert fingerprint(grains, scene, 1e6, bins, 1) != fingerprint(grains, other, 1e6, bins, 1)


# -- on a LAMMPS model ---------------------------------------------------------------------

def _two_grains(tmp_path, gap=1.0e-5, velocity=0.0):
    """Two equal grains (R = 2e-4 m) on the x axis, surface gap ``gap``, the second moving at
    ``velocity`` along y; micro-boundary box (no walls), dt = 0.2 of their Rayleigh time."""
    radius = 2.0e-4
    types = AtomTypes(np.array([YOUNGS]), np.array([0.35]), NU, 0.5)
    pos = np.array([[0.01, 0.02, 0.02], [0.01 + 2 * radius + gap, 0.02, 0.02]])
    bounds = np.array([[0.0, 0.04]] * 3)
    data = tmp_path / "two.data"
    write_data_file(data, pos, np.full(2, radius), np.array([1, 1]), DENSITY, bounds, 1)
    engine = Engine(None)
    dt = rayleigh_time_step(radius, DENSITY, YOUNGS, NU, 0.2)
    engine.run_commands(setup_commands(for_scene({"boundary": "kubc"}), bounds, str(data), types, ("friction",), {"damping": 0.0}, dt, 1e-4))
    engine.run_commands(["group moving id 2", f"velocity moving set 0 {velocity:.10g} 0"])
    engine.run(0)
    return engine, types, radius


def test_monitor_measures_kinetic_energy_and_time_step_of_a_known_model(tmp_path):
    """KE of one grain at 0.1 m/s over p V; dt / T_R = 0.2 as set; the summary keeps them."""
    engine, types, radius = _two_grains(tmp_path, velocity=0.1)
    with engine:
        monitor = health.RunHealth(engine, {"name": "two"}, "two grains", DENSITY, 2 * radius, types,
                                   last_good_path=tmp_path / "good.h5")
        values = monitor.check(0, 1.0e6, 1.0e6, 1.0e-9)
    mass = DENSITY * 4.0 / 3.0 * math.pi * radius ** 3
    assert values["kinetic_energy_ratio"] == pytest.approx(0.5 * mass * 0.01 / (1.0e6 * 1.0e-9), rel=1e-9)
    assert values["time_step_ratio"] == pytest.approx(0.2, rel=1e-9)
    assert values["overlap_ratio"] == 0.0 and values["lost_atoms"] == 0
    assert math.isnan(values["inertial_number"])  # one check: no interval yet
    s = monitor.summary()
    assert s["health_checks"] == 1 and s["health_max_time_step_ratio"] == pytest.approx(0.2, rel=1e-9)


def test_a_lost_grain_stops_the_run_and_keeps_the_last_good_state(tmp_path):
    """Deleting a grain behind the monitor's back: the next check fails on max_lost_atoms,
    and the state written is the last good one (both grains, step 0)."""
    engine, types, radius = _two_grains(tmp_path)
    path = tmp_path / "run.last_good.h5"
    with engine:
        monitor = health.RunHealth(engine, {"name": "two", "health": {"check_every": 10}}, "two grains",
                                   DENSITY, 2 * radius, types, last_good_path=path)
        monitor.check(0, 1.0e6, 1.0e6, 1.0e-9)
        assert monitor.check(5, 1.0e6, 1.0e6, 1.0e-9) is None  # not due
        engine.run_commands(["group gone id 1", "delete_atoms group gone compress no"])
        engine.run(10)
        with pytest.raises(health.HealthError) as err:
            monitor.check(10, 1.0e6, 1.0e6, 1.0e-9)
    assert err.value.field == "health.max_lost_atoms" and err.value.value == 1
    assert "health.max_lost_atoms" in str(err.value) and str(path) in str(err.value)
    arrays, attrs = read_state(path)
    assert len(arrays["id"]) == 2 and int(attrs["step"]) == 0 and int(attrs["failed_step"]) == 10


def test_lammps_lost_atom_stop_becomes_a_health_error(tmp_path):
    """A grain shot out of a fixed box: LAMMPS stops with 'Lost atoms' (thermo_modify lost
    error); the guard turns it into the health error on max_lost_atoms, state kept."""
    engine = Engine(None)
    path = tmp_path / "lost.h5"
    with engine:
        engine.run_commands([
            "units si", "atom_style sphere 1", "boundary f f f", "atom_modify map array", "comm_modify vel yes",
            "region cell block 0 0.01 0 0.01 0 0.01", "create_box 1 cell",
            "create_atoms 1 single 0.005 0.005 0.005", "create_atoms 1 single 0.002 0.002 0.002",
            "set type 1 diameter 1e-3", "set type 1 density 2720",
            "pair_style granular", "pair_coeff * * hertz/material 1e9 0.5 0.17 tangential linear_nohistory 0 0",
            "fix integrate all nve/sphere", "compute kinetic all ke", "timestep 1e-6",
            "thermo 10", "thermo_modify lost error", "group shot id 1", "velocity shot set 1000 0 0"])
        monitor = health.RunHealth(engine, {"name": "box"}, "fixed box", 2720.0, 1e-3, None, last_good_path=path)
        with pytest.raises(health.HealthError) as err, monitor.guard():
            engine.run(1000)
    assert err.value.field == "health.max_lost_atoms" and err.value.value == 1
    arrays, _ = read_state(path)
    assert len(arrays["id"]) == 2
