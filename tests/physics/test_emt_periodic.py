"""Bulk and shear moduli of confined periodic Eglin cells against the Hertz-Mindlin
effective-medium theory (Walton 1987, Digby 1981) and the affine bound of their own contacts.

Effective medium (derived here for equal spheres, radius R, Hertz-Mindlin contacts).  N grains
in a volume V with solid fraction 1 - phi = N (4/3) pi R^3 / V and Z contacts per grain (N Z / 2
contacts, branch length l = 2R) carry the mean stress (Love-Weber)

    p = (1 / 3V) sum_c f_c l_c = Z (1 - phi) f / (4 pi R^2).

An affine volumetric strain eps_v = 3 eps shortens every branch by l eps, so with the Hertz
stiffness k = df/d delta = 2 E* sqrt(R* delta) = 2 (3/4)^(1/3) E*^(2/3) R*^(1/3) f^(1/3)
(R* = R/2, E* = 1/((1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j)):

    K = dp/d eps_v = Z (1 - phi) k / (6 pi R)
      = [ (Z (1 - phi) E*)^2 p / (18 pi^2) ]^(1/3)          (Walton / Digby bulk modulus;
                                                             E* = mu/(1 - nu) for equal grains)

and with Mindlin's no-slip tangential stiffness k_t / k_n = 2 (1 - nu) / (2 - nu) the affine
shear modulus of an isotropic contact distribution, G = K (3/5)(1 + 3 k_t / 2 k_n), is

    G = K 3 (5 - 4 nu) / (5 (2 - nu))                       (1.416 K at nu = 0.17).

Terms of relative size delta/l (the 2 f l prestress term of the exact affine sum) are below
1 % at 5 MPa and left out.  E*^(2/3) enters K, so grains of different moduli are averaged as
E*_eff = <E*_ij^(2/3)>^(3/2) over grain pairs (contacts do not select types).

The affine estimate of the cell's *own* contact network,

    K_aff = (1 / 9V) sum_c (k_c l_c^2 + 2 f_c l_c),

with every contact's overlap, radii and moduli read from the cell, is an upper bound of the
cell's bulk modulus (minimum potential energy: non-affine relaxation can only lower the
stored energy at a given strain; friction slip only lowers it further).  EMT replaces those
sums by Z, phi and one mean force, which is exact for equal spheres only.

What is asserted, and why these bands:
- the contacts are read correctly: p from Hertz forces of the measured overlaps equals the
  cell's virial to 1 % (tangential forces are normal to l and add nothing to p);
- K <= K_aff (1 + 1 %): the bound, 1 % for the secant's Hertz nonlinearity (the probe strain
  1e-4 changes overlaps of ~4e-3 l by ~2.5 %, the stiffness by ~1.2 % at most);
- 0.7 <= K / K_EMT <= 1.3: DEM bulk moduli of frictional packings sit close to the affine
  estimate (Makse et al., PRL 83, 5070, 1999; Agnolin and Roux, PRE 76, 061304, 2007: K near
  the Voigt/EMT value, G far below it); non-affine relaxation takes K below K_aff by up to a
  third at Z ~ 3.3, while the radius and force spread of Eglin's wide PSD puts K_aff above the
  equal-sphere K_EMT by up to about a third (15-27 % in five 300-grain cells at 5 MPa), hence
  +-30 %;
  FACTS.md measured 0.63 GPa against 0.64 GPa on the demo's cells;
- G < G_EMT and (G/K) < (G/K)_EMT: the known failure of EMT for shear (same references):
  shear relies on non-affine relaxation far more than compression does.

The cell is held fixed after dem.confine until its mean stress is stationary (the drift
tolerance of the probe scenes, equilibrium.hold_drift_tolerance of kubc_probe.yaml, over one
probe_hold_steps window, as the partition's subdomains are held): a 300-grain cell confined to
5 MPa (seed 3) meets the confinement's force and stress tolerances and then relaxes at fixed
volume to 1.9 MPa over 33 000 steps; probed without that hold its secant K comes out negative.
The EMT value is computed at the held state's own p, Z and phi.
"""
import numpy as np
import pytest

from dem.config import load_config
from dem.confine import confine
from dem.engine import AtomTypes
from dem.material import sample_grains
from dem.periodic_probe import PeriodicCell, run_periodic_probes

N_GRAINS = 300
SIGMA_C = 5.0e6
BINS = {"youngs_modulus": 4, "friction": 4}


def _hold_until_stationary(cell, window, drift):
    """Hold the cell until p changes by at most drift * p over `window` steps at equilibrium."""
    cell.equilibrate()
    max_steps = cell.scene.equilibrium.max_steps
    while True:
        p0 = cell.mean_stress()
        cell.advance(window)
        cell.equilibrate()
        if abs(cell.mean_stress() - p0) <= drift * abs(p0):
            return
        assert cell.step < max_steps, "the confined cell did not become stationary"


def _contacts(cell):
    """Touching pairs of the cell: centre distances (m) and the two grains' indices (by atom id)."""
    cell.engine.run_commands(["compute emt_dist all pair/local dist cutoff radius",
                              "compute emt_pair all property/local patom1 patom2 cutoff radius"])
    cell.engine.run(0)
    dist = np.array(cell.engine.lmp.numpy.extract_compute("emt_dist", 2, 1), dtype=float)
    tags = np.array(cell.engine.lmp.numpy.extract_compute("emt_pair", 2, 2)).astype(int)
    return dist, tags[:, 0] - 1, tags[:, 1] - 1


