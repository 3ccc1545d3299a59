"""Crushing runs (dem.fragmentation through dem.paths): mass books, atom ids, strengths at
equilibrium, time step, and the contact-list layout the criterion relies on.  Small cells."""
import copy
import math

import numpy as np
import pytest

from dem.boundary import Periodic
from dem.confine import confine
from dem.crushing import brazilian_tensile_stress, grain_stress
from dem.engine import AtomTypes, Engine, rayleigh_time_step, setup_commands, write_data_file
from dem.material import sample_grains
from dem.paths import PeriodicPath

BINS = {"youngs_modulus": 2, "friction": 2}


def _scene(root, name):
    from dem.config import load_config
    return copy.deepcopy(load_config(root / f"inputs/scenes/{name}.yaml", "scene"))


def _confined(tmp_path_factory, eglin, scene, n, sigma_c, seed):
    work = tmp_path_factory.mktemp(f"confined{n}_{int(sigma_c)}")
    grains = sample_grains(eglin, np.random.default_rng(seed), n)
    restart = work / "confined.restart"
    result = confine(grains, eglin, scene, sigma_c, BINS, seed=seed, workdir=work / "w",
                     restart_path=str(restart), progress=lambda m: None)
    return restart, result.arrays


def test_pair_local_layout_on_two_grains(tmp_path):
    """compute pair/local on granular pairs: fx fy fz + p1..p3 is the force on patom1 and
    p10..p12 is x_patom1 - x_patom2 (so dem.crushing's branch x_j - x_i is its negative).

    Two grains in contact across the periodic boundary, one of them sliding so that there is a
    tangential force; compared with LAMMPS' own per-atom forces and positions (1e-9 relative:
    the same doubles summed in another order)."""
    types = AtomTypes(np.array([70.0e9]), np.array([0.5]), 0.17, 0.5)
    bounds = np.array([[0.0, 1.0e-3]] * 3)
    pos = np.array([[0.95e-3, 0.5e-3, 0.5e-3], [0.95e-3 + 0.185e-3 - 1.0e-3, 0.55e-3, 0.46e-3]])
    write_data_file(tmp_path / "two.data", pos, np.array([1.0e-4, 1.0e-4]), np.array([1, 1]), 2700.0,
                    bounds, 1)
    engine = Engine()
    try:
        engine.run_commands(setup_commands(Periodic(), bounds, str(tmp_path / "two.data"), types, ["friction"],
                                           {}, 1.0e-9, 2.0e-5))
        engine.run_commands(["set atom 1 vx 0.0 vy 0.3 vz 0.1",
                             "compute pl all pair/local fx fy fz p1 p2 p3 p10 p11 p12 cutoff radius",
                             "compute pp all property/local patom1 patom2 cutoff radius"])
        engine.run(20)
        engine.run(0)
        local = np.array(np.atleast_2d(engine.lmp.numpy.extract_compute("pl", 2, 2)))
        tags = np.array(np.atleast_2d(engine.lmp.numpy.extract_compute("pp", 2, 2))).astype(int)
        x, f = engine.gather("x", 3), engine.gather("f", 3)
        box = engine.box()
    finally:
        engine.close()
    assert local.shape == (1, 9)  # one contact, listed once
    a, b = tags[0] - 1
    tangential = local[0, 3:6]
    assert np.linalg.norm(tangential) > 1e-3 * np.linalg.norm(local[0, 0:3])  # sliding: friction acts
    np.testing.assert_allclose(local[0, 0:3] + tangential, f[a], rtol=1e-9, atol=1e-12 * np.abs(f).max())
    length = box[:, 1] - box[:, 0]
    d = x[a] - x[b]
    d -= length * np.round(d / length)  # minimum image
    np.testing.assert_allclose(local[0, 6:9], d, rtol=1e-9, atol=1e-15)
    # normal part along the line of centres
    normal = local[0, 0:3]
    assert abs(np.dot(normal, d)) == pytest.approx(np.linalg.norm(normal) * np.linalg.norm(d), rel=1e-9)


