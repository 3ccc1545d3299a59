"""Energy books: closed-form contact energies and rates (fast), and closure of the books of a
periodic cell on an isotropic load-unload-reload cycle and on a CTC run (slow, LAMMPS)."""

import numpy as np
import pandas as pd
import pytest

from scipy.integrate import quad

from conftest import periodic_confined_restart, scene_copy

from analysis.energy import (BOOK_COLUMNS, boundary_work, closure, contact_powers, energy_figures,
                             contact_relative_velocity, cundall_power, hertz_effective_modulus,
                             hertz_force, hertz_normal_energy, mindlin_effective_shear_modulus,
                             mindlin_tangential_stiffness, plot_energy_books, recovered_energy,
                             tangential_elastic_energy)


# ------------------------------------------------------------------ closed forms (fast)

def test_hertz_energy_is_integral_of_force():
    e_star, r_star = 3.0e10, 2.0e-4
    for delta in (1e-7, 3e-6):
        integral, _ = quad(lambda d: hertz_force(d, e_star, r_star), 0.0, delta)
        # quadrature of a smooth integrand: relative 1e-10
        assert hertz_normal_energy(delta, e_star, r_star) == pytest.approx(integral, rel=1e-10)
    assert hertz_normal_energy(-1e-6, e_star, r_star) == 0.0


@pytest.mark.parametrize("law", ["hertz", "linear"])
def test_contact_model_energy_is_integral_of_its_force(law):
    """The energy audit books each law's normal energy as the integral of that law's elastic
    force over the overlap (quadrature of a smooth integrand: relative 1e-10), for an unequal
    type pair, and zero tangential stiffness without overlap."""
    from dem.contact import contact_model
    from dem.engine import AtomTypes
    types = AtomTypes(np.array([6.0e10, 9.59e10]), np.array([0.3, 0.4]), 0.17, 0.5)
    block = {"normal": law, "reference_radius_m": 2.0e-4, "reference_overlap": 1.0e-3}
    model = contact_model({"effects": ["friction"], "contact": block}, types)
    r_star = np.array([7.5e-5])
    ti, tj = np.array([0]), np.array([1])
    for delta in (1e-7, 3e-6):
        integral, _ = quad(lambda d: model.normal_force(np.array([d]), ti, tj, r_star)[0], 0.0, delta)
        assert model.normal_energy(np.array([delta]), ti, tj, r_star)[0] == pytest.approx(integral, rel=1e-10)
    assert model.normal_energy(np.array([-1e-6]), ti, tj, r_star)[0] == 0.0
    assert model.tangential_stiffness(np.array([-1e-6]), ti, tj, r_star)[0] == 0.0
    # the linear springs are the Hertz-Mindlin tangent stiffnesses at the reference state
    # delta_ref = 1e-3 R_ref for a pair of effective radius R_ref: dF/d(delta) and k_t agree there
    if law == "linear":
        hertz = contact_model({"effects": ["friction"]}, types)
        r_ref, d_ref = np.array([2.0e-4]), np.array([2.0e-7])
        h = 1e-12  # central difference of a smooth force: relative error ~ (h/delta)^2
        k_hertz = (hertz.normal_force(d_ref + h, ti, tj, r_ref) - hertz.normal_force(d_ref - h, ti, tj, r_ref)) / (2 * h)
        # Hertz force 4/3 E* sqrt(R) d^1.5 has tangent 2 E* sqrt(R d), eq. 3.17 (rel 1e-6: the difference)
        assert model.normal_force(np.array([1.0]), ti, tj, r_ref)[0] == pytest.approx(k_hertz[0], rel=1e-6)
        assert model.tangential_stiffness(np.array([1e-9]), ti, tj, r_ref)[0] == pytest.approx(
            hertz.tangential_stiffness(d_ref, ti, tj, r_ref)[0], rel=1e-12)


def test_effective_moduli_and_tangential_energy():
    nu, e = 0.25, 7.0e10
    # same grain on both sides: E* = E/(2(1-nu^2)), G* = G/(2(2-nu)) (Hertz-Mindlin identities)
    assert hertz_effective_modulus(e, nu) == pytest.approx(e / (2 * (1 - nu ** 2)))
    g = e / (2 * (1 + nu))
    assert mindlin_effective_shear_modulus(e, nu) == pytest.approx(g / (2 * (2 - nu)))
    k = mindlin_tangential_stiffness(np.array([1e-6]), np.array([1e10]), np.array([1e-4]))
    assert k[0] == pytest.approx(8e10 * 1e-5)
    # a linear spring of stiffness k stretched to force F stores F^2/(2k)
    ft = np.array([[3.0, 4.0, 0.0], [1.0, 0.0, 0.0]])
    u = tangential_elastic_energy(ft, np.array([10.0, 0.0]))
    assert u.tolist() == [25.0 / 20.0, 0.0]


