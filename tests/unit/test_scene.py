"""dem.scene: the typed scene built once from a validated scene mapping.

The Scene has one field per schema field (no more, no fewer), gives back the mapping it was
built from (so the input fingerprint, the scene hash and the JSON handed to dem.cli are those
of the mapping), never changes the caller's mapping, and every one of its fields is read by
some module of dem or analysis.  A bad type in a scene file is refused naming the file and the
field."""
from __future__ import annotations

import ast
import copy
import dataclasses
from pathlib import Path

import pytest

from dem import health
from dem.config import ConfigError, config_hash, load_config, read_yaml
from dem.provenance import provenance
from dem.run import input_fingerprint, scene_physics
from dem.scene import SCENE_BLOCKS, Scene

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "inputs/scenes").glob("*.yaml"))
SCHEMA = read_yaml(ROOT / "workflow/schemas/scene.schema.yaml")


def _scene_fields() -> set[str]:
    """'<field>' of the scene's top level and '<block>.<field>' of each block."""
    top = {f.name for f in dataclasses.fields(Scene) if f.name not in SCENE_BLOCKS and f.name != "source"}
    return top | {f"{key}.{f.name}" for key, kind in SCENE_BLOCKS.items() for f in dataclasses.fields(kind)}


def _schema_fields() -> set[str]:
    out = set()
    for key, rule in SCHEMA["properties"].items():
        if rule.get("type") == "object":
            out |= {f"{key}.{field}" for field in rule["properties"]}
        else:
            out.add(key)
    return out


def test_the_scene_has_a_field_for_every_schema_field_and_no_other():
    assert _scene_fields() == _schema_fields()


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.name)
def test_a_scene_file_gives_back_its_validated_mapping(path):
    validated = load_config(path, "scene")
    kept = copy.deepcopy(validated)
    scene = Scene.of(validated)
    assert validated == kept  # the caller's mapping is not changed
    assert scene.as_dict() == validated
    # the keys of old work folders and the provenance are those of the mapping
    assert input_fingerprint(scene, 5.0e6, 3) == input_fingerprint(validated, 5.0e6, 3)
    assert input_fingerprint([scene, scene], 1.0) == input_fingerprint([validated, validated], 1.0)
    assert scene_physics(scene) == scene_physics(validated)
    assert provenance({"study": "s", "seed": 1}, scene)["scene_hash"] == config_hash(validated)
    # typed fields: the numbers of the file (defaults filled by dem.config), lists as tuples
    assert scene.numerics.dt_safety == validated["numerics"]["dt_safety"]
    assert scene.effects == tuple(validated["effects"])
    assert scene.boundary_settings.alpha_radius_factor == validated["boundary_settings"]["alpha_radius_factor"]
    assert Scene.of(scene) is scene


def test_a_scene_is_immutable_and_its_copies_are_its_own():
    scene = Scene.of(load_config(ROOT / "inputs/scenes/subc_probe.yaml", "scene"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.numerics.dt_safety = 0.1
    out = scene.as_dict()
    out["numerics"]["dt_safety"] = 0.1
    assert scene.as_dict()["numerics"]["dt_safety"] == scene.numerics.dt_safety != 0.1


def test_a_scene_built_in_code_gets_the_schema_defaults():
    built = {"name": "s", "boundary": "periodic", "path": "confine", "effects": ["friction"],
             "numerics": {"dt_safety": 0.1}}
    scene = Scene.of(built)
    assert built == {"name": "s", "boundary": "periodic", "path": "confine", "effects": ["friction"],
                     "numerics": {"dt_safety": 0.1}}  # nothing filled into the caller's mapping
    default = SCHEMA["properties"]["numerics"]["properties"]["check_interval"]["default"]
    assert scene.numerics.dt_safety == 0.1 and scene.numerics.check_interval == default
    assert scene.crushing is None and scene.contact is None  # optional blocks without defaults
    assert scene.as_dict() == built  # what is serialised: the mapping as given


@pytest.mark.parametrize("where, edit", [
    ("numerics.dt_safty", lambda s: s["numerics"].update(dt_safty=0.1)),
    ("shape", lambda s: s.update(shape="round")),
])
def test_a_scene_built_in_code_with_an_unknown_key_is_refused_naming_it(where, edit):
    scene = {"name": "s", "boundary": "periodic", "path": "confine", "effects": [], "numerics": {}}
    edit(scene)
    with pytest.raises(ValueError, match=f"scene 's'.*unknown key '{where.split('.')[-1]}'"):
        Scene.of(scene)


# a bad type in every block of a scene file (and at the top level)
BAD_TYPES = {
    "numerics.check_interval": ("numerics", "check_interval", "fast", "integer"),
    "numerics.adaptive_damping": ("numerics", "adaptive_damping", "yes please", "boolean"),
    "equilibrium.max_steps": ("equilibrium", "max_steps", 1.5, "integer"),
    "health.max_overlap_ratio": ("health", "max_overlap_ratio", "half", "number"),
    "output.dump_every": ("output", "dump_every", "often", "integer"),
    "path_settings.record_every": ("path_settings", "record_every", "often", "integer"),
    "crushing.d_min": ("crushing", "d_min", "small", "number"),
    "boundary_settings.alpha_radius_factor": ("boundary_settings", "alpha_radius_factor", "four", "number"),
    "wall_friction": (None, "wall_friction", "rough", "number"),
}


@pytest.mark.parametrize("field", sorted(BAD_TYPES))
def test_a_bad_type_in_a_scene_file_is_refused_naming_the_file_and_the_field(tmp_path, field):
    block, key, value, allowed = BAD_TYPES[field]
    scene = read_yaml(ROOT / "inputs/scenes/box_confine.yaml")
    (scene.setdefault(block, {}) if block else scene)[key] = value
    path = tmp_path / "bad_scene.yaml"
    path.write_text(__import__("yaml").safe_dump(scene))
    with pytest.raises(ConfigError) as info:
        load_config(path, "scene")
    message = str(info.value)
    assert message.startswith(f"{path}: field '{field}'") and allowed in message, message


def _attribute_reads() -> set[str]:
    """Names read as attributes (``x.name``) or through getattr with a constant name in every
    module of dem and analysis but dem/scene.py itself (which only builds the fields)."""
    names = set()
    for folder in (ROOT / "workflow/dem", ROOT / "analysis"):
        for path in folder.rglob("*.py"):
            if path == ROOT / "workflow/dem/scene.py":
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Load):
                    names.add(node.attr)
                elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "getattr"
                      and len(node.args) > 1 and isinstance(node.args[1], ast.Constant)):
                    names.add(node.args[1].value)
    return names


def test_every_scene_field_is_read_by_some_module():
    read = _attribute_reads()
    # the run-health limits are read by name (getattr(limits, name)) over the table of limits
    read |= set(health.LIMITS)
    # a scene's description is prose for the people who read the file, not an input of a run
    unread = sorted(f for f in _scene_fields() - {"description"} if f.split(".")[-1] not in read)
    assert not unread, f"scene fields no module of dem or analysis reads: {unread} (read them or drop them " \
                       "from workflow/schemas/scene.schema.yaml and dem/scene.py)"
