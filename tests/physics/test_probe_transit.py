"""Probe length from the window's wave-transit time (dem.probes.probe_schedule).

* The effective-medium P-wave speed against the contact-level route it stands for: the Hertz
  stiffness of the mean contact force that carries p, summed affinely.
* The schedule: at least the scene's step counts, and at least the scene's transit counts of
  t_transit = V^(1/3) / c_p when they are longer.
* Convergence in the step count on a small confined packing: the secant moduli of the probe
  sets at the transit-based count and at twice it agree within the error the equilibrium
  tolerance leaves in a probe (the tolerance below).
"""
import copy
import dataclasses
import json
import math

import numpy as np
import pytest

from conftest import scene_copy, subc_confined_restart
from dem.probes import (effective_medium_p_wave_speed, probe_schedule, restart_start, run_probes,
                        settle_confined)

BINS = {"youngs_modulus": 3, "friction": 3}
SIGMA_C = 5.0e6  # Pa
N_GRAINS = 150


def test_p_wave_speed_is_the_contact_level_affine_estimate():
    """Equal spheres (radius R, Hertz modulus E*): the mean contact force f carrying p
    (p = Z (1 - phi) f / (4 pi R^2)) has the Hertz stiffness k = 2 E* sqrt(R* delta), R* = R / 2,
    f = (4/3) E* sqrt(R*) delta^1.5; the affine sum gives K = Z (1 - phi) k / (6 pi R) and
    Mindlin's G / K = 3 (5 - 4 nu) / (5 (2 - nu)).  The closed form must agree to rounding
    (1e-12), and c_p must grow as p^(1/6) (K ~ p^(1/3))."""
    R, e_star, nu, rho, Z, solid, p = 2.0e-4, 50.0e9, 0.17, 2650.0, 4.2, 0.6, 5.0e6
    f = p * 4.0 * math.pi * R ** 2 / (Z * solid)
    r_star = R / 2.0
    delta = (f / (4.0 / 3.0 * e_star * math.sqrt(r_star))) ** (2.0 / 3.0)
    bulk = Z * solid * 2.0 * e_star * math.sqrt(r_star * delta) / (6.0 * math.pi * R)
    shear = 3.0 * (5.0 - 4.0 * nu) / (5.0 * (2.0 - nu)) * bulk
    expected = math.sqrt((bulk + 4.0 * shear / 3.0) / (rho * solid))
    got = effective_medium_p_wave_speed(p, rho, solid, Z, e_star, nu)
    assert got == pytest.approx(expected, rel=1e-12)
    assert effective_medium_p_wave_speed(64.0 * p, rho, solid, Z, e_star, nu) == pytest.approx(2.0 * got, rel=1e-12)
    with pytest.raises(ValueError, match="coordination"):
        effective_medium_p_wave_speed(p, rho, solid, 0.0, e_star, nu)


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin):
    """(restart, types) of N_GRAINS Eglin grains SUBC-confined at SIGMA_C, and its settled restart."""
    work = tmp_path_factory.mktemp("probe_transit")
    restart, types = subc_confined_restart(work, eglin, N_GRAINS, SIGMA_C, BINS, seed=5)
    settled = work / "settled.restart"
    # settled to the SUBC scene's tolerance: a small aggregate under SUBC does not reach the KUBC
    # scene's 5e-3 (rattlers, inputs/scenes/subc_probe.yaml)
    _, virial = settle_confined(restart, scene_copy("subc_probe"), SIGMA_C, eglin.density, str(settled),
                                progress=lambda m: None, types=types)
    return str(settled), types, virial


