"""Moduli probes against closed-form answers: the bulk modulus of a frictionless FCC block.

An FCC lattice of equal Hertz spheres (radius R) with a uniform overlap delta at every
nearest-neighbour contact carries the isotropic pressure

    p = Z f l / (6 v) = 4 sqrt(2) f / a^2,   f = (4/3) E* sqrt(R*) delta^1.5,

(Z = 12 contacts of branch length l = a / sqrt(2) = 2R - delta, v = a^3 / 4 the volume per
grain, R* = R/2, E* = E / (2 (1 - nu^2)) for equal grains).  Every site is a centre of
inversion, so a homogeneous strain is followed affinely and the bulk modulus is

    K = Z n_s k_n l^2 / 18,   n_s = 4 / a^3,   k_n = 2 E* sqrt(R* delta),

up to corrections of order p/K from the pre-stress.  Under KUBC the boundary layer is the
lattice's own outer layer moved affinely; under SUBC the block is held by f_q = sigma.A_q
on its caps, which balances the missing outer contacts only if the caps sit where the
lattice cells end.  Both probes therefore also test the surface and volume of the caps.
"""
import math

import numpy as np
import pytest

from dem.config import load_config
from dem.engine import AtomTypes, rayleigh_time_step, write_data_file
from dem.micro_run import MicroRun, isotropic
from dem.probes import bulk_modulus_from_isotropic, kubc_probe, stiffness, strain_direction, subc_probe

RADIUS = 2.0e-4       # m
YOUNGS = 95.9e9       # Pa, Eglin sand grain scale modulus
POISSON = 0.17
DENSITY = 2720.0      # kg/m^3
RESTITUTION = 0.5
PRESSURE = 5.0e6      # Pa
CELLS = 8             # the issue asks for at least 8 x 8 x 8 unit cells (SUBC block)
# KUBC block: its K falls short of the infinite lattice's by the edge factor 2c/(2c+1)
# (_edge_factor) and exceeds the edge-corrected value by +0.64 % (measured at c = 17; +0.98 %
# at c = 8, +0.74 % at 12, +0.66 % at 16), so K / K_lattice = 0.9777 at c = 17 (21438
# grains): the smallest block inside the 3 % with a 0.7 % margin (c = 16: 0.9761).
KUBC_CELLS = 17
# Probe strain: the secant stiffness of a Hertz contact over an overlap change d exceeds the
# tangent one by about d / (4 delta); 2e-5 changes delta (about 5.7e-7 m at 5 MPa) by 1.4 %,
# a 0.35 % bias, well inside the tolerances.
PROBE = 2.0e-5


def _e_star():
    return YOUNGS / (2.0 * (1.0 - POISSON ** 2))


def _overlap_for_pressure(p):
    """Uniform overlap delta (m) at which the FCC lattice carries pressure p (Pa)."""
    e_star, r_star = _e_star(), RADIUS / 2.0
    delta = 1e-9
    for _ in range(200):  # fixed point; a changes by a fraction delta/R only
        a = math.sqrt(2.0) * (2.0 * RADIUS - delta)
        f = p * a * a / (4.0 * math.sqrt(2.0))
        delta = (f / (4.0 / 3.0 * e_star * math.sqrt(r_star))) ** (2.0 / 3.0)
    return delta, math.sqrt(2.0) * (2.0 * RADIUS - delta)


def _bulk_modulus_closed_form(delta, a):
    """K = Z n_s k_n l^2 / 18 (Pa) of the infinite lattice: Z = 12, n_s = 4 / a^3, l = a / sqrt 2."""
    k_n = 2.0 * _e_star() * math.sqrt(RADIUS / 2.0 * delta)
    l = a / math.sqrt(2.0)
    return 12.0 * (4.0 / a ** 3) * k_n * l * l / 18.0


def _fcc_sites(cells, a):
    """Sites of a block of cells^3 cubic FCC unit cells, centred at the origin (m)."""
    m = 2 * cells + 1
    g = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3)
    g = g[g.sum(1) % 2 == 0]
    return (g - cells) * (a / 2.0)


def _scene(root, boundary):
    scene = load_config(root / f"inputs/scenes/{boundary}_probe.yaml", "scene")
    scene["effects"] = ["cundall_damping"]  # frictionless
    # a perfect lattice has no rattlers; equilibrium can be asked for much tighter
    scene["equilibrium"]["unbalanced_force_tolerance"] = 1e-4
    return scene


