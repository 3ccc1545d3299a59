"""The shared run loop (dem.run.Run) on a small periodic FCC cell of overlapping equal spheres:
restart round trip, re-initialisation after the unbalanced-force measurement, the equilibrium
loop and its stop, reopening, checkpoints."""
import numpy as np
import pytest

from dem.boundary import Periodic
from dem.config import load_config
from dem.contact import contact_model
from dem.engine import AtomTypes, check_restart_read, rayleigh_time_step, setup_commands, write_data_file
from dem.run import Checkpoint, Run

RADIUS, DENSITY, YOUNGS, POISSON = 0.5e-3, 2650.0, 70e9, 0.17
CELLS = 2          # FCC unit cells per edge: 32 grains
OVERLAP = 2.0e-3   # relative shortening of the lattice: every nearest pair overlaps by 4e-3 R


def _scene(root):
    scene = load_config(root / "inputs/scenes/periodic_probe.yaml", "scene")
    scene["effects"] = ["cundall_damping"]
    return scene


def _cell(tmp_path, root, jitter=0.0, log=None):
    """A started Run on the FCC cell; jitter: random displacement of each grain (m, rms per axis)."""
    a = 4.0 * RADIUS / np.sqrt(2.0) * (1.0 - OVERLAP)
    g = np.stack(np.meshgrid(*[np.arange(2 * CELLS)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = g[g.sum(1) % 2 == 0] * (a / 2.0) + a / 4.0
    x = x + np.random.default_rng(1).normal(0.0, jitter, x.shape)
    bounds = np.array([[0.0, CELLS * a]] * 3)
    data = tmp_path / "fcc.data"
    write_data_file(data, x, np.full(len(x), RADIUS), np.ones(len(x), dtype=int), DENSITY, bounds, 1)
    types = AtomTypes(np.array([YOUNGS]), np.array([0.0]), POISSON, 0.5)
    scene = _scene(root)
    n = scene["numerics"]
    dt = rayleigh_time_step(RADIUS, DENSITY, YOUNGS, POISSON, n["dt_safety"])
    run = Run(scene, log)
    run.start(setup_commands(Periodic(), bounds, str(data), types, scene["effects"], n, dt,
                             n["neighbor_skin"] * 2 * RADIUS, contact=contact_model(scene, types)))
    run.watch("test cell", DENSITY, 2 * RADIUS, types, last_good_path=tmp_path / "last_good.h5")
    return run, types


def test_restart_reads_back_the_contact_forces_it_was_written_with(tmp_path, root):
    run, types = _cell(tmp_path, root, jitter=1e-3 * RADIUS)  # a moving state: forces change every step
    with run:
        run.advance(20)
        assert run.step == 20
        # the last force evaluation must be a 'run 0', as a read-back's is: the damping part of
        # the contact forces of a moving state depends on when in the step the velocities are taken
        run.unbalanced_ratio()
        written = run.write_restart(tmp_path / "cell.restart")
    # compressed lattice: the contacts carry load (the virial is tension positive, dem.measure)
    assert np.all(written[:3] < 0)
    skin = _scene(root)["numerics"]["neighbor_skin"] * 2 * RADIUS
    with Run(_scene(root)) as again:
        again.start_from_restart(tmp_path / "cell.restart", contact_model(_scene(root), types), skin)
        again.set_ghost_cutoff(RADIUS, skin)
        again.engine.run(0)
        # summation order only (dem.engine.RESTART_VIRIAL_RTOL): raises on a lost contact
        check_restart_read(again.engine.contact_virial(), written, tmp_path / "cell.restart", "this test")
        assert again.step == 0 and again.rank == 0 and again.size == 1


def test_the_run_after_an_unbalanced_force_measurement_reinitialises(tmp_path, root):
    run, _ = _cell(tmp_path, root)
    with run:
        run.advance(10)
        run.advance(10)
        assert run.engine.commands[-1] == "run 10 post no pre no"  # nothing changed: no setup
        ratio = run.unbalanced_ratio()
        # the measurement removed and restored the damping fix: LAMMPS must set up again
        assert run.engine.commands[-1].startswith("fix cundall")
        run.advance(10)
        assert run.engine.commands[-1] == "run 10 post no"
        assert run.step == 30
        # a perfect lattice is in equilibrium up to round-off of its contact forces
        assert ratio < 1e-9


def test_equilibrate_holds_to_the_tolerance_and_stops_loudly_at_max_steps(tmp_path, root):
    run, _ = _cell(tmp_path, root, jitter=1e-3 * RADIUS)
    with run:
        checks = []
        first = run.unbalanced_ratio()
        tolerance = 0.1 * first
        ratio, value = run.equilibrate(lambda r: checks.append(r) or len(checks), tolerance=tolerance)
        assert ratio < tolerance and value == len(checks) and checks[-1] == ratio
        assert run.step == 10 * run.numerics.check_interval * (len(checks) - 1)
        name = run.scene.name
        with pytest.raises(RuntimeError, match=rf"test hold: no equilibrium after 1 steps.*raise it in scene '{name}'"):
            run.equilibrate(lambda r: None, tolerance=-1.0, max_steps=1, what="test hold", hint="raise it")


def test_reopen_continues_the_command_record_and_moves_the_health(tmp_path, root):
    run, _ = _cell(tmp_path, root, log=tmp_path / "cell.log")
    with run:
        run.advance(5)
        path = tmp_path / "cell.restart"
        run.write_restart(path)
        before, engine = list(run.engine.commands), run.engine
        run.reopen()
        assert run.engine is not engine and run.health.engine is run.engine
        assert run.engine.commands[:len(before)] == before and run.needs_setup


def test_checkpoint_round_trip_and_other_inputs_ignored(tmp_path, root):
    run, _ = _cell(tmp_path, root)
    with run:
        run.advance(10)
        work = tmp_path / "work"
        work.mkdir()
        run.save_checkpoint(Checkpoint(work, "key"), {"step": run.step, "x": 0.1})
        run.advance(10)
        run.save_checkpoint(Checkpoint(work, "key"), {"step": run.step, "x": 0.2})
    assert [p.name for p in work.glob("*.restart")] == ["checkpoint.20.restart"]  # the older one removed
    saved = Checkpoint(work, "key").load()
    assert saved["step"] == 20 and saved["x"] == 0.2
    assert Checkpoint(work, "other inputs").load() is None
