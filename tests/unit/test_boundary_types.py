"""One type per boundary, one protocol (dem.boundary.base.Boundary), one factory (for_scene)."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from dem.boundary import BOUNDARY_NAMES, MicroBoundary, Periodic, Walls, check_boundary, for_scene
from dem.boundary.micro import coupling_commands
from dem.contact import HertzMindlin
from dem.engine import AtomTypes, restart_commands, setup_commands

ROOT = Path(__file__).resolve().parents[2]
TYPES = AtomTypes(np.array([6.1e10, 9.59e10]), np.array([0.3, 0.45]), 0.17, 0.5)
BOUNDS = np.array([[0.0, 1e-3], [0.0, 2e-3], [-1e-3, 1e-3]])
NUMERICS = {"damping": 0.3}
EFFECTS = ("friction", "cundall_damping")


def test_every_schema_boundary_has_its_type():
    schema = yaml.safe_load((ROOT / "workflow" / "schemas" / "scene.schema.yaml").read_text())
    assert list(BOUNDARY_NAMES) == schema["properties"]["boundary"]["enum"]
    for name in BOUNDARY_NAMES:
        scene = {"name": "s", "boundary": name,
                 "boundary_settings": {"kinematic_axes": ["x", "y"]} if name == "mubc" else {}}
        assert for_scene(scene).name == name


def test_an_unknown_boundary_names_the_scene_and_field():
    with pytest.raises(ValueError, match=r"scene 'box' field 'boundary'.*'ring'"):
        for_scene({"name": "box", "boundary": "ring"})


def test_a_driver_refuses_a_boundary_it_does_not_run_under():
    check_boundary({"name": "cell", "boundary": "periodic"}, Periodic.names, "a periodic-cell probe needs")
    with pytest.raises(ValueError, match=r"scene 'box' field 'boundary': probes need 'kubc' or 'subc', got 'walls'"):
        check_boundary({"name": "box", "boundary": "walls"}, ("kubc", "subc"), "probes need")


def test_flags_a_restart_can_continue_under():
    # a walled box's restart continues under a micro-boundary: LAMMPS keeps the restart's flags
    assert Periodic().flags == "p p p"
    assert Walls().flags == for_scene({"boundary": "subc"}).flags == "m m m"


def test_only_the_walls_refuse_crushing():
    with pytest.raises(ValueError, match="scene field 'effects'.*'crushing'.*'walls'"):
        Walls().check_effects(("friction", "crushing"))
    for boundary in (Periodic(), for_scene({"boundary": "kubc"})):
        boundary.check_effects(("friction", "crushing"))


def test_the_scene_fields_of_each_boundary_reach_its_type():
    assert for_scene({"boundary": "walls", "wall_friction": 0.2}) == Walls(0.2)
    mubc = for_scene({"name": "oedo", "boundary": "mubc", "boundary_settings": {"kinematic_axes": ["x", "y"]}})
    assert mubc == MicroBoundary("mubc", (True, True, False), 4.0)
    assert mubc.commands(None, None) == coupling_commands("mubc", (True, True, False))


def test_a_restart_installs_the_boundary_as_a_fresh_model_does():
    """After read_restart the boundary's commands come at the place they have in a fresh
    model: after the integrator, before the damping fix (which must see their forces)."""
    for boundary in (Walls(0.2), for_scene({"boundary": "mubc", "boundary_settings": {"kinematic_axes": ["z"]}})):
        fresh = setup_commands(boundary, BOUNDS, "grains.data", TYPES, EFFECTS, NUMERICS, 1e-8, 1e-5)
        again = restart_commands("r.restart", boundary, EFFECTS, NUMERICS, 1e-5, types=TYPES, bounds=BOUNDS)
        installed = boundary.commands(BOUNDS, HertzMindlin(TYPES, EFFECTS))
        assert installed and all(c in fresh and c in again for c in installed)
        for cmds in (fresh, again):
            at = cmds.index(installed[0])
            assert cmds[at - 1] == "fix integrate all nve/sphere"
            assert cmds[at + len(installed)] == "fix cundall all damping/cundall 0.3 0.3"
    assert not any("wall/gran" in c or "boundary_" in c
                   for c in setup_commands(Periodic(), BOUNDS, "g.data", TYPES, EFFECTS, NUMERICS, 1e-8, 1e-5))



def test_a_boundary_name_where_its_object_belongs_is_refused():
    # callers written before boundaries were types pass the name; the builders say so
    with pytest.raises(TypeError, match="boundary object"):
        setup_commands("periodic", BOUNDS, "g.data", TYPES, EFFECTS, NUMERICS, 1e-8, 1e-5)