def _fcc_run(tmp_path, root, boundary, cells):
    delta, a = _overlap_for_pressure(PRESSURE)
    x = _fcc_sites(cells, a)
    radii = np.full(len(x), RADIUS)
    half = cells * a / 2.0 + 4.0 * RADIUS
    bounds = np.array([[-half, half]] * 3)
    data = tmp_path / "fcc.data"
    write_data_file(data, x, radii, np.ones(len(x), dtype=int), DENSITY, bounds, 1)
    types = AtomTypes(np.array([YOUNGS]), np.array([0.0]), POISSON, RESTITUTION)
    scene = _scene(root, boundary)
    dt = rayleigh_time_step(RADIUS, DENSITY, YOUNGS, POISSON, scene["numerics"]["dt_safety"])
    stress = isotropic(PRESSURE) if boundary == "subc" else None
    run = MicroRun.from_data_file(data, bounds, types, scene, DENSITY, PRESSURE, dt,
                                  log_path=str(tmp_path / f"{boundary}.lammps"), stress=stress,
                                  progress=lambda s: None)
    return run, delta, a, len(x)


def _edge_factor(cells):
    """Load a cube of cells^3 FCC unit cells at uniform overlap carries, relative to the lattice.

    The bonds crossing any lattice plane parallel to a face number 2 m (m - 1), m = 2 cells + 1,
    each with normal force f / sqrt(2); the lattice's own cells end a / 4 outside the outer
    layer, so the cross-section is ((cells + 1/2) a)^2.  With p = 4 sqrt(2) f / a^2 the ratio
    is 2 m (m - 1) a^2 / (8 (cells + 1/2)^2 a^2) = 2 cells / (2 cells + 1): the bonds missing
    along the cube's edges.  Stress and every stiffness of the block (all bonds at the same
    overlap, affine response) carry the same factor; it tends to 1 as the block grows.

    The block's own bond count does not give K: it has 3 m (m - 1)^2 bonds, so Z_b N =
    Z n_s (cells + 1/2)^3 a^3 (2 cells / (2 cells + 1))^2, the square of the factor.  The
    contact stress also counts the boundary reactions at their caps (MicroRun.contact_stress),
    which stand for the cut bonds at half weight; for a (100) face grain the reaction 2 sqrt(2) f
    at lever a / 4 is exactly its half share f a / sqrt(2) of the four cut bonds.  So
    K = Z_b N k_n l^2 / (18 V) is no identity of the probe (measured K exceeds it by 3.2 % at
    c = 17, 5.7 % at c = 8), and the factor is 2c/(2c+1), not its square.
    """
    return 2.0 * cells / (2.0 * cells + 1.0)


