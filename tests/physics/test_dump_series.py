"""The dump series of a run (scene field ``output.dump_every``, dem.dump_series): files read back
by LAMMPS' own ``read_dump`` and by the series' parser hold the run's state at their step, the
per-grain stress and the contact rows sum to the contact virial, the micro-boundary surface
series holds the boundary's surface, and nothing is written by default."""
import copy

import numpy as np
import pytest

from conftest import fcc_block_data, scene_copy
from dem.boundary import Periodic
from dem.config import ConfigError, validate
from dem.contact import contact_model, effective_radius
from dem.dump_series import (CONTACT_COLUMNS, GRAIN_COLUMNS, dump_commands, install_dump_series, read_dump_frame,
                             series_dir)
from dem.engine import AtomTypes, Engine, rayleigh_time_step, setup_commands, write_data_file
from dem.micro_run import MicroRun, isotropic

RADIUS, DENSITY, YOUNGS, POISSON = 0.5e-3, 2650.0, 70e9, 0.17
EVERY, STEPS = 100, 300
STRESS = [f"stress_volume_{c}" for c in ("xx", "yy", "zz", "xy", "xz", "yz")]
VOIGT = ([0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2])  # LAMMPS' order xx yy zz xy xz yz


def _types():
    return AtomTypes(np.array([YOUNGS]), np.array([0.5]), POISSON, 0.5)


def _periodic_lattice(work, cells=3):
    """(data file, bounds) of cells^3 FCC unit cells of grains of radii 0.99 to 1 RADIUS in a
    periodic cell, the lattice 0.5 % tighter than touching grains of RADIUS and jittered by 1 %
    of its spacing: the grains start at rest, most of them overlapping most of their 12
    neighbours (unequal radii: a pair within the largest contact distance need not touch)."""
    a = 4.0 * RADIUS / np.sqrt(2.0) * 0.995
    g = np.stack(np.meshgrid(*[np.arange(2 * cells)] * 3, indexing="ij"), -1).reshape(-1, 3)
    g = g[g.sum(1) % 2 == 0]
    x = g * (a / 2.0) + 0.01 * a * np.random.default_rng(0).standard_normal(g.shape)
    bounds = np.array([[0.0, cells * a]] * 3)
    data = work / "lattice.data"
    radii = RADIUS * np.random.default_rng(1).uniform(0.99, 1.0, len(x))
    write_data_file(data, x, radii, np.ones(len(x), dtype=int), DENSITY, bounds, 1)
    return data, bounds


def _periodic_engine(work, scene, log=None):
    data, bounds = _periodic_lattice(work)
    types = _types()
    dt = rayleigh_time_step(RADIUS, DENSITY, YOUNGS, POISSON, scene["numerics"]["dt_safety"])
    engine = Engine(log)
    engine.run_commands(setup_commands(Periodic(), bounds, str(data), types, scene["effects"], scene["numerics"],
                                       dt, 0.3 * 2.0 * RADIUS, contact=contact_model(scene, types)))
    return engine, types


def _watched_scene(name="periodic_confine", every=EVERY):
    scene = scene_copy(name)
    scene["output"] = {"dump_every": every}
    return scene


@pytest.fixture(scope="module")
def periodic_run(tmp_path_factory):
    """A 108-grain periodic lattice run STEPS steps with a series every EVERY steps; the state,
    contact virial and contact counts at the start (at rest) and at the end."""
    work = tmp_path_factory.mktemp("periodic")
    scene = _watched_scene()
    engine, types = _periodic_engine(work, scene)
    directory = series_dir(work / "r0.h5")
    series = install_dump_series(engine, scene, directory)
    engine.run(0)
    start = {"virial": engine.contact_virial()}
    engine.run(STEPS)
    end = {**engine.state_arrays(), "virial": engine.contact_virial(), "box": engine.box(),
           "contacts": engine.gather_peratom("c_contacts_atom", 1), "dt": float(engine.lmp.extract_global("dt"))}
    engine.close()
    return {"scene": scene, "types": types, "dir": directory, "series": series, "start": start, "end": end,
            "work": work}


