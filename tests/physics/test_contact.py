"""Two-grain contact physics of the emitted pair model against closed-form answers, for both
contact laws (dem.contact: Hertz-Mindlin and the linear Cundall-Strack springs)."""
import math

import numpy as np
import pytest

from dem.boundary import for_scene
from dem.contact import contact_model
from dem.engine import AtomTypes, Engine, setup_commands, write_data_file

DENSITY = 2720.0
NU = 0.17
#: the scene's contact block of each law (linear: springs of the Hertz-Mindlin contact at
#: R_ref = 0.2 mm, delta_ref / R_ref = 1e-3)
LAWS = {"hertz": None, "linear": {"normal": "linear", "reference_radius_m": 2.0e-4, "reference_overlap": 1.0e-3}}


def _two_grain_engine(tmp_path, radii, youngs, gap, velocities=None, restitution=0.5, effects=("friction",),
                      law="hertz"):
    """Two grains on the x axis, surface gap ``gap`` (negative = overlap), each its own type,
    with the pair model of contact law ``law`` (a key of LAWS)."""
    types = AtomTypes(np.asarray(youngs, float), np.array([0.35, 0.35]), NU, restitution)
    scene = {"effects": list(effects), **({"contact": LAWS[law]} if LAWS[law] else {})}
    x1 = 0.01 + radii[0] + radii[1] + gap
    pos = np.array([[0.01, 0.02, 0.02], [x1, 0.02, 0.02]])
    bounds = np.array([[0.0, 0.04]] * 3)
    data = tmp_path / "two.data"
    write_data_file(data, pos, np.asarray(radii, float), np.array([1, 2]), DENSITY, bounds, 2)
    engine = Engine(str(tmp_path / "log.lammps"))
    cmds = setup_commands(for_scene({"boundary": "kubc"}), bounds, str(data), types, effects, {"damping": 0.0}, 1e-9, 1e-4,
                          contact=contact_model(scene, types))
    engine.run_commands(cmds)
    if velocities is not None:
        for i, v in enumerate(velocities):
            engine.command(f"group g{i} id {i + 1}")
            engine.command(f"velocity g{i} set {v:.10g} 0 0")
    return engine


@pytest.mark.parametrize("overlap", [1e-7, 1e-6, 4e-6])
def test_hertz_normal_force_two_unequal_grains(tmp_path, overlap):
    """F = 4/3 E* sqrt(R*) delta^1.5 with 1/E* = (1-nu^2)/E1 + (1-nu^2)/E2, 1/R* = 1/R1 + 1/R2.

    Tolerance 0.5 % (the issue's): the force is evaluated at rest, so only the elastic
    Hertz term acts; any error in the type-pair modulus mixing shows up as a constant offset.
    """
    radii, youngs = (2.0e-4, 1.2e-4), (95.9e9, 60.0e9)
    with _two_grain_engine(tmp_path, radii, youngs, -overlap) as engine:
        engine.run(0)
        force = engine.gather("f", 3)
    e_star = 1.0 / ((1 - NU**2) / youngs[0] + (1 - NU**2) / youngs[1])
    r_star = radii[0] * radii[1] / (radii[0] + radii[1])
    expected = 4.0 / 3.0 * e_star * math.sqrt(r_star) * overlap**1.5
    assert force[1, 0] == pytest.approx(expected, rel=5e-3)
    assert force[0, 0] == pytest.approx(-expected, rel=5e-3)  # Newton's third law


@pytest.mark.parametrize("overlap", [1e-7, 1e-6, 4e-6])
def test_linear_normal_force_two_unequal_grains(tmp_path, overlap):
    """F = k_n delta with k_n = 2 E* a_ref, a_ref = sqrt(R_ref delta_ref) (the Hertz-Mindlin
    tangent stiffness of the pair at the reference state), 1/E* = (1-nu^2)/E1 + (1-nu^2)/E2.

    Tolerance 1e-8: the linear law is exact, so the only error is the 10 significant digits
    with which k_n is written into the pair coefficients (and the positions' rounding, 1e-17 m
    against overlaps of 1e-7 m); the force is read at rest (no damping term).
    """
    radii, youngs = (2.0e-4, 1.2e-4), (95.9e9, 60.0e9)
    with _two_grain_engine(tmp_path, radii, youngs, -overlap, law="linear") as engine:
        engine.run(0)
        force = engine.gather("f", 3)
    e_star = 1.0 / ((1 - NU**2) / youngs[0] + (1 - NU**2) / youngs[1])
    block = LAWS["linear"]
    k_n = 2.0 * e_star * math.sqrt(block["reference_radius_m"] * block["reference_overlap"]
                                   * block["reference_radius_m"])
    assert force[1, 0] == pytest.approx(k_n * overlap, rel=1e-8)
    assert force[0, 0] == pytest.approx(-k_n * overlap, rel=1e-8)  # Newton's third law


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("restitution", [0.3, 0.5, 0.9])
def test_binary_collision_restitution(tmp_path, restitution, law):
    """Head-on collision of two equal grains: rebound / approach relative speed = e within 2 %
    (the time integration of a contact resolved by thousands of steps; both laws' damping is
    restitution-based, exact in closed form for the linear spring-dashpot)."""
    radius = 2.0e-4
    v0 = 0.5  # m/s each, approach speed 1 m/s
    with _two_grain_engine(tmp_path, (radius, radius), (95.9e9, 95.9e9), 1e-6, velocities=(v0, -v0),
                           restitution=restitution, law=law) as engine:
        engine.command("timestep 2e-10")
        # 8 us: the Hertz contact lasts about 1 us at this speed, the linear one
        # pi sqrt(m*/k_n) = 0.85 us (k_n = 6.2e5 N/m, m* = 4.6e-8 kg) at any speed
        engine.run(40000)
        v = engine.gather("v", 3)
        x = engine.gather("x", 3)
    assert x[1, 0] - x[0, 0] > 2 * radius, "grains must have separated"
    ratio = (v[1, 0] - v[0, 0]) / (2 * v0)
    assert ratio == pytest.approx(restitution, rel=0.02)