@pytest.mark.slow
def test_fcc_bulk_modulus_kubc(tmp_path, root):
    """KUBC isotropic probe of a 17^3-cell FCC block (21438 grains) at uniform overlap (every
    contact at the delta of p): K = Z n_s k_n l^2 / 18 within 3 % (the issue's check, bare
    formula, Z = 12, n_s = 4 / a^3), and K = (2c / (2c + 1)) Z n_s k_n l^2 / 18 within 1.5 %.

    The block at uniform overlap is the state the closed form describes contact by contact;
    held by its outer layer it is in equilibrium as built, and the probe's response is affine.
    It is weaker than the infinite lattice by the bonds missing along its edges, the factor
    2c/(2c+1) of _edge_factor (0.971 at c = 17): this is what sets the block size of the 3 %
    check (measured K / K_lattice = 0.950 at c = 8, 0.978 at c = 17).  The edge-corrected
    comparison explains the rest: measured +0.64 % at c = 17, of which the secant bias
    (+0.35 %, see PROBE) and the pre-stress (order p/K = 0.3 %) are known; the rest falls as
    the edges' share (+0.98 % at c = 8).  Its 1.5 % is far below what a misplaced cap surface
    would give: the cap volume and surface enter the stress (1/V) and its lever arms, and a
    surface half a layer off shifts them by about 3/(4c) = 4.4 %.

    The cap volume is also checked directly against the lattice's own volume N a^3 / 4 (the
    union of the grains' Voronoi cells; a cube of side (c + 1/2) a to within a^3 / 8): 0.5 %,
    where a half-layer offset of the faces would give 1.5 / (c + 1/2) = 8.6 %.  Measured
    -0.35 % (-1.5 % at c = 8): the caps cut the cube's edges by about 0.09 a^2 per unit
    length, a share that falls as 1/c^2.

    Wall time about 20 s on an idle 2-core machine (hence slow), almost all of it the 2400
    LAMMPS steps of the scene's ramps (2 x 200) and minimum holds (2 x 1000); the alpha-shape
    updates take 0.7 s and equilibrium is met at the first check (unbalanced ratio 2e-7).  The
    test keeps the scene's holds so that it runs the probe as the workflow does; without them
    (measured) the first check after the ramp fails, one more check interval of 500 steps
    passes it, K changes by 0.01 % (contact) and 0.08 % (Love-Weber), and the run takes 12 s.
    """
    cells = KUBC_CELLS
    run, delta, a, n = _fcc_run(tmp_path, root, "kubc", cells)
    factor = _edge_factor(cells)
    k_lattice = _bulk_modulus_closed_form(delta, a)
    assert run.volume() == pytest.approx(n * a ** 3 / 4.0, rel=0.005)
    # pre-stress of the block as built: -factor p I; 0.5 % (measured +0.10 %, +0.44 % at c = 8)
    sigma0 = run.contact_stress()
    assert np.allclose(sigma0, -factor * PRESSURE * np.eye(3), rtol=0, atol=0.005 * PRESSURE)
    result = kubc_probe(lambda: run, "iso", PRESSURE, DENSITY, size=PROBE)
    assert result.n_grains == n
    # the measured strain is the prescribed one (F of the grid follows the boundary layer)
    assert np.allclose(result.strain(0, 2), PROBE * strain_direction("iso"), rtol=0, atol=0.02 * PROBE)
    for measure in ("contact", "love_weber"):
        k = bulk_modulus_from_isotropic(result, "secant", measure)
        assert k == pytest.approx(k_lattice, rel=0.03), measure               # the check
        assert k == pytest.approx(factor * k_lattice, rel=0.015), measure     # the edge law


def test_fcc_bulk_modulus_subc(tmp_path, root):
    """SUBC: the 8^3-cell block held by f_q = -p A_q, equilibrated, then an isotropic stress
    probe: K = Z n_s k_n l^2 / 18 within 5 % (the issue's tolerance).

    Under a uniform traction the block settles with the edges pressed in until they carry
    their share, so the factor of the KUBC test is not applied; the response lies between
    the edge-weakened and the infinite lattice (2c/(2c+1) = 0.94 and 1), inside 5 %.
    """
    run, delta, a, n = _fcc_run(tmp_path, root, "subc", CELLS)
    run.equilibrate(label="FCC at p")
    # SUBC equilibrium: contact stress = applied -p I (0.1 %: unbalanced ratio below 1e-4)
    assert np.allclose(run.contact_stress(), -PRESSURE * np.eye(3), rtol=0, atol=1e-3 * PRESSURE)
    k_expected = _bulk_modulus_closed_form(delta, a)
    moduli = {"E": k_expected, "G": k_expected, "K": k_expected}  # only K sizes the isotropic probe
    result = subc_probe(lambda: run, "iso", PRESSURE, DENSITY, moduli, size=PROBE)
    assert result.n_grains == n
    # the probe's run health travels with it: no grain lost, the time step is the scene's
    # Rayleigh fraction, and the largest overlap is the lattice's delta/R, more at the corners
    # where the cap forces press the edges in (measured 1.4x), far below any blow-up
    h = result.health
    assert h["health_checks"] >= 1 and h["health_max_lost_atoms"] == 0
    assert h["health_max_time_step_ratio"] == pytest.approx(run.scene.numerics.dt_safety, rel=1e-6)
    assert delta / RADIUS * 0.99 <= h["health_max_overlap_ratio"] <= 2.0 * delta / RADIUS
    assert bulk_modulus_from_isotropic(result, "secant", "applied") == pytest.approx(k_expected, rel=0.05)


# ------------------------------------------------------------------ assembly (no LAMMPS)