def _grains(run, step):
    return read_dump_frame(run["dir"] / f"grains.{step:010d}.dump")


def _contacts(run, step):
    return read_dump_frame(run["dir"] / f"contacts.{step:010d}.dump")


def test_series_has_a_file_per_multiple_of_dump_every(periodic_run):
    assert periodic_run["dir"] == periodic_run["work"] / "r0.dump"
    names = sorted(p.name for p in periodic_run["dir"].iterdir())
    steps = range(0, STEPS + 1, EVERY)
    assert names == sorted([f"grains.{s:010d}.dump" for s in steps] + [f"contacts.{s:010d}.dump" for s in steps])
    header, columns = _grains(periodic_run, STEPS)
    assert tuple(columns) == GRAIN_COLUMNS
    assert header["timestep"] == STEPS
    # the header's time is printed with 10 significant digits
    assert header["time_s"] == pytest.approx(STEPS * periodic_run["end"]["dt"], rel=1e-9)
    assert tuple(_contacts(periodic_run, STEPS)[1]) == CONTACT_COLUMNS


def test_read_dump_restores_the_state_of_its_step(periodic_run):
    """LAMMPS' read_dump of the last file into a fresh instance of the same model gives back the
    run's positions and velocities at that step, the parser its radii: numbers are printed with
    17 significant digits, which read back to the same doubles."""
    end = periodic_run["end"]
    fresh = periodic_run["work"] / "fresh"
    fresh.mkdir()
    engine, _ = _periodic_engine(fresh, periodic_run["scene"])
    path = periodic_run["dir"] / f"grains.{STEPS:010d}.dump"
    engine.command(f"read_dump {path} {STEPS} x y z vx vy vz box yes")
    read = engine.state_arrays()
    engine.close()
    assert np.array_equal(read["id"], end["id"])
    length = end["box"][:, 1] - end["box"][:, 0]
    # read_dump wraps grains that have left the periodic cell since the last re-neighbouring:
    # positions agree up to whole cell lengths, and to a few ulp of the cell length after that
    shift = read["position"] - end["position"]
    shift -= length * np.round(shift / length)
    assert np.abs(shift).max() <= 4 * np.spacing(length.max())
    assert np.array_equal(read["velocity"], end["velocity"])
    _, columns = _grains(periodic_run, STEPS)
    assert np.array_equal(columns["id"], end["id"])
    assert np.array_equal(columns["radius"], end["radius"])
    assert np.array_equal(np.column_stack([columns[a] for a in "xyz"]), end["position"])


def test_per_grain_stress_sums_to_the_contact_virial(periodic_run):
    """stress/atom (pair part) is the grain's share of sum f (x) l: summed over the grains it is
    the contact virial (J, tension positive, both), to the rounding of a sum of 108 terms of 17
    printed digits."""
    virial = periodic_run["end"]["virial"]
    _, columns = _grains(periodic_run, STEPS)
    total = np.array([columns[c].sum() for c in STRESS])
    assert virial[:3].max() < 0  # the lattice is compressed
    np.testing.assert_allclose(total, virial, rtol=0, atol=1e-12 * np.abs(virial).max())


