"""The engine emits LAMMPS commands only for the effects a scene lists."""
import numpy as np
import pytest

from dem.engine import AtomTypes, check_effects, rayleigh_time_step, setup_commands

TYPES = AtomTypes(np.array([9e10, 1e11]), np.array([0.3, 0.4]), 0.17, 0.5)
BOUNDS = np.array([[0.0, 1e-2]] * 3)
NUMERICS = {"damping": 0.3}


def emitted(boundary, effects, **kw):
    return "\n".join(setup_commands(boundary, BOUNDS, "x.data", TYPES, effects, NUMERICS, 1e-9, 1e-4, **kw))


def test_every_type_pair_has_explicit_coefficients():
    lines = [l for l in emitted("periodic", ["friction"]).splitlines() if l.startswith("pair_coeff")]
    pairs = {tuple(l.split()[1:3]) for l in lines}
    assert pairs == {("1", "1"), ("1", "2"), ("2", "2")}
    assert all("hertz/material" in l and "coeff_restitution" in l for l in lines)


def test_effects_switch_their_commands():
    plain = emitted("periodic", [])
    assert "mindlin" not in plain and "damping/cundall" not in plain and "rolling" not in plain
    assert "dmt" not in plain and "wall/gran" not in plain
    assert "crush" not in plain and "fix external" not in plain and "stress/atom" not in plain
    assert "mindlin" in emitted("periodic", ["friction"])
    assert "damping/cundall" in emitted("periodic", ["cundall_damping"])
    cohesive = emitted("periodic", ["cohesion"], cohesion={"surface_energy": 0.1, "viscoelastic_damping": 1e3})
    assert "dmt" in cohesive and "damping viscoelastic" in cohesive and "coeff_restitution" not in cohesive
    rolling = {"stiffness": 1e3, "damping": 0.1, "friction": 0.1}
    assert "rolling sds" in emitted("periodic", ["friction", "rolling"], rolling=rolling)


def test_walls_only_for_wall_boundary_and_periodic_flags():
    walls = emitted("walls", ["friction"])
    assert walls.count("wall/gran") == 3 and "boundary m m m" in walls
    periodic = emitted("periodic", ["friction"])
    assert "wall/gran" not in periodic and "boundary p p p" in periodic
    # Cundall damping is defined after the walls so that it sees wall forces
    lines = emitted("walls", ["cundall_damping"]).splitlines()
    assert max(i for i, l in enumerate(lines) if "wall/gran" in l) < [i for i, l in enumerate(lines)
                                                                     if "damping/cundall" in l][0]


@pytest.mark.parametrize("effects, message", [
    (["friction", "sparkles"], "unknown effect"),
    (["rolling"], "needs 'friction'"),
    (["friction", "friction"], "duplicate"),
])
def test_contradictory_or_unknown_effects_are_refused(effects, message):
    with pytest.raises(ValueError, match=message) as err:
        check_effects(effects, "periodic")
    assert "effects" in str(err.value)


def test_crushing_refused_with_internal_compaction():
    with pytest.raises(ValueError, match="crushing"):
        check_effects(["crushing"], "walls")


def test_rayleigh_time_step_closed_form():
    # R = 1e-4 m, rho = 2720, E = 95.9 GPa, nu = 0.17: T_R = pi R sqrt(rho/G)/(0.1631 nu + 0.8766)
    g = 95.9e9 / (2 * 1.17)
    expected = np.pi * 1e-4 * np.sqrt(2720 / g) / (0.1631 * 0.17 + 0.8766)
    assert rayleigh_time_step(1e-4, 2720, 95.9e9, 0.17, 1.0) == pytest.approx(expected, rel=1e-12)
    assert rayleigh_time_step(1e-4, 2720, 95.9e9, 0.17, 0.2) == pytest.approx(0.2 * expected, rel=1e-12)
