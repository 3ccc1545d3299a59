"""Provenance read back from the outputs: a state, a table and a figure written through the
project's writers carry the study file's SHA-256, the resolved study's hash, the git state and
the package versions; the dirty flag follows the checkout."""
from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dem.config import config_hash, load_study_files
from dem.provenance import (STUDY_RECORD_ENV, git_state, package_versions, process_git_state, provenance,
                            read_provenance, sidecar_path, study_record)
from dem.state import write_state
from dem.tables import write_table

ROOT = Path(__file__).resolve().parents[2]
CI_STUDY = ROOT / "inputs/studies/ci.yaml"


@pytest.fixture
def ci_record(monkeypatch):
    """The record the workflow exports for ``--configfile inputs/studies/ci.yaml``, in this
    process's environment (as a job inherits it) for the test's length only."""
    study = load_study_files([CI_STUDY])
    record = study_record([CI_STUDY], study)
    monkeypatch.setenv(STUDY_RECORD_ENV, json.dumps(record))
    return study, record


def ci_file_entry() -> dict:
    return {"path": str(CI_STUDY), "sha256": hashlib.sha256(CI_STUDY.read_bytes()).hexdigest()}


def test_state_table_and_figure_carry_the_study_file_hash(ci_record, tmp_path):
    study, _ = ci_record
    # a rule hands the runner a few keys of the study (its params), as realization.py does
    subset = {"study": study["study"], "seed": study["seed"]}
    scene = {"name": "box", "numerics": {"dt_safety": 0.1}}
    state = tmp_path / "r0.h5"
    write_state(state, {"radius": np.full(4, 1e-4)},
                provenance(subset, scene, n_grains=4, realization=0, lammps_version="test"))
    table = tmp_path / "summary.csv"
    write_table(table, [{"realization": 0, "porosity": 0.4}, {"realization": 1, "porosity": 0.41}])

    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from analysis.figures import save_figure
    figure = save_figure(Figure(figsize=(1, 1)), tmp_path / "f.png", dpi=50)

    resolved = config_hash(study)
    for path in (state, table, figure):
        got = read_provenance(path)
        assert got["study"] == "ci", path
        assert got["study_files"] == [ci_file_entry()], path
        assert got["study_hash"] == resolved, path
        assert "study_note" not in got, path
        assert got["git_revision"] == process_git_state()["git_revision"], path
        assert got["git_dirty"] in (True, False, None), path
        assert got["package_versions"]["numpy"] == np.__version__, path
        assert got["package_versions"]["pandas"] == pd.__version__, path
    state_prov = read_provenance(state)
    assert state_prov["scene"] == "box" and state_prov["scene_hash"] == config_hash(scene)
    assert state_prov["seed"] == study["seed"] and state_prov["lammps_version"] == "test"
    # the sidecar is beside the table and invisible to a plain pandas read
    assert sidecar_path(table).exists()
    assert list(pd.read_csv(table).columns) == ["realization", "porosity"] and len(pd.read_csv(table)) == 2


def test_config_override_changes_the_resolved_hash_not_the_file_hash():
    plain = study_record([CI_STUDY], load_study_files([CI_STUDY]))
    overridden = study_record([CI_STUDY], load_study_files([CI_STUDY], {"seed": 8}))
    assert overridden["study_files"] == plain["study_files"] == [ci_file_entry()]
    assert overridden["study_hash"] != plain["study_hash"]
    # keys beginning with "_" (workflow bookkeeping) are not part of the study
    assert study_record([CI_STUDY], {**load_study_files([CI_STUDY]), "_extra": 1})["study_hash"] == plain["study_hash"]


def test_outputs_outside_a_workflow_job_say_the_study_is_not_known(monkeypatch, tmp_path):
    monkeypatch.delenv(STUDY_RECORD_ENV, raising=False)
    table = write_table(tmp_path / "t.csv", [{"a": 1}])
    got = read_provenance(table)
    assert got["study_hash"] == "none" and got["study_files"] == [] and STUDY_RECORD_ENV in got["study_note"]
    assert got["table"] == "t.csv"