def test_contact_rows_are_the_contacts_of_the_step(periodic_run):
    """One row per contact (the contact count per grain summed, over two); the branch vector is
    the minimum image of x_id1 - x_id2 from the grain file of the same step; the normal force
    lies along the branch and pushes id1 away from id2, the tangential force is normal to it."""
    end = periodic_run["end"]
    _, grains = _grains(periodic_run, STEPS)
    _, rows = _contacts(periodic_run, STEPS)
    n_contacts = len(rows["id1"])
    assert n_contacts > 3 * len(grains["id"])  # a dense lattice: more than 6 contacts per grain
    assert 2 * n_contacts == int(round(end["contacts"].sum()))
    x = np.column_stack([grains[a] for a in "xyz"])
    assert np.array_equal(grains["id"], np.arange(1, len(x) + 1))  # row k of the file is id k + 1
    i, j = rows["id1"] - 1, rows["id2"] - 1
    branch = np.column_stack([rows[f"branch_{a}"] for a in "xyz"])
    length = end["box"][:, 1] - end["box"][:, 0]
    d = x[i] - x[j]
    d -= length * np.round(d / length)
    np.testing.assert_allclose(branch, d, rtol=0, atol=4 * np.spacing(length.max()))
    fn = np.column_stack([rows[f"fn_{a}"] for a in "xyz"])
    ft = np.column_stack([rows[f"ft_{a}"] for a in "xyz"])
    unit = branch / np.linalg.norm(branch, axis=1)[:, None]
    along = np.einsum("ci,ci->c", fn, unit)
    assert along.min() > 0
    # the normal force lies along the branch to the rounding of 17-digit components
    np.testing.assert_allclose(np.linalg.norm(fn, axis=1), along, rtol=1e-12)
    # single() takes the stored tangential spring without projecting it on the contact plane of
    # the step's end again: ft keeps a normal part of |ft| times the turn of the normal within
    # one step, below |v| dt / |l| ~ 0.1 m/s x 1e-7 s / 1e-3 m = 1e-5 rad here
    normal_part = np.abs(np.einsum("ci,ci->c", ft, unit))
    assert (normal_part <= 1e-5 * np.linalg.norm(ft, axis=1) + 1e-12 * np.abs(fn).max()).all()
    assert np.abs(ft).max() > 0  # the run slid some contacts


def test_contact_rows_at_rest_are_the_elastic_law_and_sum_to_the_contact_virial(periodic_run):
    """From rest (the first file, written before the first step) no damping acts, so the rows hold
    the whole contact force: the normal force is the Hertz law at the overlap r1 + r2 - |branch|,
    and -sum branch (x) (fn + ft) is the contact virial (J, tension positive: the force on id1
    acts at a lever from its centre toward id2, against the branch)."""
    _, grains = _grains(periodic_run, 0)
    _, rows = _contacts(periodic_run, 0)
    i, j = rows["id1"] - 1, rows["id2"] - 1
    branch = np.column_stack([rows[f"branch_{a}"] for a in "xyz"])
    fn = np.column_stack([rows[f"fn_{a}"] for a in "xyz"])
    overlap = grains["radius"][i] + grains["radius"][j] - np.linalg.norm(branch, axis=1)
    assert overlap.min() > 0
    hertz = contact_model(periodic_run["scene"], periodic_run["types"]).normal_force(
        overlap, 0, 0, effective_radius(grains["radius"][i], grains["radius"][j]))
    # the overlap is a difference of 17-digit numbers of size 2R, delta / R ~ 1e-2: 1e-14 relative
    np.testing.assert_allclose(np.linalg.norm(fn, axis=1), hertz, rtol=1e-9)
    force = np.column_stack([rows[f"fn_{a}"] + rows[f"ft_{a}"] for a in "xyz"])
    virial = periodic_run["start"]["virial"]
    w = np.einsum("ci,cj->ij", branch, force)
    np.testing.assert_allclose(-w[VOIGT], virial, rtol=0, atol=1e-12 * np.abs(virial).max())


