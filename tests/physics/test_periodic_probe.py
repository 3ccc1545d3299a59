"""Periodic-cell strain probes (dem.periodic_probe) on a frictionless FCC lattice, where the
answer is closed-form.

An FCC lattice is a Bravais lattice: every grain is a centre of inversion of its contacts,
so under any homogeneous deformation of the cell the affine positions stay in equilibrium
and the stress is the lattice sum sigma(F) = -(1/V) sum_c F_H(delta_c) l_c n_c (x) n_c
(tension positive), F_H the Hertz force of the deformed overlap delta_c = 2R - |F l_c0|.
A periodic cell has no edges, so the probes measure exactly that response.
"""
import numpy as np
import pytest

from dem.boundary import Periodic
from dem.elasticity import isotropic_from_stiffness, stiffness_from_strain_probes
from analysis.energy import effective_radius, hertz_effective_modulus, hertz_force
from dem.boundary.periodic import cell_matrix
from dem.config import validate
from dem.engine import AtomTypes, Engine, pair_youngs_modulus, setup_commands, write_data_file
from dem.periodic_probe import run_periodic_probes, tilt_increment
from dem.probes import strain_increment

E, NU, RESTITUTION, DENSITY = 70e9, 0.25, 0.5, 2650.0
RADIUS = 0.5e-3
OVERLAP = 0.01  # delta / (2R) of every contact in the confined lattice
CELLS = 3       # unit cells per axis: 108 grains


def fcc_lattice():
    """Positions (N,3) m, the cubic cell (3,2) m, and the 12 nearest-neighbour vectors (12,3) m."""
    l0 = 2.0 * RADIUS * (1.0 - OVERLAP)
    a = np.sqrt(2.0) * l0
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) + 0.25
    cells = np.array([[i, j, k] for i in range(CELLS) for j in range(CELLS) for k in range(CELLS)])
    pos = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3) * a
    nbrs = np.array([v for v in np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).T.reshape(-1, 3)
                     if np.count_nonzero(v) == 2]) * 0.5 * a
    return pos, np.array([[0.0, CELLS * a]] * 3), nbrs


def lattice_stress(F, n_grains, volume0, nbrs):
    """Cauchy stress (3,3) Pa, tension positive, of the FCC lattice deformed affinely by F."""
    e_star = hertz_effective_modulus(pair_youngs_modulus(E, E), NU)
    r_star = effective_radius(RADIUS, RADIUS)
    l = nbrs @ np.asarray(F).T                       # (12,3) deformed branch vectors
    length = np.linalg.norm(l, axis=1)
    force = hertz_force(2.0 * RADIUS - length, e_star, r_star)
    # each grain has 12 contacts, each contact shared by two grains
    total = 0.5 * n_grains * np.einsum("c,ci,cj->ij", force / length, l, l)
    return -total / (volume0 * np.linalg.det(F))


@pytest.fixture(scope="module")
def probed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fcc")
    pos, bounds, nbrs = fcc_lattice()
    n = len(pos)
    types = AtomTypes(np.array([E]), np.array([0.0]), NU, RESTITUTION)
    scene = validate({"name": "fcc-periodic-probe", "boundary": "periodic", "path": "moduli-probe", "effects": [],
                      "numerics": {"probe_strain": 1e-4, "probe_ramp_steps": 200, "probe_hold_steps": 100,
                                   "check_interval": 50},
                      "equilibrium": {"unbalanced_force_tolerance": 1e-6, "max_steps": 20000}}, "scene", "test")
    data = tmp / "fcc.data"
    write_data_file(data, pos, np.full(n, RADIUS), np.ones(n, dtype=int), DENSITY, bounds, 1)
    restart = tmp / "fcc.restart"
    with Engine(None) as eng:
        eng.run_commands(setup_commands(Periodic(), bounds, str(data), types, (), scene["numerics"], 1e-8,
                                        0.3 * 2 * RADIUS))
        eng.run(0)
        p0 = eng.compute_vector("pressure_virial", 3).mean()
        eng.command(f"write_restart {restart}")
    sigma_c = float(p0)
    rows, results = run_periodic_probes(restart, scene, sigma_c, DENSITY, types, np.full(n, RADIUS),
                                        base={"study": "test"})
    return {"rows": rows, "results": results, "n": n, "volume0": float(np.prod(bounds[:, 1] - bounds[:, 0])),
            "nbrs": nbrs, "sigma_c": sigma_c}


def test_lattice_is_confined_as_built(probed):
    # the confined stress is the lattice sum at F = I (relative 1e-9: floating-point sums)
    sigma0 = lattice_stress(np.eye(3), probed["n"], probed["volume0"], probed["nbrs"])
    first = probed["results"][0].states[0]
    assert np.allclose(first.contact, sigma0, rtol=0, atol=1e-9 * abs(sigma0[0, 0]))
    assert np.allclose(first.F, np.eye(3), rtol=0, atol=1e-14)