def test_cundall_power_closed_form():
    gamma = 0.3
    undamped = np.array([[2.0, -1.0, 0.5]])
    v = np.array([[1.0, 1.0, -2.0]])
    damped = undamped - gamma * np.abs(undamped) * np.sign(v)
    # the damping force is -gamma |F_k| sign(v_k): its power is -gamma sum |F_k v_k|
    expected = gamma * np.sum(np.abs(undamped * v))
    assert cundall_power(damped, v, gamma) == pytest.approx(expected, rel=1e-12)
    assert cundall_power(damped, v, gamma, damped, v) == pytest.approx(2 * expected, rel=1e-12)
    with pytest.raises(ValueError, match="gamma"):
        cundall_power(damped, v, 1.0)


def test_relative_velocity_of_rigid_motion_is_zero():
    rng = np.random.default_rng(1)
    ri, rj = np.array([1.0e-4]), np.array([2.0e-4])
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    xi, xj = np.zeros(3), -(ri[0] + rj[0]) * n   # touching: branch x_i - x_j = (Ri+Rj) n
    w = rng.normal(size=3)
    vt = rng.normal(size=3)
    vi, vj = vt + np.cross(w, xi), vt + np.cross(w, xj)
    rel = contact_relative_velocity((xi - xj)[None], ri, rj, vi[None], vj[None], w[None], w[None])
    # a rigid motion of two touching grains moves their contact points together (1e-15: rounding)
    assert np.allclose(rel, 0.0, atol=1e-15)
    # the affine rate of a cell closes the branch at the rate n . D branch
    rate = np.diag([-1.0, -2.0, -3.0])
    rel = contact_relative_velocity((xi - xj)[None], ri, rj, vi[None], vj[None], w[None], w[None], rate)
    fh = np.array([5.0])
    p = contact_powers((xi - xj)[None], fh, np.zeros((1, 3)), rel, fh)
    overlap_rate = -n @ rate @ ((ri[0] + rj[0]) * n)
    assert p["normal_elastic_W"] == pytest.approx(5.0 * overlap_rate, rel=1e-12)
    assert p["viscous_normal_W"] == 0.0 and p["tangential_W"] == 0.0


def test_boundary_work_of_a_linear_cell():
    # isotropic cell with constant pressure s (stress -s, tension positive): W = integral s dV'
    # with V' = -dV, i.e. s (V0 - V1)
    s, v0 = 2.0e6, 1.0e-9
    eps = np.linspace(0.0, 0.01, 201)                     # log strain per axis (compression +)
    length = v0 ** (1 / 3) * np.exp(-eps)
    hist = pd.DataFrame({"volume_m3": length ** 3, **{f"stress_{a}{a}_Pa": -s for a in "xyz"},
                         **{f"log_strain_{a}": np.log(length / length[0]) for a in "xyz"}})
    w = boundary_work(hist)
    # trapezoid in V of a smooth curve with 200 intervals: relative 1e-5
    assert w[-1] == pytest.approx(s * (v0 - length[-1] ** 3), rel=1e-5)
    with pytest.raises(ValueError, match="lacks"):
        boundary_work(hist.drop(columns="volume_m3"))