def test_the_grain_dump_does_not_change_the_run(tmp_path, periodic_run):
    """The lattice run with the grain dump (per-grain stress included) and without the contact
    dump ends in the state of the watched run's start without any series, bit for bit.  (The
    contact dump does change it, at the level of pair granular's single(), which compute
    pair/local calls: 5e-11 m on 0.5 mm grains after these 300 steps; see dem.dump_series.)"""
    def end_state(commands):
        work = tmp_path / f"run{len(commands)}"
        work.mkdir()
        engine, _ = _periodic_engine(work, scene_copy("periodic_confine"))
        engine.run_commands(commands)
        engine.run(0)
        engine.run(STEPS)
        state = engine.state_arrays()
        engine.close()
        return state

    (tmp_path / "series").mkdir()
    grain_part = [c for c in dump_commands(EVERY, tmp_path / "series") if "contact" not in c]
    assert any(c.startswith("dump grain_series") for c in grain_part)
    plain, watched = end_state([]), end_state(grain_part)
    assert np.array_equal(watched["position"], plain["position"])
    assert np.array_equal(watched["velocity"], plain["velocity"])
    assert (tmp_path / "series" / f"grains.{STEPS:010d}.dump").is_file()


def _fcc_block(work, scene, cells=2):
    """cells^3 FCC unit cells of touching grains under SUBC at 1 MPa (dem.micro_run.MicroRun)."""
    data, bounds = fcc_block_data(work, RADIUS, DENSITY, cells)
    scene["effects"] = ["friction", "cundall_damping"]
    scene["numerics"]["check_interval"] = EVERY // 2
    dt = rayleigh_time_step(RADIUS, DENSITY, YOUNGS, POISSON, scene["numerics"]["dt_safety"])
    return MicroRun.from_data_file(data, bounds, _types(), scene, DENSITY, 1.0e6, dt, stress=isotropic(1.0e6),
                                   progress=lambda s: None, dump_dir=series_dir(work / "r0.h5"))


def _read_vtk(path):
    """(timestep, points (P,3), triangles (T,3), grain_id (T,)) of a legacy VTK surface file."""
    lines = path.read_text().splitlines()
    k = lines.index("TIMESTEP 1 1 int")
    timestep = int(lines[k + 1])
    k = next(i for i, s in enumerate(lines) if s.startswith("POINTS"))
    n_points = int(lines[k].split()[1])
    points = np.loadtxt(lines[k + 1:k + 1 + n_points], ndmin=2)
    k = next(i for i, s in enumerate(lines) if s.startswith("POLYGONS"))
    n_cells = int(lines[k].split()[1])
    cells = np.loadtxt(lines[k + 1:k + 1 + n_cells], dtype=int, ndmin=2)
    assert (cells[:, 0] == 3).all()
    k = lines.index("SCALARS grain_id int 1")
    owner = np.array(lines[k + 2:k + 2 + n_cells], dtype=int)
    return timestep, points, cells[:, 1:], owner


def test_subc_run_writes_a_surface_series_of_its_boundary(tmp_path):
    """A SUBC run writes grain and contact files and, at the first chunk at or after every multiple
    of dump_every, the boundary surface named and stamped with its step; the file written for
    the boundary in force holds its points, triangles and owners exactly."""
    scene = _watched_scene("subc_probe")
    with _fcc_block(tmp_path, scene) as run:
        directory = tmp_path / "r0.dump"
        run.advance(STEPS)
        caps = run.coupling.caps
        last = run.dumps.surface(caps)  # the step STEPS is a multiple not yet written
        assert run.dumps.surface(caps) is None  # one file per multiple
    assert last == directory / f"surface.{STEPS:010d}.vtk"
    steps = range(0, STEPS + 1, EVERY)
    for s in steps:
        assert (directory / f"grains.{s:010d}.dump").is_file()
        assert (directory / f"contacts.{s:010d}.dump").is_file()
    surfaces = sorted(directory.glob("surface.*.vtk"))
    assert [p.name for p in surfaces] == [f"surface.{s:010d}.vtk" for s in steps]
    for path in surfaces:
        timestep, points, triangles, owner = _read_vtk(path)
        assert path.name == f"surface.{timestep:010d}.vtk"
        assert triangles.max() < len(points) and len(triangles) > 0
        assert owner.min() >= 0
    verts, faces, owners = caps.triangles
    timestep, points, triangles, owner = _read_vtk(last)
    assert timestep == STEPS
    assert len(points) == len(verts) and len(triangles) == len(faces)
    assert np.array_equal(points, verts) and np.array_equal(triangles, faces) and np.array_equal(owner, owners)
    # every boundary grain owns triangles of the surface, and only those
    assert set(owner) == set(np.asarray(caps.ids).tolist())


