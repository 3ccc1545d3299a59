"""Micro-boundary coupling (dem.boundary.micro) without LAMMPS: the surface-update rule, and the
boundary a scene asks for (fields boundary and boundary_settings, their refusals, the alpha default)."""
import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from dem.boundary.alpha import DEFAULT_ALPHA_RADIUS_FACTOR, default_alpha
from dem.boundary.micro import BoundaryCoupling, boundary_settings, coupling_commands
from dem.config import ConfigError, load_config, read_yaml


def _coupling(skin, floor):
    c = BoundaryCoupling(engine=None, kind="subc", skin=skin, skin_mean_floor=floor)
    c.caps = object()  # any surface: the rule only compares positions
    return c


def test_skin_rule_counts_fines_at_the_mean_radius():
    """skin 0.1, radii 0.2 / 1 / 2 (mean ~1.07): a fine moving 0.05 (a quarter of its radius,
    under 0.1 rbar) triggers only with its own radius as the length; a large grain moving 0.15
    (under 0.1 x 2) never triggers; anything past 0.1 rbar on a small grain always does."""
    radii = np.array([0.2, 1.0, 2.0])
    x0 = np.zeros((3, 3))
    for floor, fine_triggers in ((True, False), (False, True)):
        c = _coupling(0.1, floor)
        c._x_last = x0.copy()
        assert c.needs_update(x0 + [[0.05, 0, 0], [0, 0, 0], [0, 0, 0]], radii, 1) is fine_triggers
        assert not c.needs_update(x0 + [[0, 0, 0], [0, 0, 0], [0, 0.15, 0]], radii, 1)
        assert c.needs_update(x0 + [[0, 0, 0.11], [0, 0, 0], [0, 0, 0]], radii, 1)


def test_every_and_grain_count_force_an_update():
    c = _coupling(0.1, True)
    c.every = 100
    radii = np.ones(4)
    c._x_last = np.zeros((4, 3))
    assert not c.needs_update(np.zeros((4, 3)), radii, 99)
    assert c.needs_update(np.zeros((4, 3)), radii, 100)
    assert c.needs_update(np.zeros((5, 3)), np.ones(5), 1)  # grains added (crushing): new surface


# -- the micro-boundary a scene asks for (scene fields boundary, boundary_settings) -------------

ROOT = Path(__file__).resolve().parents[2]
OEDOMETRIC = ROOT / "inputs/scenes/mubc_oedometric.yaml"


def _scene_file(tmp_path, edit):
    data = read_yaml(OEDOMETRIC)
    edit(data)
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("edit, field, reason", [
    (lambda d: d.pop("boundary_settings"), "(top level)", "needs boundary_settings.kinematic_axes"),
    (lambda d: d["boundary_settings"].pop("kinematic_axes"), "boundary_settings", "one or two of x, y, z"),
    (lambda d: d["boundary_settings"].update(kinematic_axes=[]), "boundary_settings.kinematic_axes",
     "none is boundary subc"),
    (lambda d: d["boundary_settings"].update(kinematic_axes=["x", "y", "z"]), "boundary_settings.kinematic_axes",
     "all three are kubc"),
    (lambda d: d.update(boundary="subc"), "boundary_settings.kinematic_axes", "mubc only"),
    (lambda d: d["boundary_settings"].update(kinematic_axes=["x", "w"]), "boundary_settings.kinematic_axes.1",
     "allowed: ['x', 'y', 'z']"),
    (lambda d: d["boundary_settings"].update(alpha_radius_factor=0.0), "boundary_settings.alpha_radius_factor",
     "minimum"),
])
def test_a_scene_file_with_bad_boundary_settings_is_refused_naming_file_and_field(tmp_path, edit, field, reason):
    path = _scene_file(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_config(path, "scene")
    message = str(info.value)
    assert str(path) in message and f"field '{field}'" in message and reason in message, message


def test_the_oedometric_scene_holds_x_and_y_and_loads_z():
    s = boundary_settings(load_config(OEDOMETRIC, "scene"))
    assert (s.kind, s.kinematic_axes) == ("mubc", (True, True, False))
    # the kinematic directions reach LAMMPS: setforce zeroes x and y, z keeps the traction
    assert "fix boundary_kinematic boundary_grains setforce 0.0 0.0 NULL" in coupling_commands(s.kind, s.kinematic_axes)


def test_scenes_built_in_code_get_the_schema_defaults_and_the_same_refusals():
    scene = {"name": "code", "boundary": "subc"}
    s = boundary_settings(scene)
    assert s.kinematic_axes == (False, False, False) and s.alpha_radius_factor == DEFAULT_ALPHA_RADIUS_FACTOR
    assert boundary_settings(dict(scene, boundary="kubc")).kinematic_axes == (True, True, True)
    for bad, field in ((dict(scene, boundary="mubc"), "boundary_settings.kinematic_axes"),
                       (dict(scene, boundary="mubc", boundary_settings={"kinematic_axes": ["x", "y", "z"]}),
                        "boundary_settings.kinematic_axes"),
                       (dict(scene, boundary_settings={"kinematic_axes": ["z"]}), "boundary_settings.kinematic_axes"),
                       (dict(scene, boundary="walls"), "boundary")):
        with pytest.raises(ValueError, match=f"scene 'code' field '{field}'"):
            boundary_settings(copy.deepcopy(bad))
    with pytest.raises(ValueError, match="boundary 'subc' for pure traction"):
        coupling_commands("mubc", (False, False, False))
    with pytest.raises(ValueError, match="boundary 'kubc'"):
        coupling_commands("mubc", (True, True, True))


def test_the_default_alpha_lives_in_the_scene_schema():
    """dem.boundary.alpha's default probe is the schema default of the scene field (one home)."""
    schema = read_yaml(ROOT / "workflow/schemas/scene.schema.yaml")
    factor = schema["properties"]["boundary_settings"]["properties"]["alpha_radius_factor"]["default"]
    assert DEFAULT_ALPHA_RADIUS_FACTOR == factor
    r = np.array([1.0, 2.0, 3.0])
    assert default_alpha(r) == pytest.approx((factor * 2.0) ** 2, rel=1e-15, abs=0.0)


def test_surface_sent_to_the_other_ranks_is_the_computed_one():
    """The buffer rank 0 broadcasts at an update gives back every field of the surface exactly
    (grain indices as doubles, exact below 2^53), whatever the fields' lengths."""
    from dem.boundary.alpha import alpha_caps
    from dem.boundary.micro import SENT_CAPS_FIELDS, caps_from_floats, caps_to_floats

    rng = np.random.default_rng(2)
    x = rng.uniform(0.0, 5e-3, (400, 3))
    caps = alpha_caps(x, rng.uniform(0.3e-3, 0.6e-3, 400))
    back = caps_from_floats(caps_to_floats(caps))
    for name, (kind, width) in SENT_CAPS_FIELDS.items():
        got, want = getattr(back, name), getattr(caps, name)
        if width is None:
            assert got == want and type(got) is kind, name
        else:
            assert got.dtype == np.dtype(kind) and np.array_equal(got, want), name