def test_closure_and_recovered_energy():
    rows = pd.DataFrame({"stage": ["load", "load", "unload", "unload"],
                         "work_J": [0.0, 10.0, 7.0, 4.0], "stored_normal_J": [1.0, 9.0, 6.5, 4.0],
                         "stored_tangential_J": [0.0, 0.5, 0.3, 0.2], "kinetic_J": [0.0, 0.1, 0.0, 0.0],
                         "dissipated_cundall_J": [0.0, 0.2, 0.4, 0.6],
                         "dissipated_viscous_normal_J": [0.0, 0.1, 0.1, 0.1],
                         "dissipated_tangential_J": [0.0, 0.1, 0.1, 0.1]})
    c = closure(rows)
    assert c["balance_J"] == pytest.approx(3.0 + 0.2 + 0.0 + 0.6 + 0.1 + 0.1)
    split = closure(rows.assign(sliding_work_J=[0.0, 0.0, 0.0, 0.5], viscous_tangential_J=0.0), split_tangential=True)
    assert split["balance_J"] == pytest.approx(3.0 + 0.2 + 0.0 + 0.6 + 0.1 + 0.5)
    assert "dissipated_tangential_J" not in split
    assert c["relative_residual"] == pytest.approx(abs(4.0 - 4.0) / 4.0)
    rec = recovered_energy(rows).iloc[0]
    assert rec["recovered_work_J"] == pytest.approx(6.0)      # 10 -> 4
    assert rec["stored_start_J"] == pytest.approx(9.5) and rec["stored_drop_J"] == pytest.approx(5.3)
    fig = plot_energy_books(rows.assign(volumetric_strain=[0, 1, 0.8, 0.6]))
    assert len(fig.axes[0].lines) == len(BOOK_COLUMNS) + 1
    # the figures plot the data they are given: the work curve's end is the work change
    assert fig.axes[0].lines[0].get_ydata()[-1] == pytest.approx(4.0)
    # the crushing term, where the books hold it, is one more term of the balance and the figure
    crushed = rows.assign(dissipated_crushing_J=[0.0, 0.0, 0.25, 0.25])
    assert closure(crushed)["balance_J"] == pytest.approx(c["balance_J"] + 0.25)
    assert closure(crushed)["dissipated_crushing_J"] == pytest.approx(0.25)
    fig = plot_energy_books(crushed.assign(volumetric_strain=[0, 1, 0.8, 0.6]))
    assert len(fig.axes[0].lines) == len(BOOK_COLUMNS) + 2


# ------------------------------------------------------------------ books of a cell (slow)

BINS = {"youngs_modulus": 2, "friction": 2}
SIGMA_C = 5.0e6  # Pa, confinement of the cell the paths start from


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin, periodic_scene):
    """200 grains confined in a periodic cell to 5 MPa, with the restart of that state."""
    return periodic_confined_restart(tmp_path_factory.mktemp("energy"), eglin, periodic_scene, 200, SIGMA_C, BINS)


def _check_books(hist):
    c = closure(hist)
    # the bound: |W - (stored + kinetic + dissipated)| below 5 % of W, every term on
    # its own route (analysis.energy / dem.paths.EnergyAudit); measured 0.14 % (isotropic), 0.12 % (CTC)
    assert c["work_J"] > 0
    assert c["relative_residual"] < 0.05, c
    # the books are not closed by one term alone: stored energy and dissipation both matter
    diss = c["dissipated_cundall_J"] + c["dissipated_viscous_normal_J"] + c["dissipated_tangential_J"]
    assert diss > 0
    # Cundall damping only takes energy out (its sampled power is >= 0 by construction, so
    # the cumulative value never falls)
    assert np.all(np.diff(hist["dissipated_cundall_J"].to_numpy()) >= 0)
    return c


@pytest.mark.slow
def test_energy_books_close_isotropic_cycle(root, eglin, confined, tmp_path):
    """Load 5 -> 10 MPa, unload to 5, reload to 10, every step sampled (about 25 s)."""
    from dem.paths import PeriodicPath

    restart, state = confined
    with PeriodicPath(restart, scene_copy("isotropic"), eglin, state, progress=lambda m: None,
                      energy_every=1) as path:
        result = path.isotropic([10.0e6], unload_levels_Pa=[10.0e6], unload_fraction=0.5)
    hist = result.history
    c = _check_books(hist)
    # an elastic-dominated cycle: most of the work is stored as Hertz energy
    assert c["stored_normal_J"] > 0.5 * c["work_J"]
    # unloading gives work back: the work falls over the unload stage, and by less than the
    # stored energy present at its start
    rec = recovered_energy(hist).iloc[0]
    assert 0 < rec["recovered_work_J"] < rec["stored_start_J"]
    # every tangential term on its own (friction by the Coulomb-limit classification, damping
    # of the sticking contacts, spring energy): measured 1.1 %, held to the 5 %
    assert closure(hist, split_tangential=True)["relative_residual"] < 0.05
    paths = energy_figures(hist, tmp_path)
    assert all(p.stat().st_size > 0 for p in paths)
    # the audit's boundary work (every step) and the one from the records (dem.paths history,
    # 200-step stress averages) are two routes to one quantity: within 2 % (record sampling)
    assert boundary_work(hist)[-1] == pytest.approx(c["work_J"], rel=0.02)


