"""A bad study, scene or material stops the workflow at DAG build with one clear message."""
import os
import subprocess
import sys

import pytest
import yaml

from dem.config import ConfigError, load_config

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _write(path, data):
    path.write_text(yaml.safe_dump(data))
    return path


def _dry_run(study_path):
    return subprocess.run([sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--configfile", str(study_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


def _bad_study(tmp_path, edit_study=None, edit_scene=None, edit_material=None):
    study = load_config(os.path.join(ROOT, "inputs/studies/ci.yaml"), "study")
    if edit_material:
        material = load_config(os.path.join(ROOT, study["material"]), "material")
        edit_material(material)
        study["material"] = str(_write(tmp_path / "material.yaml", material))
    if edit_scene:
        scene = load_config(os.path.join(ROOT, study["scenes"]["box"]), "scene")
        edit_scene(scene)
        study["scenes"]["box"] = str(_write(tmp_path / "scene.yaml", scene))
    if edit_study:
        edit_study(study)
    return _write(tmp_path / "study.yaml", study)


CASES = {
    "wrong field type": (dict(edit_study=lambda s: s["ensembles"].update(realizations="three")),
                         "ensembles.realizations", "integer"),
    "negative modulus": (dict(edit_material=lambda m: m["youngs_modulus"].update(scale=-95.9e9)),
                         "youngs_modulus.scale", "minimum"),
    "unknown effect": (dict(edit_scene=lambda s: s["effects"].append("magnetism")),
                       "effects.2", "allowed"),
    "empty ensemble list": (dict(edit_study=lambda s: s["ensembles"].update(sizes=[])),
                            "ensembles.sizes", "non-empty"),
    "HEP curves of a size not simulated": (dict(edit_study=lambda s: s["hep"]["curves"].update(n_grains=777)),
                                           "hep.curves.n_grains", "finite_strain.sizes"),
    "comminution size that is a finite-strain size": (
        dict(edit_study=lambda s: s["finite_strain"].update(
            comminution_sizes=[{"n_grains": 150, "top_level_Pa": 5.0e6, "realizations": 1}])),
        "finite_strain.comminution_sizes", "finite_strain.sizes"),
    "comminution top level not a crush-up level": (
        dict(edit_study=lambda s: s["finite_strain"].update(
            comminution_sizes=[{"n_grains": 300, "top_level_Pa": 7.0e6, "realizations": 1}])),
        "finite_strain.comminution_sizes", "isotropic_levels_Pa"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_stops_before_any_job(tmp_path, case):
    edits, field, rule = CASES[case]
    study = _bad_study(tmp_path, **edits)
    out = _dry_run(study)
    assert out.returncode != 0
    messages = [l for l in out.stderr.splitlines() if l.startswith("Invalid input:")]
    assert len(messages) == 1, out.stderr
    msg = messages[0]
    assert f"field '{field}'" in msg and rule in msg
    assert str(tmp_path) in msg  # names the offending file
    assert "Job stats" not in out.stdout + out.stderr  # no DAG, no job


def test_good_study_dry_runs():
    out = _dry_run(os.path.join(ROOT, "inputs/studies/ci.yaml"))
    assert out.returncode == 0, out.stderr
    assert "confine" in out.stdout


def test_load_config_names_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.yaml", "scene")


def test_yaml_exponent_floats_are_numbers(tmp_path):
    """'1e-3' is a float in the project's loader (plain YAML 1.1 would make it a string)."""
    path = tmp_path / "scene.yaml"
    path.write_text("name: t\nboundary: periodic\npath: confine\neffects: []\n"
                    "numerics: {inertial_number: 1e-3, dt_safety: 2E-1}\n")
    numerics = load_config(path, "scene")["numerics"]
    assert numerics["inertial_number"] == pytest.approx(1e-3)
    assert numerics["dt_safety"] == pytest.approx(0.2)


def _rename(mapping, old, new):
    mapping[new] = mapping.pop(old)


TYPOS = {
    "study": (dict(edit_study=lambda s: _rename(s, "partition", "partiton")), "'partiton'", "'partition'"),
    "scene": (dict(edit_scene=lambda s: _rename(s["numerics"], "dt_safety", "dt_safty")),
              "'numerics.dt_safty'", "'dt_safety'"),
    "material": (dict(edit_material=lambda m: _rename(m, "restitution", "restitutoin")),
                 "'restitutoin'", "'restitution'"),
}


@pytest.mark.parametrize("kind", sorted(TYPOS))
def test_a_mistyped_key_stops_with_the_nearest_valid_name(tmp_path, kind):
    """'partiton:' would otherwise build a valid DAG without the partition stage."""
    edits, key, nearest = TYPOS[kind]
    out = _dry_run(_bad_study(tmp_path, **edits))
    assert out.returncode != 0
    messages = [l for l in out.stderr.splitlines() if l.startswith("Invalid input:")]
    assert len(messages) == 1, out.stderr
    assert f"unknown key {key} (did you mean {nearest}?)" in messages[0]
    assert str(tmp_path / {"study": "study.yaml", "scene": "scene.yaml", "material": "material.yaml"}[kind]) \
        in messages[0]
    assert "Job stats" not in out.stdout + out.stderr


def test_exponent_number_in_a_study_dry_runs(tmp_path):
    """confinements_Pa: [1e6] (PyYAML, which Snakemake reads --configfile with, makes it a string)."""
    text = open(os.path.join(ROOT, "inputs/studies/ci.yaml")).read()
    assert "confinements_Pa: [1.0e+6]" in text
    study = tmp_path / "study.yaml"
    study.write_text(text.replace("confinements_Pa: [1.0e+6]", "confinements_Pa: [1e6]"))
    out = _dry_run(study)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "results/ci/confined/box/1MPa/" in out.stdout


def test_config_override_without_configfile_applies_to_the_default_study():
    """`snakemake --config seed=7` is the demo study with seed 7; the shell commands appear
    without -p because the workflow profile profiles/default (printshellcmds) is loaded."""
    demo_seed = load_config(os.path.join(ROOT, "inputs/studies/demo.yaml"), "study")["seed"]
    assert demo_seed != 7
    out = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--config", "seed=7"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "workflow specific profile profiles/default" in out.stderr
    assert "results/demo/confined/" in out.stdout
    assert " --seed 7 " in out.stdout and f" --seed {demo_seed} " not in out.stdout