@pytest.fixture(scope="module")
def crush_run(root, tmp_path_factory, eglin, periodic_scene):
    """300 grains confined to 5 MPa, then isotropic with crushing to 20 and 40 MPa.

    Every replacement is watched from outside the module: LAMMPS' own atom arrays before and
    after, with the book mass recomputed from LAMMPS masses and radii by the mass-scaling rule.
    """
    restart, state = _confined(tmp_path_factory, eglin, periodic_scene, 300, 5.0e6, seed=21)
    scene = _scene(root, "isotropic_crushing")
    scene["crushing"]["check_interval"] = 400
    q = scene["numerics"]["mass_scaling_quantile"]
    initial_mass = eglin.density * 4.0 / 3.0 * math.pi * float(np.sum(state["radius"] ** 3))
    watch = []
    path = PeriodicPath(restart, scene, eglin, state, seed=4, progress=lambda m: None)

    def lammps_view():
        lmp = path.engine.lmp
        nlocal = lmp.extract_global("nlocal")
        ids = lmp.numpy.extract_atom("id")[:nlocal].astype(np.int64).copy()
        r = np.array(lmp.numpy.extract_atom("radius")[:nlocal])
        m = np.array(lmp.numpy.extract_atom("rmass")[:nlocal])
        r_q = np.quantile(r, q)
        book = m / np.maximum(1.0, (r_q / r) ** 2)
        return ids, r, m, book, path.engine.natoms, float(lmp.extract_global("dt"))

    frag = path.crushing
    original = frag.replace

    path.engine.run_commands(["compute tw_dist all pair/local dist cutoff radius",
                              "compute tw_ids all property/local patom1 patom2 cutoff radius"])

    def overlaps():
        """(ids (nc,2), overlap (nc,) m) of the last force evaluation, from LAMMPS' own distances."""
        lmp = path.engine.lmp
        dist = np.array(lmp.numpy.extract_compute("tw_dist", 2, 1)).ravel()
        tags = np.array(np.atleast_2d(lmp.numpy.extract_compute("tw_ids", 2, 2))).astype(np.int64)
        ids, r = lammps_view()[:2]
        radius = np.zeros(ids.max() + 1)
        radius[ids] = r
        return tags, radius[tags[:, 0]] + radius[tags[:, 1]] - dist

    def watched(parent_ids, directions, step=-1):
        before = lammps_view()
        tags, ov = overlaps()
        parent_overlap = ov[np.isin(tags, parent_ids).any(axis=1)]
        dust_before = frag.dust_mass
        original(parent_ids, directions, step)
        after = lammps_view()
        path.engine.command("run 0 post no")  # contacts of the fragments
        tags, ov = overlaps()
        new = np.setdiff1d(after[0], before[0])
        fragment_overlap = ov[np.isin(tags, new).any(axis=1)]
        watch.append({"parents": np.array(parent_ids), "before": before, "after": after,
                      "parent_overlap": parent_overlap, "fragment_overlap": fragment_overlap,
                      "dust_before": dust_before, "dust_after": frag.dust_mass,
                      "dust_parents": np.array([p for p in parent_ids if frag.at_limit[p]], dtype=np.int64)})

    frag.replace = watched
    first = lammps_view()
    try:
        result = path.isotropic([20.0e6, 40.0e6], [])
        ids, r, m, book, natoms, dt = lammps_view()
        tags, force, branch = frag.contacts()
        final_state = path.state_arrays()
        strength = frag.strength[ids]
        youngs_max = float(np.max(state["type_youngs_modulus"]))
    finally:
        path.close()
    return dict(result=result, watch=watch, first=first, final=(ids, r, m, book, natoms, dt),
                contacts=(tags, force, branch), strength=strength, initial_mass=initial_mass,
                n0=len(state["id"]), max_id0=int(np.max(state["id"])), frag=frag, youngs_max=youngs_max,
                scene=scene, final_state=final_state)


