"""Loading and validating the project's YAML inputs (studies, scenes, materials).

Every input is checked against its JSON schema in ``workflow/schemas/`` when it is loaded;
the Snakefile loads the study and all its scenes and materials before the DAG is built, so a
bad input stops the workflow with one message that names the file, the field and what is
allowed, before any job starts.
"""
from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import jsonschema
import yaml

SCHEMA_DIR = Path(__file__).resolve().parents[1] / "schemas"


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e6`` and ``36.0e6`` as floats (YAML 1.2 style).

    PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent, so ``5e6`` would
    silently become a string; SI inputs are full of such numbers.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def read_yaml(path):
    """Parse a YAML file with the project's loader (floats like 5e6 are numbers)."""
    with open(path) as fh:
        return yaml.load(fh, Loader=_Loader)


class ConfigError(ValueError):
    """An input file does not satisfy its schema; the message names file, field and rule."""


def _schema(kind: str) -> dict:
    path = SCHEMA_DIR / f"{kind}.schema.yaml"
    if not path.exists():
        raise ConfigError(f"no schema named '{kind}' in {SCHEMA_DIR}")
    return read_yaml(path)


def _fill_defaults(instance, schema):
    """Insert schema ``default`` values for missing object properties, recursively."""
    if isinstance(instance, dict) and schema.get("type") == "object":
        for key, sub in schema.get("properties", {}).items():
            if key not in instance and "default" in sub:
                instance[key] = json.loads(json.dumps(sub["default"]))
            if key in instance:
                _fill_defaults(instance[key], sub)
    return instance


def validate(instance: dict, kind: str, source: str) -> dict:
    """Validate ``instance`` against schema ``kind``; fill defaults; return it.

    Raises ConfigError: "<source>: field '<a.b.c>': <what is wrong> (allowed: ...)".
    """
    schema = _schema(kind)
    if not isinstance(instance, dict):
        raise ConfigError(f"{source}: expected a mapping at top level, got {type(instance).__name__}")
    validator = jsonschema.Draft7Validator(schema)
    errors = sorted(validator.iter_errors(instance), key=lambda e: (len(e.path), list(map(str, e.path))))
    if errors:
        err = errors[0]
        field = ".".join(str(p) for p in err.absolute_path) or "(top level)"
        allowed = ""
        rule = err.schema
        if "enum" in rule:
            allowed = f" (allowed: {rule['enum']})"
        elif "type" in rule and err.validator == "type":
            allowed = f" (allowed: {rule['type']})"
        elif "items" in rule and isinstance(rule.get("items"), dict) and "enum" in rule["items"]:
            allowed = f" (allowed: {rule['items']['enum']})"
        raise ConfigError(f"{source}: field '{field}': {err.message}{allowed}")
    return _fill_defaults(instance, schema)


def load_config(path, kind: str) -> dict:
    """Read a YAML file and validate it as ``kind`` ('study', 'scene' or 'material')."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: file not found (expected a {kind} YAML file)")
    try:
        data = read_yaml(path)
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err
    return validate(data, kind, str(path))


def config_hash(config: dict) -> str:
    """Short SHA-256 of a configuration's canonical JSON (provenance attribute)."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_study(path) -> dict:
    """Load a study, then its material card and every scene it names, validating all.

    Returns the study dict with ``_material`` (validated card) and ``_scenes`` (name -> scene).
    """
    study = load_config(path, "study")
    root = Path(path).resolve().parents[2] if Path(path).resolve().parent.name == "studies" else Path.cwd()
    study["_root"] = str(root)
    study["_material"] = load_config(root / study["material"], "material")
    study["_scenes"] = {name: load_config(root / rel, "scene") for name, rel in study["scenes"].items()}
    return study


def schema_defaults(block: dict, kind: str, field: str) -> dict:
    """``block`` (the top-level field ``field`` of a ``kind`` input, e.g. a scene's ``health``)
    with the schema's defaults filled in, for blocks built in code without validation."""
    return _fill_defaults(block, _schema(kind)["properties"][field])
