"""Input files: every key known (with the nearest valid name on a typo), studies read with the
project's YAML loader, --config overrides on top; results written group/other readable, and a
full disk never leaves a partial result behind."""
import copy
import errno
import os
from pathlib import Path

import pytest

from dem.config import (SCHEMA_DIR, ConfigError, knob_fields, load_config, load_study_files, read_yaml,
                        validate)
from dem.state import atomic_path, write_text

ROOT = Path(__file__).resolve().parents[2]
STUDIES = sorted((ROOT / "inputs/studies").glob("*.yaml"))
SCENES = sorted((ROOT / "inputs/scenes").glob("*.yaml"))
MATERIALS = sorted((ROOT / "inputs/materials").glob("*.yaml"))


def _refused(data, kind, edit):
    data = copy.deepcopy(data)
    edit(data)
    with pytest.raises(ConfigError) as info:
        validate(data, kind, "the/file.yaml")
    return str(info.value)


def _rename(mapping, old, new):
    mapping[new] = mapping.pop(old)


@pytest.fixture(scope="module")
def ci_study():
    return read_yaml(ROOT / "inputs/studies/ci.yaml")


@pytest.mark.parametrize("path", STUDIES + SCENES + MATERIALS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_inputs_validate(path):
    kind = {"studies": "study", "scenes": "scene", "materials": "material"}[path.parent.name]
    load_study_files([path]) if kind == "study" else load_config(path, kind)


CASES = {
    # kind, edit, key named, nearest valid name
    "study top level": ("study", lambda d: _rename(d, "partition", "partiton"), "'partiton'", "'partition'"),
    "study nested": ("study", lambda d: _rename(d["ensembles"], "sizes", "size"), "'ensembles.size'", "'sizes'"),
    "hep settings": ("study", lambda d: d["hep"]["settings"].update(pop_sise=8),
                     "'hep.settings.pop_sise'", "'pop_size'"),
    "accuracy block": ("study", lambda d: d["accuracy"].update(knee_tolerence=0.01),
                       "'accuracy.knee_tolerence'", "'knee_tolerance'"),
    "accuracy knob": ("study", lambda d: d["accuracy"]["knobs"].update({"numerics.dt_safty": [0.1]}),
                      "'accuracy.knobs.numerics.dt_safty'", "'numerics.dt_safety'"),
    "study scene role": ("study", lambda d: _rename(d["scenes"], "periodic_probe", "periodic_prob"),
                         "'scenes.periodic_prob'", "'periodic_probe'"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_unknown_study_key_is_refused_with_the_nearest_name(ci_study, case):
    kind, edit, key, nearest = CASES[case]
    msg = _refused(ci_study, kind, edit)
    assert msg.startswith("the/file.yaml: unknown key " + key), msg
    assert f"(did you mean {nearest}?)" in msg


def test_unknown_scene_key_is_refused_with_the_nearest_name():
    scene = read_yaml(ROOT / "inputs/scenes/box_confine.yaml")
    msg = _refused(scene, "scene", lambda s: s["numerics"].update(dt_safty=0.1))
    assert "unknown key 'numerics.dt_safty' (did you mean 'dt_safety'?)" in msg
    msg = _refused(scene, "scene", lambda s: s.update(cohesion={"surface_energy": 0.1, "viscoelastic_damping": 0,
                                                                 "surface_enrgy": 0.2}))
    assert "unknown key 'cohesion.surface_enrgy' (did you mean 'surface_energy'?)" in msg


def test_unknown_material_key_is_refused_with_the_nearest_name():
    card = read_yaml(ROOT / "inputs/materials/eglin_sand.yaml")
    msg = _refused(card, "material", lambda m: _rename(m, "restitution", "restitutoin"))
    # the typo also leaves 'restitution' missing: the unknown key is the message
    assert "unknown key 'restitutoin' (did you mean 'restitution'?)" in msg
    msg = _refused(card, "material", lambda m: m["density"].update(valeu=2650.0))
    assert "unknown key 'density.valeu' (did you mean 'value'?)" in msg


def test_a_misspelt_hep_constant_is_refused(ci_study):
    msg = _refused(ci_study, "study", lambda d: d["hep"]["settings"].update(bounds={"PSUB": [1.0e6, 2.0e6]}))
    assert "field 'hep.settings.bounds'" in msg and "did you mean 'PSUBC'?" in msg


def _open_mappings(node, where="#"):
    """JSON-schema nodes that describe a mapping without closing it (any key accepted)."""
    if isinstance(node, dict):
        is_mapping = node.get("type") == "object" or "properties" in node
        if is_mapping and "additionalProperties" not in node:
            yield where
        for key, sub in node.items():
            if key not in ("if", "then", "else"):  # conditions on top of the closed mapping
                yield from _open_mappings(sub, f"{where}/{key}")
    elif isinstance(node, list):
        for i, sub in enumerate(node):
            yield from _open_mappings(sub, f"{where}/{i}")


@pytest.mark.parametrize("schema", sorted(SCHEMA_DIR.glob("*.schema.yaml")), ids=lambda p: p.name)
def test_every_mapping_of_the_schemas_is_closed(schema):
    assert list(_open_mappings(read_yaml(schema))) == []


def test_the_accuracy_block_of_the_schema_is_what_the_accuracy_study_reads():
    from dem.accuracy import STUDY_KEYS
    study_schema = read_yaml(SCHEMA_DIR / "study.schema.yaml")
    assert set(study_schema["properties"]["accuracy"]["properties"]) == set(STUDY_KEYS)


def test_every_shipped_knob_is_valid():
    valid = knob_fields()
    for path in STUDIES:
        assert set(read_yaml(path)["accuracy"]["knobs"]) <= set(valid), path


def test_exponent_numbers_of_a_study_are_numbers(tmp_path):
    """'1e6' is a float in a study as in a scene (YAML 1.1, which Snakemake's reader follows,
    makes it a string)."""
    text = (ROOT / "inputs/studies/ci.yaml").read_text()
    assert "confinements_Pa: [1.0e+6]" in text
    path = tmp_path / "study.yaml"
    path.write_text(text.replace("confinements_Pa: [1.0e+6]", "confinements_Pa: [1e6]"))
    assert load_study_files([path])["confinements_Pa"] == [1.0e6]


def test_config_overrides_go_on_top_of_the_files(tmp_path):
    """Snakemake hands --config values over as PyYAML parsed them: '1e6' is still a string."""
    base = ROOT / "inputs/studies/ci.yaml"
    extra = tmp_path / "more.yaml"
    extra.write_text("ensembles: {realizations: 5}\n")
    study = load_study_files([base, extra], {"seed": 11, "confinements_Pa": ["2e6"]})
    assert study["seed"] == 11 and study["confinements_Pa"] == [2.0e6]
    assert study["ensembles"] == {"sizes": read_yaml(base)["ensembles"]["sizes"], "realizations": 5}
    with pytest.raises(ConfigError, match=r"with --config sead=11: unknown key 'sead' \(did you mean 'seed'\?\)"):
        load_study_files([base], {"sead": 11})


def test_nested_config_overrides_are_numbers():
    """Inside a mapping of --config (Snakemake's BaseLoader) every value is a string, '8' too."""
    study = load_study_files([ROOT / "inputs/studies/ci.yaml"], {"ensembles": {"sizes": ["1000"], "realizations": "8"}})
    assert study["ensembles"] == {"sizes": [1000], "realizations": 8}


def test_realizations_per_size():
    """ensembles.realizations: one count for all sizes, or one per size; a list of another length
    is refused naming the file and the field."""
    from dem.config import ensemble_realizations
    scaling = load_study_files([ROOT / "inputs/studies/scaling.yaml"])
    assert ensemble_realizations(scaling) == {1000: 8, 10000: 4, 100000: 2}
    ci = load_study_files([ROOT / "inputs/studies/ci.yaml"])
    assert ensemble_realizations(ci) == {150: 2, 300: 2}
    with pytest.raises(ConfigError, match=r"scaling.yaml with --config .*field 'ensembles.realizations': "
                                          r"a list of 2 counts for 3 sizes"):
        load_study_files([ROOT / "inputs/studies/scaling.yaml"], {"ensembles": {"realizations": [8, 4]}})


# ------------------------------------------------------------------ results on disk


def test_results_are_group_and_other_readable_under_umask_022(tmp_path):
    old = os.umask(0o022)
    try:
        write_text(tmp_path / "summary.csv", "a,b\n1,2\n")
        with atomic_path(tmp_path / "state.h5") as tmp:
            Path(tmp).write_bytes(b"\x89HDF")
    finally:
        os.umask(old)
    for name in ("summary.csv", "state.h5"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


def test_the_umask_is_respected_not_widened(tmp_path):
    old = os.umask(0o077)
    try:
        write_text(tmp_path / "private.csv", "x\n")
    finally:
        os.umask(old)
    assert (tmp_path / "private.csv").stat().st_mode & 0o777 == 0o600


def test_a_full_disk_leaves_no_partial_result_and_names_the_result(tmp_path, monkeypatch):
    """ENOSPC half-way through a write: the final name shows nothing new (an older result is
    kept as it was), no temporary file is left, and the error names the result file."""
    target = tmp_path / "tables" / "summary.csv"
    write_text(target, "old complete table\n")
    real_write_text = Path.write_text

    def disk_full(self, data, *args, **kwargs):
        real_write_text(self, data[: len(data) // 2], *args, **kwargs)  # part of it reached the disk
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_text", disk_full)
    with pytest.raises(OSError) as info:
        write_text(target, "new table that does not fit\n" * 100)
    monkeypatch.undo()
    assert info.value.errno == errno.ENOSPC
    assert str(target) in str(info.value)
    assert target.read_text() == "old complete table\n"
    assert sorted(p.name for p in target.parent.iterdir()) == ["summary.csv"]
    fresh = tmp_path / "fresh.csv"
    monkeypatch.setattr(Path, "write_text", disk_full)
    with pytest.raises(OSError, match="fresh.csv"):
        write_text(fresh, "x" * 100)
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tables"]