def test_no_series_with_the_default_scene(tmp_path):
    """The scenes leave output.dump_every at its default, 0: a run given a series folder writes
    nothing there."""
    scene = scene_copy("subc_probe")
    assert scene["output"] == {"dump_every": 0}
    with _fcc_block(tmp_path, scene) as run:
        run.advance(EVERY)
    assert not (tmp_path / "r0.dump").exists()
    assert not list(tmp_path.rglob("*.dump")) and not list(tmp_path.rglob("*.vtk"))


def test_a_later_run_removes_the_files_of_an_earlier_one_from_its_start_on(tmp_path):
    """Files of a step at or after the run's start are from an earlier run of the same output."""
    directory = tmp_path / "r0.dump"
    directory.mkdir()
    for name in ("grains.0000000000.dump", "contacts.0000000500.dump", "surface.0000000100.vtk", "notes.txt"):
        (directory / name).write_text("old\n")
    engine, _ = _periodic_engine(tmp_path, _watched_scene())
    install_dump_series(engine, _watched_scene(), directory)
    engine.close()
    assert sorted(p.name for p in directory.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("output, message", [({"dump_evry": 10}, "unknown key 'output.dump_evry'"),
                                             ({"dump_every": -1}, "field 'output.dump_every'"),
                                             ({"dump_every": 2.5}, "field 'output.dump_every'")])
def test_a_bad_output_block_is_refused_naming_the_field(output, message):
    scene = copy.deepcopy(scene_copy("periodic_confine"))
    scene["output"] = output
    with pytest.raises(ConfigError, match=message):
        validate(scene, "scene", "inputs/scenes/periodic_confine.yaml")


@pytest.mark.parametrize("scene_name, checkpoint_seconds", [("box_confine", 0.0), ("periodic_confine", 0.0),
                                                            ("periodic_confine", 1.0e-9)])
def test_confinement_writes_the_series_and_again_after_each_checkpoint(tmp_path, eglin, scene_name,
                                                                      checkpoint_seconds):
    """A confinement stopped after 1000 steps (equilibrium.max_steps) has written the series at
    its start and every 400 steps; one that continues from a checkpoint at every check (a new
    LAMMPS instance each time) installs the series again and writes one more file at each
    continuation, of its check steps."""
    from dem.confine import confine
    from dem.material import sample_grains

    scene = _watched_scene(scene_name, every=400)
    scene["equilibrium"]["max_steps"] = 1000
    scene["numerics"]["checkpoint_seconds"] = checkpoint_seconds
    interval = scene["numerics"]["check_interval"]
    grains = sample_grains(eglin, np.random.default_rng(3), 60)
    directory = series_dir(tmp_path / "r0.h5")
    with pytest.raises(RuntimeError, match="did not reach equilibrium in 1000 steps"):
        confine(grains, eglin, scene, 1.0e6, {"youngs_modulus": 2, "friction": 2}, seed=1, workdir=tmp_path / "w",
                progress=lambda m: None, dump_dir=directory)
    steps = sorted(int(p.name.split(".")[1]) for p in directory.glob("grains.*.dump"))
    contact_steps = sorted(int(p.name.split(".")[1]) for p in directory.glob("contacts.*.dump"))
    assert steps == contact_steps
    if checkpoint_seconds == 0:
        assert steps == [0, 400, 800]
    else:
        assert {0, 400, 800} < set(steps) and all(s % interval == 0 for s in steps)
    header, columns = read_dump_frame(directory / "grains.0000000800.dump")
    assert header["timestep"] == 800 and len(columns["id"]) == 60
    assert np.all(columns["radius"] > 0)