def test_record_of_another_study_is_not_written_into_a_state(ci_record, tmp_path):
    path = tmp_path / "s.h5"
    write_state(path, {"x": np.zeros(2)}, provenance({"study": "demo", "seed": 1}))
    got = read_provenance(path)
    assert got["study"] == "demo" and got["study_hash"] == "none" and "'ci'" in got["study_note"]


def test_a_table_rewritten_without_its_sidecar_is_refused(ci_record, tmp_path):
    table = write_table(tmp_path / "t.csv", [{"a": 1}])
    table.write_text("a\n2\n")  # a writer that bypasses write_table
    with pytest.raises(ValueError, match="another version"):
        read_provenance(table)
    sidecar_path(table).unlink()
    with pytest.raises(FileNotFoundError, match="provenance.json"):
        read_provenance(table)


def git(repo, *args):
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=repo, check=True,
                   capture_output=True)


def test_dirty_flag_follows_changes_to_tracked_files(tmp_path_factory):
    repo = tmp_path_factory.mktemp("repo")
    (repo / "tracked.txt").write_text("one\n")
    git(repo, "init", "-q")
    git(repo, "add", "tracked.txt")
    git(repo, "commit", "-q", "-m", "first")
    head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=repo, capture_output=True,
                          text=True).stdout.strip()
    assert git_state(repo) == {"git_revision": head, "git_dirty": False}
    (repo / "new.txt").write_text("untracked\n")  # untracked files do not make the code differ
    assert git_state(repo)["git_dirty"] is False
    (repo / "tracked.txt").write_text("two\n")
    assert git_state(repo) == {"git_revision": head, "git_dirty": True}
    git(repo, "commit", "-q", "-am", "second")
    state = git_state(repo)
    assert state["git_dirty"] is False and state["git_revision"] != head
    outside = tmp_path_factory.mktemp("not_a_repo")
    assert git_state(outside) == {"git_revision": "unknown", "git_dirty": None}


def test_package_versions_are_those_installed():
    import h5py
    import scipy
    versions = package_versions()
    assert versions["numpy"] == np.__version__ and versions["scipy"] == scipy.__version__
    assert versions["h5py"] == h5py.__version__
    assert "lammps" in versions and "python" in versions


def cli_confine_args(tmp_path, study: str, *study_files) -> list[str]:
    """``python -m dem.cli confine`` of a realization that does not exist (the run stops at
    reading it, after the study record is set)."""
    out = tmp_path / "out"
    args = ["confine", "--realization", str(tmp_path / "missing.h5"), "--scene-file", "inputs/scenes/box_confine.yaml",
            "--material-file", "inputs/materials/eglin_sand.yaml", "--study", study, "--state", str(out / "s.h5"),
            "--restart", str(out / "s.restart"), "--summary", str(out / "s.csv"), "--history", str(out / "h.csv"),
            "--log", str(out / "s.log"), "--sigma-c", "1e6", "--seed", "7", "--bins", "2", "2",
            "--realization-index", "0"]
    for path in study_files:
        args += ["--study-file", str(path)]
    return args


def test_cli_study_file_becomes_the_record_of_the_run(monkeypatch, tmp_path):
    from dem.cli import main
    from dem.provenance import process_study_record
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv(STUDY_RECORD_ENV, "")  # restored after the test: main() exports into os.environ
    with pytest.raises(SystemExit, match="field 'study' is 'ci', not --study 'demo'"):
        main(cli_confine_args(tmp_path, "demo", CI_STUDY))
    assert process_study_record() is None
    with pytest.raises(SystemExit):  # the missing realization
        main(cli_confine_args(tmp_path, "ci", CI_STUDY))
    assert process_study_record() == study_record([CI_STUDY], load_study_files([CI_STUDY]))
