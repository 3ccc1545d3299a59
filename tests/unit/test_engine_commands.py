"""The engine emits LAMMPS commands only for the effects a scene lists."""
import numpy as np
import pytest

from dem.boundary import Periodic, Walls, for_scene
from dem.engine import AtomTypes, check_effects, rayleigh_time_step, setup_commands

TYPES = AtomTypes(np.array([9e10, 1e11]), np.array([0.3, 0.4]), 0.17, 0.5)
BOUNDS = np.array([[0.0, 1e-2]] * 3)
NUMERICS = {"damping": 0.3}


def emitted(boundary, effects, **kw):
    """The set-up commands of a scene with boundary ``boundary`` (its name) and ``effects``."""
    return "\n".join(setup_commands(for_scene({"boundary": boundary}), BOUNDS, "x.data", TYPES, effects, NUMERICS,
                                    1e-9, 1e-4, **kw))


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
        check_effects(effects, Periodic())
    assert "effects" in str(err.value)


def test_crushing_refused_with_internal_compaction():
    with pytest.raises(ValueError, match="crushing"):
        check_effects(["crushing"], Walls())


def test_rayleigh_time_step_closed_form():
    # R = 1e-4 m, rho = 2720, E = 95.9 GPa, nu = 0.17: T_R = pi R sqrt(rho/G)/(0.1631 nu + 0.8766)
    g = 95.9e9 / (2 * 1.17)
    expected = np.pi * 1e-4 * np.sqrt(2720 / g) / (0.1631 * 0.17 + 0.8766)
    assert rayleigh_time_step(1e-4, 2720, 95.9e9, 0.17, 1.0) == pytest.approx(expected, rel=1e-12)
    assert rayleigh_time_step(1e-4, 2720, 95.9e9, 0.17, 0.2) == pytest.approx(0.2 * expected, rel=1e-12)


# ------------------------------------------------------------------ contact laws

#: setup_commands of main 51b2f25 (before the contact model existed) for two types, walls,
#: friction and Cundall damping: a Hertz scene must emit exactly these, in this order
HERTZ_WALLS_BEFORE = [
    'units si',
    'atom_style sphere 1',
    'boundary m m m',
    'newton off',
    'comm_modify vel yes',
    'atom_modify map array',
    'read_data grains.data',
    'pair_style granular',
    'pair_coeff 1 1 hertz/material 6.1e+10 0.5 0.17 damping coeff_restitution tangential mindlin NULL 1.0 0.3',
    'pair_coeff 1 2 hertz/material 7.456851498e+10 0.5 0.17 damping coeff_restitution tangential mindlin NULL 1.0 0.3',
    'pair_coeff 2 2 hertz/material 9.59e+10 0.5 0.17 damping coeff_restitution tangential mindlin NULL 1.0 0.45',
    'timestep 1.25e-08',
    'neighbor 1e-05 bin',
    'neigh_modify delay 0 every 1 check yes',
    'fix integrate all nve/sphere',
    'fix wall_x all wall/gran granular hertz/material 9.59e+10 0.5 0.17 damping coeff_restitution tangential mindlin NULL 1.0 0.2 xplane 0 0.001 contacts',
    'fix wall_y all wall/gran granular hertz/material 9.59e+10 0.5 0.17 damping coeff_restitution tangential mindlin NULL 1.0 0.2 yplane 0 0.002 contacts',
    'fix wall_z all wall/gran granular hertz/material 9.59e+10 0.5 0.17 damping coeff_restitution tangential mindlin NULL 1.0 0.2 zplane -0.001 0.001 contacts',
    'fix cundall all damping/cundall 0.3 0.3',
    'compute pressure_virial all pressure NULL virial',
    'compute contact_pairs all pair/local force cutoff radius',
    'compute contact_force_mean all reduce ave c_contact_pairs inputs local',
    'compute contacts_atom all contact/atom',
    'compute coordination all reduce ave c_contacts_atom',
    'compute kinetic all ke',
    'thermo 1000',
    'thermo_style custom step atoms ke c_pressure_virial[1] c_pressure_virial[2] c_pressure_virial[3]',
    'thermo_modify lost error norm no',
]
TWO_TYPES = AtomTypes(np.array([6.1e10, 9.59e10]), np.array([0.3, 0.45]), 0.17, 0.5)
WALL_BOUNDS = np.array([[0.0, 1e-3], [0.0, 2e-3], [-1e-3, 1e-3]])
EFFECTS = ("friction", "cundall_damping")
LINEAR = {"normal": "linear", "reference_radius_m": 2.0e-4, "reference_overlap": 1.0e-3}


