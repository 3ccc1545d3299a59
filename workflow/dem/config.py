"""Loading and validating the project's YAML inputs (studies, scenes, materials).

Every input is checked against its JSON schema in ``workflow/schemas/`` when it is loaded;
the Snakefile loads the study and all its scenes and materials before the DAG is built, so a
bad input stops the workflow with one message that names the file, the field and what is
allowed, before any job starts.  Every key is known: the schemas close every mapping
(``additionalProperties: false``), and a mistyped key is reported with the nearest valid name.
"""
from __future__ import annotations

import difflib
import functools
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


_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""", re.X)
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


def read_yaml(path):
    """Parse a YAML file with the project's loader (floats like 5e6 are numbers)."""
    with open(path) as fh:
        return yaml.load(fh, Loader=_Loader)


class ConfigError(ValueError):
    """An input file does not satisfy its schema; the message names file, field and rule."""


@functools.lru_cache(maxsize=None)
def _schema(kind: str) -> dict:
    """The parsed schema ``kind`` (read once per process; callers only read it)."""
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


def _dotted(path) -> str:
    return ".".join(str(p) for p in path)


def _nearest(word: str, candidates) -> str:
    """' (did you mean 'x'?)' for the closest candidate by difflib's ratio, else ''."""
    match = difflib.get_close_matches(str(word), [str(c) for c in candidates], n=1, cutoff=0.6)
    return f" (did you mean '{match[0]}'?)" if match else ""


def _unknown_key_message(err: jsonschema.ValidationError, source: str) -> str:
    """Message of an ``additionalProperties: false`` error: the first unknown key, where it
    is, the nearest valid name and all valid names."""
    known = list(err.schema.get("properties", {}))
    patterns = [re.compile(p) for p in err.schema.get("patternProperties", {})]
    extra = sorted(k for k in err.instance if k not in known and not any(p.search(k) for p in patterns))
    key = extra[0]
    where = _dotted(list(err.absolute_path) + [key])
    return f"{source}: unknown key '{where}'{_nearest(key, known)}; valid keys here: {known}"


#: Blocks of a scene whose fields an accuracy knob may sweep.
KNOB_SCENE_BLOCKS = ("numerics", "equilibrium", "crushing", "health", "path_settings", "boundary_settings")


def knob_fields() -> list[str]:
    """Every valid accuracy knob: '<scene block>.<field>' or 'property_bins.<field>'."""
    scene = _schema("scene")["properties"]
    bins = _schema("study")["properties"]["property_bins"]["properties"]
    return ([f"{block}.{field}" for block in KNOB_SCENE_BLOCKS for field in scene[block]["properties"]]
            + [f"property_bins.{field}" for field in bins])


def _knob_errors(study: dict, source: str):
    """Unknown accuracy knobs (keys of accuracy.knobs and accuracy.knob_scene): the schema
    checks their values; their names must be fields of a scene or of property_bins."""
    accuracy = study.get("accuracy")
    if not isinstance(accuracy, dict):
        return
    valid = knob_fields()
    for block in ("knobs", "knob_scene"):
        for knob in accuracy.get(block) or {}:
            if knob not in valid:
                yield (f"{source}: unknown key 'accuracy.{block}.{knob}'{_nearest(knob, valid)}; "
                       f"a knob is one of {valid}")


def validate(instance: dict, kind: str, source: str) -> dict:
    """Validate ``instance`` against schema ``kind``; fill defaults; return it.

    Raises ConfigError: "<source>: field '<a.b.c>': <what is wrong> (allowed: ...)", or for a
    key the schema does not know (at any depth) "<source>: unknown key '<a.b.c>' (did you
    mean '<nearest valid name>'?); valid keys here: [...]".
    """
    schema = _schema(kind)
    if not isinstance(instance, dict):
        raise ConfigError(f"{source}: expected a mapping at top level, got {type(instance).__name__}")
    validator = jsonschema.Draft7Validator(schema)
    errors = sorted(validator.iter_errors(instance), key=lambda e: (len(e.path), list(map(str, e.path))))
    # an unknown key first: a mistyped name also makes its correct name look missing
    unknown = [e for e in errors if e.validator == "additionalProperties" and e.validator_value is False]
    if unknown:
        raise ConfigError(_unknown_key_message(unknown[0], source))
    if errors:
        err = errors[0]
        field = _dotted(err.absolute_path) or "(top level)"
        allowed, message = "", err.message
        rule = err.schema
        if "enum" in rule:
            message = f"{err.instance!r} is not allowed"  # jsonschema's message repeats the list
            allowed = f" (allowed: {rule['enum']}){_nearest(err.instance, rule['enum'])}"
        elif "type" in rule and err.validator == "type":
            allowed = f" (allowed: {rule['type']})"
        elif "items" in rule and isinstance(rule.get("items"), dict) and "enum" in rule["items"]:
            allowed = f" (allowed: {rule['items']['enum']})"
        elif ({"then", "else"} & set(err.schema_path) or err.validator == "oneOf") and "description" in rule:
            # a rule between fields (if/then in the schema), or one of several forms: its
            # description says why or which
            allowed = f" ({rule['description'].strip()})"
        raise ConfigError(f"{source}: field '{field}': {message}{allowed}")
    if kind == "study":
        knob_error = next(_knob_errors(instance, source), None)
        if knob_error:
            raise ConfigError(knob_error)
        ensemble_realizations(instance, source)
    return _fill_defaults(instance, schema)