def test_grains_break_and_books_close(crush_run):
    """Total (book) mass conserved to 1e-9 relative through every replacement, recomputed from
    LAMMPS' masses and radii, plus the booked dust of grains at the comminution limit (crushing.
    limit_rule 'dust'; scale_density keeps every other parent's mass in the DEM); the count of
    grains is exact (no lost atoms); new ids are fresh.

    1e-9: the mass is a sum of ~1e3 doubles, rounding is ~1e-15 relative; 1e-9 is the issue's
    bound and far above rounding."""
    watch = crush_run["watch"]
    assert len(watch) >= 2, "the run must exercise several replacements"
    seen_max = crush_run["max_id0"]
    m0 = crush_run["initial_mass"]
    for event in watch:
        ids_b, _, _, book_b, natoms_b, _ = event["before"]
        ids_a, r_a, _, book_a, natoms_a, _ = event["after"]
        assert abs(book_a.sum() + event["dust_after"] - m0) / m0 < 1e-9
        assert abs(book_b.sum() + event["dust_before"] - m0) / m0 < 1e-9
        # the dust booked is the book mass of the parents at the limit (a sum of few doubles)
        dust_parents = np.isin(ids_b, event["dust_parents"])
        assert event["dust_after"] - event["dust_before"] == pytest.approx(book_b[dust_parents].sum(),
                                                                          rel=1e-12, abs=1e-12 * m0)
        new = np.setdiff1d(ids_a, ids_b)
        gone = np.setdiff1d(ids_b, ids_a)
        np.testing.assert_array_equal(np.sort(gone), np.sort(event["parents"]))
        assert natoms_a == natoms_b - gone.size + new.size == ids_a.size
        assert np.unique(ids_a).size == ids_a.size
        if new.size == 0:  # only grains at the limit broke: dust, no fragments
            assert event["dust_parents"].size == event["parents"].size
            continue
        assert new.min() > seen_max  # never reused
        seen_max = max(seen_max, int(new.max()))
        # fragments are smaller than their parents and at least d_min
        assert 2.0 * r_a[np.isin(ids_a, new)].min() >= crush_run["scene"]["crushing"]["d_min"] * (1 - 1e-12)
    ids, r, m, book, natoms, dt = crush_run["final"]
    frag = crush_run["frag"]
    assert natoms == crush_run["n0"] - frag.n_broken + frag.n_fragments
    assert abs(book.sum() + frag.dust_mass - m0) / m0 < 1e-9
    assert frag.unresolved_mass == pytest.approx(frag.dust_mass, rel=1e-12, abs=1e-12 * m0)  # scale_density
    hist = crush_run["result"].history
    assert hist["n_grains"].iloc[-1] > crush_run["n0"]
    cmf = hist["crushed_mass_fraction"].to_numpy()
    assert np.all(np.diff(cmf) >= 0) and 0.0 < cmf[-1] < 1.0
    # the id-ordered state (ids have gaps now) holds the same grains and mass
    st = crush_run["final_state"]
    np.testing.assert_array_equal(st["id"], np.sort(ids))
    assert abs(st["book_mass"].sum() + frag.dust_mass - m0) / m0 < 1e-9
    np.testing.assert_allclose(np.sort(st["radius"]), np.sort(r), rtol=0, atol=0)
    # the PSD snapshot at each level carries all the mass
    for snap in crush_run["result"].psd_snapshots:
        assert abs(snap["mass"].sum() + snap["unresolved_mass_kg"] - m0) / m0 < 1e-9


def test_fragments_overlap_no_more_than_their_parents(crush_run):
    """A fragment lies inside its parent, so its overlap with any grain is at most the parent's
    overlap with that grain (triangle inequality), and fragments of one parent only touch.
    Checked on LAMMPS' distances right after every replacement; slack 1e-9 of the parent scale
    for the rounding of the packing's tangencies."""
    for event in crush_run["watch"]:
        scale = 2.0 * float(event["before"][1].max())
        bound = max(float(event["parent_overlap"].max(initial=0.0)), 0.0)
        assert float(event["fragment_overlap"].max(initial=0.0)) <= bound + 1e-9 * scale


def test_bad_crushing_settings():
    from dem.fragmentation import crushing_settings
    with pytest.raises(ValueError, match="d_min"):
        crushing_settings({"name": "x", "crushing": {"check_interval": 10}})
    with pytest.raises(ValueError, match="strength_rule"):
        crushing_settings({"name": "x", "crushing": {"d_min": 1e-4, "strength_rule": "lab"}})
    with pytest.raises(ValueError, match="density_rule"):
        crushing_settings({"name": "x", "crushing": {"d_min": 1e-4, "density_rule": "none"}})


def test_no_grain_above_strength_at_equilibrium(crush_run):
    """At the end of the last stage (equilibrium), the full Love stress of every grain is below its
    strength (no cheap bound: every grain's eigenvalues)."""
    ids, r, *_ = crush_run["final"]
    tags, force, branch = crush_run["contacts"]
    index = np.full(ids.max() + 1, -1)
    index[ids] = np.arange(ids.size)
    stress = grain_stress(index[tags[:, 0]], index[tags[:, 1]], force, branch, r)
    sigma_t = brazilian_tensile_stress(stress)
    strength = crush_run["strength"]
    assert np.all(sigma_t < strength)
    # and the criterion is not vacuous: some grain is loaded to a sizeable part of its strength
    assert np.max(sigma_t / strength) > 0.3