def walls_scene_commands(contact):
    return setup_commands(for_scene({"boundary": "walls", "wall_friction": 0.2}), WALL_BOUNDS, "grains.data",
                          TWO_TYPES, EFFECTS, NUMERICS, 1.25e-8, 1e-5, contact=contact)


@pytest.mark.parametrize("block", [None, {}, {"normal": "hertz"}])
def test_a_hertz_scene_emits_the_commands_it_did_before(block):
    from dem.contact import contact_model
    scene = {"effects": list(EFFECTS), **({} if block is None else {"contact": block})}
    assert walls_scene_commands(contact_model(scene, TWO_TYPES)) == HERTZ_WALLS_BEFORE
    assert walls_scene_commands(None) == HERTZ_WALLS_BEFORE


def test_a_linear_scene_emits_hooke_springs_for_grains_and_walls():
    from dem.contact import contact_model
    cmds = walls_scene_commands(contact_model({"effects": list(EFFECTS), "contact": LINEAR}, TWO_TYPES))
    springs = [c for c in cmds if c.startswith("pair_coeff") or "wall/gran" in c]
    assert len(springs) == 3 + 3
    assert all(" hooke " in c and "tangential linear_history" in c and "coeff_restitution" in c for c in springs)
    assert not any("hertz" in c or "mindlin" in c for c in cmds)
    # everything else is the Hertz scene's: only the contact law changed
    others = [c for c in cmds if c not in springs]
    assert others == [c for c in HERTZ_WALLS_BEFORE if not (c.startswith("pair_coeff") or "wall/gran" in c)]
    # stiffer grains make stiffer springs (the law keeps the Young's modulus distribution)
    k_n = [float(c.split(" hooke ")[1].split()[0]) for c in springs[:3]]
    assert k_n[0] < k_n[1] < k_n[2]


def test_linear_scene_fields_are_checked():
    from dem.contact import contact_model
    with pytest.raises(ValueError, match="reference_overlap"):
        contact_model({"effects": ["friction"], "contact": {"normal": "linear", "reference_radius_m": 1e-4}},
                      TWO_TYPES)
    with pytest.raises(ValueError, match="contact.normal"):
        contact_model({"effects": ["friction"], "contact": {"normal": "jkr"}}, TWO_TYPES)
    with pytest.raises(ValueError, match="cohesive"):
        contact_model({"effects": ["cohesion"], "contact": LINEAR}, TWO_TYPES)
    with pytest.raises(ValueError, match="mass_scaling_quantile"):
        contact_model({"effects": ["friction"], "contact": LINEAR, "numerics": {"mass_scaling_quantile": 0.1}},
                      TWO_TYPES)


def test_the_scene_schema_knows_the_contact_block():
    from dem.config import ConfigError, validate
    scene = {"name": "s", "boundary": "periodic", "path": "confine", "effects": ["friction"]}
    assert "contact" not in validate(dict(scene), "scene", "test")   # existing scenes stay as they were
    assert validate(dict(scene, contact={}), "scene", "test")["contact"]["normal"] == "hertz"
    assert validate(dict(scene, contact=dict(LINEAR)), "scene", "test")["contact"]["normal"] == "linear"
    with pytest.raises(ConfigError, match="contact"):
        validate(dict(scene, contact={"normal": "spring"}), "scene", "test")


def test_a_restart_issues_the_scenes_contact_law_again():
    """The pair model issued after read_restart is the scene's law: a contact model handed to
    restart_commands as the types (as every restarting run does) gives its springs, and atom
    types alone give the Hertz-Mindlin pairs they always did."""
    from dem.contact import contact_model
    from dem.engine import restart_commands
    linear = contact_model({"effects": list(EFFECTS), "contact": LINEAR}, TWO_TYPES)
    hertz = contact_model({"effects": list(EFFECTS)}, TWO_TYPES)
    args = ("r.restart", Periodic(), EFFECTS, NUMERICS, 1e-5)
    pairs = lambda cmds: [c for c in cmds if c.startswith("pair_coeff")]  # noqa: E731
    assert pairs(restart_commands(*args, types=hertz)) == pairs(restart_commands(*args, types=TWO_TYPES))
    assert pairs(restart_commands(*args, types=TWO_TYPES)) == [c for c in HERTZ_WALLS_BEFORE if c.startswith("pair_coeff")]
    springs = pairs(restart_commands(*args, types=linear))
    assert len(springs) == 3 and all(" hooke " in c and "linear_history" in c for c in springs)