def ensemble_realizations(study: dict, source: str = "study") -> dict[int, int]:
    """Realizations of each ensemble size {n: count} of a study: ``ensembles.realizations`` is
    one count for every size or a list with one count per entry of ``ensembles.sizes``.
    ConfigError naming ``source`` and the field when the list's length is not that of sizes."""
    sizes, counts = study["ensembles"]["sizes"], study["ensembles"]["realizations"]
    if isinstance(counts, int):
        return {n: counts for n in sizes}
    if len(counts) != len(sizes):
        raise ConfigError(f"{source}: field 'ensembles.realizations': a list of {len(counts)} counts for "
                          f"{len(sizes)} sizes {sizes} (give one count per size, or one count for all)")
    return dict(zip(sizes, counts))


def read_input(path, kind: str):
    """The parsed content of the ``kind`` YAML file ``path``; ConfigError naming the file when it
    is missing or not valid YAML."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: file not found (expected a {kind} YAML file)")
    try:
        return read_yaml(path)
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err


def load_config(path, kind: str) -> dict:
    """Read a YAML file and validate it as ``kind`` ('study', 'scene' or 'material')."""
    return validate(read_input(path, kind), kind, str(path))


def _merge(base: dict, update: dict) -> dict:
    """Update ``base`` with ``update`` in place, mapping into mapping (Snakemake's rule for
    several --configfile and --config)."""
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], value)
        else:
            base[key] = value
    return base


_INT = re.compile(r"^[-+]?[0-9]+$")


def _yaml12_numbers(value):
    """``value`` with every string that the project's loader reads as a number made one:
    Snakemake parses ``--config key=1e6`` with PyYAML's YAML 1.1 rules, where it is a string,
    and every value inside a mapping or list of ``--config`` (``ensembles={sizes: [1000]}``) with
    its BaseLoader, where even ``1000`` is a string."""
    if isinstance(value, dict):
        return {k: _yaml12_numbers(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_yaml12_numbers(v) for v in value]
    if isinstance(value, str) and _INT.match(value):
        return int(value)
    if isinstance(value, str) and _FLOAT.match(value):
        return float(value.replace("_", ""))
    return value


def load_study_files(paths, overrides: dict | None = None) -> dict:
    """The study of a workflow run: the YAML files ``paths`` (Snakemake's --configfile, in
    order) read with the project's loader and merged, then ``overrides`` (its --config) on
    top, validated as a study.  Errors name the files (and the overrides when given)."""
    paths = [Path(p) for p in paths]
    study: dict = {}
    for path in paths:
        data = read_input(path, "study")
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a mapping at top level, got {type(data).__name__}")
        _merge(study, data)
    source = " + ".join(str(p) for p in paths)
    if overrides:
        _merge(study, _yaml12_numbers(json.loads(json.dumps(dict(overrides), default=str))))
        source += " with --config " + " ".join(f"{k}={v}" for k, v in overrides.items())
    return validate(study, "study", source)


def config_hash(config: dict) -> str:
    """Short SHA-256 of a configuration's canonical JSON (provenance attribute)."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def schema_defaults(block: dict, kind: str, field: str) -> dict:
    """``block`` (the top-level field ``field`` of a ``kind`` input, e.g. a scene's ``health``)
    with the schema's defaults filled in, for blocks built in code without validation."""
    return _fill_defaults(block, _schema(kind)["properties"][field])


def scene_defaults(scene: dict) -> dict:
    """``scene`` (a scene mapping, changed in place and returned) with the scene schema's
    defaults filled at every depth, as :func:`validate` fills them (dem.scene.Scene.of)."""
    return _fill_defaults(scene, _schema("scene"))