def test_schedule_takes_the_longer_of_steps_and_transits(confined, eglin):
    """The scene's step counts rule a small window; transit counts large enough to exceed them
    give ceil(transits x t_transit / dt) steps, t_transit = V^(1/3) / c_p."""
    settled, types, _ = confined
    scene = scene_copy("kubc_probe")
    with restart_start(settled, scene, SIGMA_C, eglin.density, progress=lambda m: None, types=types)() as run:
        base = probe_schedule(run, 5e-5, SIGMA_C, eglin.density)
        assert (base.ramp, base.hold) == (scene["numerics"]["probe_ramp_steps"], scene["numerics"]["probe_hold_steps"])
        assert base.transit_time == pytest.approx(np.cbrt(run.volume()) / base.p_wave_speed, rel=1e-12)
        per_transit = base.transit_time / base.time_step
        # 150 grains: ~130 steps per transit, so 5 and 20 transits exceed 200 and 1000 steps
        run.scene = dataclasses.replace(run.scene, numerics=dataclasses.replace(
            run.scene.numerics, probe_ramp_transits=5.0, probe_hold_transits=20.0))
        long = probe_schedule(run, 5e-5, SIGMA_C, eglin.density)
        assert (long.ramp, long.hold) == (math.ceil(5.0 * per_transit), math.ceil(20.0 * per_transit))
        assert long.ramp > base.ramp and long.hold > base.hold


# ten times the scenes' strain: the tolerance below falls as 1 / probe_strain, and 1e-3 is still a
# small increment (check_probe_scene allows up to 1e-2); the steps to test are the scenes'
PROBE_STRAIN = 1.0e-3


def _probe_scene(name, factor):
    scene = copy.deepcopy(scene_copy(name))
    n = scene["numerics"]
    n["probe_strain"] = PROBE_STRAIN
    for key in ("probe_ramp_steps", "probe_hold_steps", "probe_ramp_transits", "probe_hold_transits"):
        n[key] = factor * n[key]
    return scene


def test_moduli_converged_in_the_probe_step_count(confined, eglin):
    """Secant E, G, K of both probe sets at the transit-based count and at twice it.

    Tolerance: each probe state is an equilibrium to the scene's unbalanced-force ratio u (KUBC
    5e-3, SUBC 1e-2), so a measured stress (KUBC) or the stress the strain still has to creep
    under (SUBC) is uncertain by about u sigma_c, and a secant spans two such states: relative
    to the probe's stress increment d_sigma the modulus is uncertain by 2 u sigma_c / d_sigma at
    each length, hence 4 u sigma_c / d_sigma for the difference of two lengths.  d_sigma is
    M_kubc eps_p for E and G and 3 K_kubc eps_p for K, under both boundaries (SUBC increments
    are sized by the KUBC secant moduli, dem.probes).  A probe too short to be quasi-static at
    the base length (ramp faster than the window follows, hold ending before the wave crossed)
    moves the moduli beyond that: measured at the ramp's end (no hold, no equilibrium), this
    packing's SUBC E and K changed by 17 % and 10 % between the two lengths (allowed 8 %, 6 %).
    """
    settled, types, virial = confined
    scenes = {f: [_probe_scene("kubc_probe", f), _probe_scene("subc_probe", f)] for f in (1, 2)}
    got = {}
    for factor, sc in scenes.items():
        rows, _ = run_probes(settled, sc, SIGMA_C, eglin.density, progress=lambda m: None, settle=False, types=types,
                             restart_virial=virial)
        got[factor] = {(r["boundary"], m): r[f"{m}_Pa"] for r in rows if r["modulus_kind"] == "secant" for m in "EGK"}
        # the hold is the scene's (150 grains: ~130 steps per transit); the ramp may be the
        # inertial-number bound's (dem.probes.ramp_steps), the same at both lengths
        for r in rows:
            assert r["probe_hold_steps"] == 1000 * factor and r["probe_ramp_steps"] >= 200 * factor
    eps = PROBE_STRAIN
    tol = {b: s["equilibrium"]["unbalanced_force_tolerance"] for b, s in zip(("kubc", "subc"), scenes[1])}
    report = {}
    for (boundary, m), base in got[1].items():
        increment = (3.0 if m == "K" else 1.0) * got[1][("kubc", m)] * eps
        allowed = 4.0 * tol[boundary] * SIGMA_C / increment
        change = abs(got[2][(boundary, m)] - base) / abs(base)
        report[f"{boundary} {m}"] = (round(change, 4), round(allowed, 4))
    bad = {k: v for k, v in report.items() if v[0] > v[1]}
    assert not bad, f"moduli changed beyond the equilibrium error when the probe doubled: {json.dumps(report)}"