def _pair_modulus(e_i, e_j, nu):
    """Hertz effective modulus E* of two grains of moduli e_i, e_j (Pa), equal Poisson ratio."""
    return 1.0 / ((1.0 - nu**2) * (1.0 / e_i + 1.0 / e_j))


@pytest.fixture(scope="module")
def cells(root, eglin, periodic_scene, tmp_path_factory):
    probe_scene = load_config(root / "inputs/scenes/periodic_probe.yaml", "scene")
    drift = load_config(root / "inputs/scenes/kubc_probe.yaml", "scene")["equilibrium"]["hold_drift_tolerance"]
    window = probe_scene["numerics"]["probe_hold_steps"]
    nu = eglin.poisson_ratio
    out = []
    for seed in (1, 3):
        tmp = tmp_path_factory.mktemp(f"emt{seed}")
        grains = sample_grains(eglin, np.random.default_rng(seed), N_GRAINS)
        confined = confine(grains, eglin, periodic_scene, SIGMA_C, BINS, seed=seed, workdir=tmp / "w",
                           restart_path=str(tmp / "confined.restart"), progress=lambda m: None)
        types = AtomTypes.from_state(confined.arrays, nu, eglin.restitution)
        radius_by_row = confined.arrays["radius"]
        with PeriodicCell(tmp / "confined.restart", probe_scene, types, radius_by_row, None, eglin.density,
                          SIGMA_C) as cell:
            _hold_until_stationary(cell, window, drift)
            cell.engine.command(f"write_restart {tmp / 'held.restart'}")
            p, volume, held_steps = cell.mean_stress(), cell.volume(), cell.step
            dist, i, j = _contacts(cell)
            radius = cell.engine.gather("radius", 1)                 # by atom id
            youngs = types.youngs_modulus[cell.engine.gather("type", 1, int) - 1]
        rows, _ = run_periodic_probes(tmp / "held.restart", probe_scene, SIGMA_C, eglin.density, types,
                                      radius_by_row, progress=lambda m: None, settle=False)
        # the held state's own contacts: Hertz forces and stiffnesses from overlaps and moduli
        e_star = _pair_modulus(youngs[i], youngs[j], nu)
        r_star = radius[i] * radius[j] / (radius[i] + radius[j])
        delta = radius[i] + radius[j] - dist
        force = 4.0 / 3.0 * e_star * np.sqrt(r_star) * delta**1.5
        k_n = 2.0 * e_star * np.sqrt(r_star * delta)
        z = 2.0 * dist.size / radius.size
        phi = 1.0 - 4.0 / 3.0 * np.pi * np.sum(radius**3) / volume
        e_eff = np.mean(_pair_modulus(youngs[:, None], youngs[None, :], nu) ** (2 / 3)) ** 1.5
        k_emt = ((z * (1 - phi) * e_eff) ** 2 * p / (18 * np.pi**2)) ** (1 / 3)
        g_emt = k_emt * 3 * (5 - 4 * nu) / (5 * (2 - nu))
        out.append(dict(seed=seed, rows={r["modulus_kind"]: r for r in rows}, p=p, held_steps=held_steps,
                        z=z, phi=phi, p_hertz=np.sum(force * dist) / (3 * volume),
                        k_aff=np.sum(k_n * dist**2 + 2 * force * dist) / (9 * volume), k_emt=k_emt, g_emt=g_emt))
    return out


@pytest.mark.slow
def test_contacts_read_back_carry_the_cell_stress(cells):
    for c in cells:
        assert c["p_hertz"] == pytest.approx(c["p"], rel=0.01), c["seed"]


@pytest.mark.slow
def test_bulk_modulus_below_the_affine_bound(cells):
    for c in cells:
        for kind in ("secant", "tangent"):
            row = c["rows"][kind]
            for name in ("K_Pa", "K_isotropic_probe_Pa"):
                assert 0 < row[name] <= 1.01 * c["k_aff"], (c["seed"], kind, name, row[name] / c["k_aff"])


@pytest.mark.slow
def test_bulk_modulus_near_the_effective_medium_value(cells, record_property):
    for c in cells:
        k = c["rows"]["secant"]["K_Pa"]
        record_property(f"seed{c['seed']}_K_over_K_EMT", k / c["k_emt"])
        record_property(f"seed{c['seed']}_K_aff_over_K_EMT", c["k_aff"] / c["k_emt"])
        print(f"seed {c['seed']}: held p {c['p'] / 1e6:.3f} MPa after {c['held_steps']} steps, Z {c['z']:.3f}, "
              f"phi {c['phi']:.4f}; K {k / 1e9:.3f} GPa, K_EMT {c['k_emt'] / 1e9:.3f}, K_aff {c['k_aff'] / 1e9:.3f}; "
              f"G {c['rows']['secant']['G_Pa'] / 1e9:.3f} GPa, G_EMT {c['g_emt'] / 1e9:.3f}")
        assert 0.7 <= k / c["k_emt"] <= 1.3, (c["seed"], k / c["k_emt"])


@pytest.mark.slow
def test_shear_modulus_below_the_effective_medium_value(cells, record_property):
    for c in cells:
        row = c["rows"]["secant"]
        record_property(f"seed{c['seed']}_G_over_G_EMT", row["G_Pa"] / c["g_emt"])
        assert 0 < row["G_Pa"] < c["g_emt"], c["seed"]
        # shear departs from EMT more than compression does
        assert row["G_Pa"] / row["K_Pa"] < c["g_emt"] / c["k_emt"], c["seed"]
