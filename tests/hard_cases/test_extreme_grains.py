"""Hard cases of the confinement: extreme size ratio, friction and stiffness contrast.

Each case confines a small periodic cell to 1 MPa and must end at the target with no lost
grain, finite state arrays, bounded kinetic energy and overlaps far below a radius, with the
time step dem.engine promises (Rayleigh time of the stiffest grain on the mass-scaling radius
times numerics.dt_safety) recomputed from the radii and the material.
"""
import numpy as np
import pytest

from dem.confine import confine

BINS = {"youngs_modulus": 2, "friction": 2}
SIGMA_C = 1.0e6


def _grains(rng, n, diameter, youngs, angle):
    return {"diameter": np.asarray(diameter, float), "youngs_modulus": np.broadcast_to(youngs, (n,)).astype(float),
            "friction_angle_deg": np.broadcast_to(angle, (n,)).astype(float), "survival_draw": rng.uniform(size=n)}


def _rayleigh_speed_ratio(nu):
    """c_R / c_s from the exact Rayleigh equation xi^6 - 8 xi^4 + (24 - 16 k) xi^2 + 16 (k - 1) = 0,
    k = c_s^2 / c_p^2 = (1 - 2 nu) / (2 (1 - nu)): the one root in (0, 1)."""
    k = (1 - 2 * nu) / (2 * (1 - nu))
    roots = np.roots([1, 0, -8, 0, 24 - 16 * k, 0, 16 * (k - 1)])
    (xi,) = [z.real for z in roots if abs(z.imag) < 1e-12 and 0 < z.real < 1]
    return xi


def _check_time_step(result, diameter, youngs_max, material, scene):
    """The time step the module promises: dt_safety times the Rayleigh time pi R / c_R of the
    stiffest material on the mass-scaling radius R_q (the numerics.mass_scaling_quantile
    quantile of the radii: smaller grains get density rho (R_q/R)^2, so their Rayleigh time is
    that of R_q).  Computed here from the exact Rayleigh wave speed; the code's linear fit
    0.1631 nu + 0.8766 is within 0.3 % of it for 0 <= nu <= 0.5, hence rel=5e-3."""
    n = scene["numerics"]
    radii = 0.5 * np.asarray(diameter, float)
    r_q = np.quantile(radii, n["mass_scaling_quantile"])
    nu, rho = material.poisson_ratio, material.density
    c_s = np.sqrt(youngs_max / (2 * (1 + nu)) / rho)
    dt = n["dt_safety"] * np.pi * r_q / (_rayleigh_speed_ratio(nu) * c_s)
    s = result.summary
    assert s["time_step_s"] == pytest.approx(dt, rel=5e-3)
    # the scaling is what sets it: without it the smallest grain would need a step r_q/r_min shorter
    assert r_q / radii.min() > 1.0
    # and its added mass, from the scaled densities: sum (rho_i - rho) R^3 / sum rho R^3
    rho_i = rho * np.maximum(1.0, (r_q / radii) ** 2)
    added = np.sum((rho_i - rho) * radii**3) / np.sum(rho * radii**3)
    assert s["added_mass_fraction"] == pytest.approx(added, rel=1e-9)


def _check(result, n):
    s, a = result.summary, result.arrays
    assert s["lost_atoms"] == 0 and len(a["radius"]) == n
    for key in ("position", "velocity", "angular_velocity", "radius"):
        assert np.isfinite(a[key]).all(), key
    assert abs(s["mean_stress_Pa"] - SIGMA_C) / SIGMA_C < 0.01
    # bounded kinetic energy at the end: far below the elastic work scale p V
    volume = float(np.prod(a["box"][:, 1] - a["box"][:, 0]))
    assert result.history[-1]["kinetic_energy_J"] < 1e-3 * SIGMA_C * volume
    # no grain pair overlapping a sizeable part of the smaller radius (minimum image): soft
    # grains at 1 MPa reach about a tenth of the smaller radius under the load of a larger
    # neighbour; an unstable integration pushes grains through each other (overlap ~ radius)
    x, r = a["position"], a["radius"]
    box = a["box"][:, 1] - a["box"][:, 0]
    d = x[:, None, :] - x[None, :, :]
    d -= box * np.round(d / box)
    dist = np.linalg.norm(d, axis=2) + np.eye(len(r)) * 1e9
    overlap = (r[:, None] + r[None, :] - dist) / np.minimum(r[:, None], r[None, :])
    assert overlap.max() < 0.25


@pytest.mark.slow
def test_size_ratio_one_to_fifty(eglin, periodic_scene):
    rng = np.random.default_rng(3)
    n = 300
    # log-uniform diameters from 0.02 mm to 1 mm, both ends present: size ratio 1:50
    d = np.exp(rng.uniform(np.log(0.02e-3), np.log(1.0e-3), n))
    d[0], d[1] = 0.02e-3, 1.0e-3
    result = confine(_grains(rng, n, d, 95.9e9, 19.1), eglin, periodic_scene, SIGMA_C, BINS, seed=1,
                     workdir=_tmp(), progress=lambda m: None)
    _check(result, n)
    # the time step follows the mass-scaled small grains, not the big ones
    _check_time_step(result, d, 95.9e9, eglin, periodic_scene)


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.01, 1.0, 44.0])
def test_near_zero_and_very_high_friction(eglin, periodic_scene, angle):
    rng = np.random.default_rng(4)
    n = 150
    d = eglin.diameter.sample(rng, n)
    result = confine(_grains(rng, n, d, 95.9e9, angle), eglin, periodic_scene, SIGMA_C, BINS, seed=2,
                     workdir=_tmp(), progress=lambda m: None)
    _check(result, n)
    _check_time_step(result, d, 95.9e9, eglin, periodic_scene)


@pytest.mark.slow
def test_stiffness_contrast_hundred_to_one(eglin, periodic_scene):
    rng = np.random.default_rng(5)
    n = 150
    d = eglin.diameter.sample(rng, n)
    youngs = rng.permutation(np.repeat([95.9e9, 0.959e9], n // 2))  # two equal-count bins, each pure
    result = confine(_grains(rng, n, d, youngs, 19.1), eglin, periodic_scene, SIGMA_C, BINS, seed=3,
                     workdir=_tmp(), progress=lambda m: None)
    _check(result, n)
    assert result.arrays["type_youngs_modulus"].max() / result.arrays["type_youngs_modulus"].min() == pytest.approx(100)
    # the stiffer material sets the step
    _check_time_step(result, d, 95.9e9, eglin, periodic_scene)


def _tmp():
    import tempfile
    return tempfile.mkdtemp(prefix="hard_case_")