def test_every_probe_stress_is_the_lattice_sum(probed):
    """Each probe state's measured stress equals the lattice sum at its measured F: the grains
    stay affine (a Bravais lattice) and the virial is the exact contact sum.  Tolerance 1e-6
    of the probe's stress increment: velocities are zero up to round-off."""
    for r in probed["results"]:
        for s in r.states[1:]:
            exact = lattice_stress(s.F, probed["n"], probed["volume0"], probed["nbrs"])
            increment = np.abs(exact - r.states[0].contact).max()
            assert np.abs(s.contact - exact).max() < 1e-6 * increment, r.name


def test_probes_prescribe_the_strain_of_the_kubc_convention(probed):
    # measured strain of every probe: its prescribed increment (symmetric parts agree to
    # second order in the probe strain, 1e-8, for the simple shear of a tilted cell)
    for r in probed["results"]:
        assert np.allclose(r.strain(0, 2), r.prescribed, rtol=0, atol=1e-7 * 1e-4 + 1e-8), r.name


def test_secant_moduli_equal_the_closed_form(probed):
    """Secant C from the probes = C from the lattice sums at the probes' F (same least
    squares), relative 1e-6; and the bulk modulus agrees with the closed form
    K = Z n_s l^2 (k_n + 2 F_n / l) / 18 of the confined lattice (Z = 12, k_n = dF_H/d delta),
    within the secant's Hertz nonlinearity: over a volumetric strain 3 eps_p the overlap
    changes by l eps_p = 1e-2 delta, so the secant k_n exceeds the tangent by about 0.25 %;
    tolerance 1 %."""
    rows = {r["modulus_kind"]: r for r in probed["rows"]}
    results = probed["results"]
    eps = np.array([r.strain(0, 2) for r in results])
    exact = np.array([lattice_stress(r.states[2].F, probed["n"], probed["volume0"], probed["nbrs"])
                      - lattice_stress(r.states[0].F, probed["n"], probed["volume0"], probed["nbrs"])
                      for r in results])
    iso = isotropic_from_stiffness(stiffness_from_strain_probes(eps, exact))
    sec = rows["secant"]
    for name in ("K", "G", "E"):
        assert sec[f"{name}_Pa"] == pytest.approx(getattr(iso, name), rel=1e-6), name
    assert sec["boundary"] == "periodic" and sec["tensor"] == "stiffness" and sec["n_grains"] == probed["n"]
    # closed form of the confined lattice
    l = 2.0 * RADIUS * (1.0 - OVERLAP)
    delta = 2.0 * RADIUS * OVERLAP
    e_star = hertz_effective_modulus(E, NU)
    r_star = effective_radius(RADIUS, RADIUS)
    f_n = float(hertz_force(delta, e_star, r_star))
    k_n = 1.5 * f_n / delta
    n_s = probed["n"] / probed["volume0"]
    k_closed = 12 * n_s * l ** 2 * (k_n + 2.0 * f_n / l) / 18.0
    assert sec["K_isotropic_probe_Pa"] == pytest.approx(k_closed, rel=0.01)
    assert sec["K_Pa"] == pytest.approx(k_closed, rel=0.01)
    # the isotropic probe alone and the tensor's projection: both exact here
    assert sec["K_isotropic_probe_Pa"] == pytest.approx(sec["K_Pa"], rel=1e-3)
    # and the confined mean stress is the lattice's: p = Z n_s F_n l / 6
    assert probed["sigma_c"] == pytest.approx(12 * n_s * f_n * l / 6.0, rel=1e-9)


def test_tilt_increment_and_cell_matrix():
    e = np.array([[1e-4, 2e-5, 0.0], [2e-5, -3e-5, 1e-5], [0.0, 1e-5, 0.0]])
    D = tilt_increment(e)
    assert np.allclose(0.5 * (D + D.T), e, rtol=0, atol=1e-20)
    assert np.all(np.tril(D, -1) == 0)
    h = cell_matrix([0, 0, 0], [1.0, 2.0, 3.0], 0.1, 0.2, 0.3)
    assert np.allclose(h, [[1.0, 0.1, 0.3], [0.0, 2.0, 0.2], [0.0, 0.0, 3.0]])
    # (I + D) h h^-1 - I: the measured small strain is sym(D)
    assert np.allclose(strain_increment(np.eye(3), (np.eye(3) + D) @ h @ np.linalg.inv(h)), e, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="symmetric"):
        tilt_increment(np.triu(np.ones((3, 3))))


def test_probe_rows_carry_the_run_health(probed):
    """The periodic probes check their run health: no grain lost, and the largest overlap is
    the lattice's delta/R = 2 OVERLAP plus what a probe adds: a strain of order 1e-4 on a
    branch of length about 2R shortens it by a few 1e-4 R (measured +0.0005 R), against
    0.02 R: within 5 % above."""
    for row in probed["rows"]:
        assert row["health_checks"] >= len(probed["results"])
        assert row["health_max_lost_atoms"] == 0
        assert 2.0 * OVERLAP * (1 - 1e-9) <= row["health_max_overlap_ratio"] <= 2.0 * OVERLAP * 1.05
        assert 0.0 < row["health_max_time_step_ratio"] < 0.5
