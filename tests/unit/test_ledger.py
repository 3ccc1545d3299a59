"""The ledger of finished job pieces (dem.run.Ledger): what a killed job finds when it runs again."""
import json

import numpy as np
import pytest

from dem.run import Ledger, clear_workdir


def test_a_committed_piece_is_found_by_the_next_job_and_numpy_values_come_back_as_json(tmp_path):
    work = tmp_path / "job.work"
    Ledger(work, "inputs-1").put("probe xx", {"stress": np.eye(3), "steps": np.int64(40)})
    again = Ledger(work, "inputs-1")
    assert "probe xx" in again and "probe yy" not in again
    assert again.get("probe xx") == {"stress": np.eye(3).tolist(), "steps": 40}


def test_a_ledger_of_other_inputs_is_ignored(tmp_path):
    work = tmp_path / "job.work"
    Ledger(work, "inputs-1").put("probe xx", {"steps": 1})
    other = Ledger(work, "inputs-2")
    assert other.get("probe xx") is None
    other.put("probe yy", {"steps": 2})
    assert json.loads((work / "ledger.json").read_text())["pieces"] == {"probe yy": {"steps": 2}}


def test_a_write_that_dies_leaves_the_last_committed_ledger(tmp_path, monkeypatch):
    work = tmp_path / "job.work"
    ledger = Ledger(work, "k")
    ledger.put("first", {"v": 1})

    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("pathlib.Path.write_text", no_space)
    with pytest.raises(OSError):
        ledger.put("second", {"v": 2})
    monkeypatch.undo()
    assert Ledger(work, "k").pieces == {"first": {"v": 1}}


def test_the_work_folder_goes_once_the_outputs_are_written(tmp_path):
    work = tmp_path / "job.work"
    ledger = Ledger(work, "k")
    ledger.file("settled.restart").write_text("x")
    ledger.put("a", {})
    clear_workdir(work)
    assert not work.exists()
    clear_workdir(work)  # nothing there: nothing to do