def _synthetic(boundary, K, G, size=1e-4, sigma_c=5e6):
    """Probe results of a linear isotropic solid (K, G in Pa), built from its exact response."""
    from dem.elasticity import isotropic_compliance, isotropic_stiffness, strain_from_voigt, stress_from_voigt, \
        voigt_strain, voigt_stress
    from dem.probes import PROBES, ProbeResult, ProbeState, stress_direction
    C, S = isotropic_stiffness(K, G), isotropic_compliance(K, G)
    s0 = -sigma_c * np.eye(3)
    moduli = {"E": 9 * K * G / (3 * K + G), "G": G, "K3": 3 * K}
    out = []
    for name in PROBES:
        states = []
        for frac in (0.0, 0.5, 1.0):
            if boundary == "kubc":
                eps = frac * size * strain_direction(name)
                dsig = stress_from_voigt(C @ voigt_strain(eps))
                applied = np.zeros((3, 3))
            else:
                direction, which = stress_direction(name)
                dsig = frac * size * moduli[which] * direction
                eps = strain_from_voigt(S @ voigt_stress(dsig))
                applied = s0 + dsig
            # F = exp(eps) makes sym(F_b F_a^-1) - I the exact increment to O(eps^2)
            w, v = np.linalg.eigh(eps)
            F = v @ np.diag(np.exp(w)) @ v.T
            states.append(ProbeState(s0 + dsig, s0 + dsig, applied, F, 1e-6, 0, 0.0))
        out.append(ProbeResult(name, boundary, states, states[-1].F - np.eye(3), 100, 0.1, 1000, 6e-7))
    return out


@pytest.mark.parametrize("boundary", ["kubc", "subc"])
@pytest.mark.parametrize("kind", ["secant", "tangent"])
def test_assembly_recovers_isotropic_moduli(boundary, kind):
    """Exact linear responses in, K and G out: checks signs, Voigt order, engineering shears,
    the SUBC sizing (strain of about the probe size) and the secant/tangent spans.
    Tolerance 1e-3: the small-strain increments differ from the exact ones by O(eps) = 1e-4."""
    from dem.probes import compliance, stiffness
    from dem.elasticity import isotropic_from_compliance, isotropic_from_stiffness
    K, G = 8.0e8, 4.5e8
    results = _synthetic(boundary, K, G)
    if boundary == "kubc":
        iso = isotropic_from_stiffness(stiffness(results, kind))
    else:
        iso = isotropic_from_compliance(compliance(results, kind))
        # stress probes were sized to give strains of the probe size
        assert abs(results[0].strain(0, 2)[0, 0]) == pytest.approx(1e-4, rel=0.5)
    assert iso.K == pytest.approx(K, rel=1e-3)
    assert iso.G == pytest.approx(G, rel=1e-3)
    iso_probe = [r for r in results if r.name == "iso"][0]
    assert bulk_modulus_from_isotropic(iso_probe, kind) == pytest.approx(K, rel=1e-3)


def test_run_probes_rejects_bad_input(tmp_path, root):
    from dem.probes import run_probes
    scene = load_config(root / "inputs/scenes/kubc_probe.yaml", "scene")
    with pytest.raises(ValueError, match="probes"):
        run_probes(tmp_path / "none.restart", scene, 5e6, 2720.0, probes=("11", "xy"), settle=False)
    with pytest.raises(ValueError, match="boundary"):
        run_probes(tmp_path / "none.restart", dict(scene, boundary="walls"), 5e6, 2720.0, settle=False)
    with pytest.raises(ValueError, match="modulus kind"):
        stiffness(_synthetic("kubc", 1e9, 1e9), "chord")


def test_probe_rows_carry_the_worst_run_health():
    """One table row per boundary and modulus kind carries each health invariant's worst value
    over the probes (nan where no probe measured it) and the total number of checks."""
    from dem.probes import probe_rows
    results = _synthetic("kubc", 8.0e8, 4.5e8)
    for k, r in enumerate(results):
        r.health = {"health_checks": 2, "health_max_overlap_ratio": 0.01 * (k + 1),
                    "health_max_inertial_number": 1e-4 if k == 3 else float("nan")}
    rows = probe_rows("kubc", results, results[0].states[0], 5e6, {"realization": 0})
    assert len(rows) == 2
    for row in rows:
        assert row["health_checks"] == 2 * len(results)
        assert row["health_max_overlap_ratio"] == pytest.approx(0.01 * len(results))
        assert row["health_max_inertial_number"] == pytest.approx(1e-4)