def test_time_step_shrinks_with_fragments(crush_run):
    """The time step falls as fragments move the mass-scaling radius down, and equals the Rayleigh
    step of the grain with the smallest R sqrt(rho) recomputed from LAMMPS' arrays."""
    dt0 = crush_run["first"][5]
    ids, r, m, book, natoms, dt = crush_run["final"]
    assert dt < dt0
    # fragments lowered the mass-scaling radius: the 10 % radius quantile fell
    q = crush_run["scene"]["numerics"]["mass_scaling_quantile"]
    assert np.quantile(r, q) < np.quantile(crush_run["first"][1], q)
    rho = m / (4.0 / 3.0 * math.pi * r ** 3)
    k = np.argmin(r * np.sqrt(rho))
    scene = crush_run["scene"]
    expected = rayleigh_time_step(r[k], rho[k], crush_run["youngs_max"], 0.17, scene["numerics"]["dt_safety"])
    assert dt == pytest.approx(expected, rel=1e-9)


@pytest.fixture(scope="module")
def low_pressure(tmp_path_factory, eglin, periodic_scene):
    return _confined(tmp_path_factory, eglin, periodic_scene, 300, 1.0e6, seed=22)


def test_no_replacement_at_1_mpa(root, eglin, low_pressure):
    """A crushing scene held at 1 MPa breaks nothing (Weibull strengths of these grain sizes are
    tens of MPa), although it checks every grain several times."""
    restart, state = low_pressure
    scene = _scene(root, "isotropic_crushing")
    scene["crushing"]["check_interval"] = 200
    with PeriodicPath(restart, scene, eglin, state, progress=lambda m: None) as path:
        path.isotropic([1.0e6], [])
        path._run(2000)
        path._crush()
        frag = path.crushing
        natoms = path.engine.natoms
    assert frag.n_broken == 0 and natoms == len(state["id"])
    assert frag.last_check >= 2000  # checks happened