@pytest.mark.slow
def test_energy_books_close_ctc(root, eglin, confined):
    """CTC at 5 MPa to 1 % axial strain, every step sampled (about 25 s)."""
    from dem.paths import PeriodicPath

    restart, state = confined
    with PeriodicPath(restart, scene_copy("ctc"), eglin, state, progress=lambda m: None,
                      energy_every=1) as path:
        result = path.ctc(SIGMA_C, axial_strain=0.01)
    hist = result.history
    shear = hist[hist["stage"] == "shear"]
    c = _check_books(shear)
    # shearing a granular cell dissipates most of its work in the tangential contacts
    assert c["dissipated_tangential_J"] > 0.3 * c["work_J"]
    # friction (power at the Coulomb limit) is part of the tangential contact power
    assert 0 < shear["sliding_work_J"].iloc[-1] - shear["sliding_work_J"].iloc[0]
    # with the tangential dissipation split into friction and damping by classifying the
    # contacts, the books close to 5.5 % here (measured): the classification's error, since
    # LAMMPS does not report which contacts slid.  10 % bounds that measurement; it is not the
    # issue's 5 % (that one is the check above, on the measured tangential power)
    assert closure(shear, split_tangential=True)["relative_residual"] < 0.10


@pytest.mark.slow
def test_energy_books_close_with_crushing(root, eglin, confined):
    """Isotropic crushing from 5 to 60 MPa, every step sampled (about 20 s): 15 grains break
    into 64 fragments in 7 replacements (d_min 0.2 mm instead of the scene's 0.1 mm keeps the
    fragment count and the run small), and the books close with the crushing term."""
    from dem.paths import PeriodicPath

    restart, state = confined
    scene = scene_copy("isotropic_crushing")
    scene["crushing"]["d_min"] = 0.2e-3
    with PeriodicPath(restart, scene, eglin, state, seed=4, progress=lambda m: None, energy_every=1) as path:
        result = path.isotropic([60.0e6], [])
        replacements = path.audit.replacements
    hist = result.history
    assert hist["n_broken"].iloc[-1] > 0 and replacements > 0
    assert abs(hist["mass_closure"].iloc[-1]) < 1e-9  # the mass books close through every replacement
    c = _check_books(hist)  # the 5 %, every term on its own route; measured 0.50 %
    # the crushing term is measured (the drop of elastic and kinetic energy across each
    # replacement), positive, and needed: measured 6.0 % of the work, twelve times the
    # residual, so the books without it would miss the bound
    assert c["dissipated_crushing_J"] > 0
    assert c["dissipated_crushing_J"] > 5 * abs(c["residual_J"])
    assert c["relative_residual"] + c["dissipated_crushing_J"] / c["work_J"] > 0.05
    # almost all of it is the broken grains' contact energy (their kinetic energy at
    # quasi-static rates is ~1e-6 of it)
    parts = hist[["crushing_stored_removed_J", "crushing_kinetic_removed_J"]].iloc[-1]
    assert parts.sum() == pytest.approx(c["dissipated_crushing_J"], rel=1e-12)
    assert abs(parts["crushing_kinetic_removed_J"]) < 1e-3 * parts["crushing_stored_removed_J"]
    # it changes only where grains were replaced
    broke = np.diff(hist["n_broken"].to_numpy()) > 0
    jumps = np.diff(hist["dissipated_crushing_J"].to_numpy()) != 0
    assert np.all(broke[jumps])


def test_energy_audit_refuses_bad_settings(root, eglin):
    from dem.paths import PeriodicPath

    # refused before LAMMPS starts: no restart file is read
    state = {"id": np.arange(1, 3), "radius": np.full(2, 1e-4), "type_youngs_modulus": np.array([1e10]),
             "type_friction": np.array([0.5])}
    for bad in (0, 2.5):
        with pytest.raises(ValueError, match="energy_every"):
            PeriodicPath("missing.restart", scene_copy("isotropic"), eglin, state,
                         progress=lambda m: None, energy_every=bad)
    rolling = scene_copy("isotropic")
    rolling["effects"] = list(rolling["effects"]) + ["rolling"]
    with pytest.raises(ValueError, match="rolling"):
        PeriodicPath("missing.restart", rolling, eglin, state, progress=lambda m: None, energy_every=1)