@pytest.mark.parametrize("rule", ["scale_density", "keep_density"])
def test_internal_porosity_replacement_conserves_mass(root, eglin, low_pressure, rule):
    """crushing.internal_porosity = 0.2: the largest grains broken by hand; the fragments pack
    the parent's solid sphere R (1 - 0.2)^(1/3) at the solid density rho_s / 0.8, so the mass
    books close to 1e-9 relative (the issue's bound; rounding is ~1e-15), recomputed from
    LAMMPS' masses and radii; the released pore volume 0.2 V_parent moves from the grains'
    solid volume to the pore space, and fragments are pore-free."""
    phi = 0.2
    restart, state = low_pressure
    scene = _scene(root, "isotropic_crushing")
    scene["crushing"]["internal_porosity"] = phi
    scene["crushing"]["density_rule"] = rule
    q = scene["numerics"]["mass_scaling_quantile"]
    m0 = eglin.density * 4.0 / 3.0 * math.pi * float(np.sum(state["radius"] ** 3))
    with PeriodicPath(restart, scene, eglin, state, progress=lambda m: None) as path:
        frag = path.crushing
        lmp = path.engine.lmp

        def view():
            n = lmp.extract_global("nlocal")
            ids = lmp.numpy.extract_atom("id")[:n].astype(np.int64).copy()
            r = np.array(lmp.numpy.extract_atom("radius")[:n])
            x = np.array(lmp.numpy.extract_atom("x")[:n])
            m = np.array(lmp.numpy.extract_atom("rmass")[:n])
            return ids, r, x, m / np.maximum(1.0, (np.quantile(r, q) / r) ** 2)  # book mass

        ids0, r0, x0, book0 = view()
        solid0 = frag.solid_volume()
        assert solid0 == pytest.approx((1 - phi) * 4 / 3 * math.pi * np.sum(r0 ** 3), rel=1e-12)
        parents = ids0[np.argsort(r0)[-3:]]
        frag.replace(parents, np.tile([0.0, 0.0, 1.0], (3, 1)))
        ids1, r1, x1, book1 = view()
        books = frag.books()
    # mass: LAMMPS' book masses plus the unresolved mass are the initial mass
    assert abs(book1.sum() + books["unresolved_mass_kg"] - m0) / m0 < 1e-9
    assert abs(books["mass_closure"]) < 1e-9
    # scale_density: nothing unresolved but rounding; keep_density: the fines' mass
    assert (books["unresolved_mass_kg"] > 1e-9 * m0) == (rule == "keep_density")
    new = ~np.isin(ids1, ids0)
    for event, parent in zip(frag.events, parents):
        assert event["internal_porosity"] == phi
        r_p = float(r0[ids0 == parent][0])
        assert event["released_pore_volume_m3"] == pytest.approx(phi * 4 / 3 * math.pi * r_p ** 3, rel=1e-12)
    # the fragments of all three parents: their sphere volume is (1 - phi) x the kept solid
    # fraction of each parent's packing; density rho_s / (1 - phi) (keep) or that / phi_A (scale)
    kept = sum(e["solid_fraction"] * (1 - phi) * 4 / 3 * math.pi * e["parent_diameter_m"] ** 3 / 8
               for e in frag.events)
    v_new = 4 / 3 * math.pi * np.sum(r1[new] ** 3)
    assert v_new == pytest.approx(kept, rel=1e-12)
    rho = book1[new] / (4 / 3 * math.pi * r1[new] ** 3)
    if rule == "keep_density":
        np.testing.assert_allclose(rho, eglin.density / (1 - phi), rtol=1e-9)
    else:
        assert rho.min() > eglin.density / (1 - phi)
    # pore-free fragments: the solid volume lost is the parents' solid minus the fragments'
    v_parents = 4 / 3 * math.pi * np.sum(r0[np.isin(ids0, parents)] ** 3)
    assert books["solid_volume_m3"] == pytest.approx(solid0 - (1 - phi) * v_parents + v_new, rel=1e-12)
    assert np.all(frag.internal_porosity[ids1[new]] == 0.0)
    assert 2.0 * r1[new].min() >= scene["crushing"]["d_min"] * (1 - 1e-12)


def test_internal_porosity_settings():
    from dem.fragmentation import crushing_settings
    assert crushing_settings({"name": "x", "crushing": {"d_min": 1e-4}}).internal_porosity == 0.0
    for bad in (-0.1, 1.0, "0.2"):
        with pytest.raises(ValueError, match="internal_porosity"):
            crushing_settings({"name": "x", "crushing": {"d_min": 1e-4, "internal_porosity": bad}})


def _squeeze_small_grain(tmp_path, eglin, limit_rule):
    """A 0.05 mm grain (at the comminution limit d_min = 0.1 mm: no Apollonian fragment of it
    reaches d_min) squeezed between two 0.8 mm grains that approach at 1 m/s each (their forces
    zeroed, so the load keeps rising as in a force chain that does not give).  Breakage checks
    every 10 steps; returns (Fragmentation, overlap / small radius at each check while the
    small grain exists, book mass of the small grain, initial book mass)."""
    from dem.fragmentation import Fragmentation, crushing_settings
    from dem.health import max_overlap_ratio
    r_big, r_small, gap = 0.4e-3, 0.025e-3, 1.0e-6
    bounds = np.array([[0.0, 3.0e-3]] * 3)
    c = 1.5e-3
    pos = np.array([[c - r_big - r_small - gap, c, c], [c, c, c], [c + r_big + r_small + gap, c, c]])
    radii = np.array([r_big, r_small, r_big])
    youngs = 95.9e9  # the material card's Weibull scale of Young's modulus
    types = AtomTypes(np.array([youngs]), np.array([0.35]), eglin.poisson_ratio, eglin.restitution)
    write_data_file(tmp_path / "three.data", pos, radii, np.array([1, 1, 1]), eglin.density, bounds, 1)
    state = {"id": np.array([1, 2, 3]), "radius": radii,
             # the large grains are made strong (P_q -> 0); the small one has the median draw
             "survival_draw": np.array([1e-300, 0.5, 1e-300]),
             "type_youngs_modulus": np.array([youngs]), "type_friction": np.array([0.35])}
    scene = {"name": "squeeze", "crushing": {"d_min": 0.1e-3, "check_interval": 10, "limit_rule": limit_rule}}
    engine = Engine()
    try:
        engine.run_commands(setup_commands(Periodic(), bounds, str(tmp_path / "three.data"), types, ["friction"],
                                           {}, 1.0e-9, 2.0e-5))
        frag = Fragmentation(engine, eglin, crushing_settings(scene), state,
                             {"dt_safety": 0.2, "mass_scaling_quantile": 0.0})
        m_small = float(frag.book_mass[2])
        engine.run_commands(["group big id 1 3", "fix hold big setforce 0.0 0.0 0.0",
                             "set atom 1 vx 1.0 vy 0.0 vz 0.0", "set atom 3 vx -1.0 vy 0.0 vz 0.0"])
        ratios = []
        for _ in range(2000):
            engine.run(10)
            if 2 not in set(frag._local("id").astype(int).tolist()):
                break
            ratios.append(max_overlap_ratio(frag._local("x"), frag._local("radius"), engine.box(),
                                            (True, True, True)))
            frag.check_and_replace(int(engine.lmp.extract_global("ntimestep")))
            if ratios[-1] > 0.7:
                break
        books = frag.books()
    finally:
        engine.close()
    return frag, np.array(ratios), m_small, books


def test_grain_at_the_limit_breaks_into_booked_dust(tmp_path, eglin):
    """limit_rule 'dust': the grain at the comminution limit breaks (its own Weibull strength)
    before it is pressed 0.5 R deep, the health limit of every scene; it leaves the model and its
    mass is booked as dust: initial mass = book mass in the model + dust, to round-off (1e-12
    relative: a few sums of three doubles).

    Where it breaks: two diametral Hertz contacts of overlap x R each carry
    F = (4/3) E* sqrt(R*) (x R)^(3/2); the Love stress with the contact points at the middle of
    the overlaps gives sigma_t = 3 F (1 - x/2) / (4 pi R^2), and the tensile rule breaks at
    sigma_t = (3/pi) sigma_q.  The check that removes it is the first at or past that x, so
    the largest overlap seen lies between it and it plus the overlap gained in one check
    interval (plus 0.01 R for the small grain's inertia: the two forces on it are not exactly
    equal while it is squeezed)."""
    from scipy.optimize import brentq
    from dem.crushing import weibull_strength
    frag, ratios, m_small, books = _squeeze_small_grain(tmp_path, eglin, "dust")
    assert frag.n_dust == 1 and frag.n_broken == 1 and frag.n_fragments == 0
    cs = eglin.crush_strength
    sigma_q = float(weibull_strength(0.05e-3, 0.5, cs.sigma0, cs.reference_diameter, cs.weibull_modulus))
    e_star = 95.9e9 / (2.0 * (1.0 - eglin.poisson_ratio ** 2))
    r, r_eff = 0.025e-3, 0.025e-3 * 0.4e-3 / 0.425e-3
    x_break = brentq(lambda x: 4.0 / 3.0 * e_star * math.sqrt(r_eff) * (x * r) ** 1.5 * (1.0 - x / 2.0)
                     - 4.0 * r ** 2 * sigma_q, 1e-6, 1.0)
    per_check = ratios[-1] - ratios[-2]
    assert x_break - 0.01 <= ratios.max() <= x_break + per_check + 0.01
    assert ratios.max() < 0.5
    m0 = frag.initial_mass
    assert books["dust_mass_kg"] == pytest.approx(m_small, rel=1e-12)
    assert abs(books["book_mass_kg"] + books["unresolved_mass_kg"] - m0) / m0 < 1e-12
    assert books["unresolved_mass_kg"] == pytest.approx(books["dust_mass_kg"], rel=1e-12)
    # the dust counts as crushed mass (an initial grain no longer present)
    assert books["crushed_mass_fraction"] == pytest.approx(m_small / m0, rel=1e-12)


def test_unbreakable_grain_at_the_limit_is_pressed_past_the_health_limit(tmp_path, eglin):
    """The control of the test above: with limit_rule 'unbreakable' the same grain is pressed
    past 0.5 R (what the crushing scenes once raised the health limit for), nothing is booked."""
    frag, ratios, _, books = _squeeze_small_grain(tmp_path, eglin, "unbreakable")
    assert frag.n_broken == 0 and np.isinf(frag.strength[2])
    assert ratios.max() > 0.5
    assert books["dust_mass_kg"] == 0.0 and books["unresolved_mass_kg"] == 0.0
