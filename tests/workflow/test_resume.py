"""A killed confinement resumes from its checkpoint when the workflow is rerun."""
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import yaml

from conftest import ROOT

TARGET = "results/ci/confined/periodic/1MPa/n300/r0.h5"
WORK = "results/ci/confined/periodic/1MPa/n300/r0.work"


def _copy_project(dest, checkpoint_seconds):
    dest.mkdir(parents=True)
    for name in ("Snakefile", "workflow", "inputs"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, dest / name)
    scene_path = dest / "inputs/scenes/periodic_confine.yaml"
    scene = yaml.safe_load(scene_path.read_text().replace("e-3", "e-03"))
    scene["numerics"]["checkpoint_seconds"] = checkpoint_seconds
    scene_path.write_text(yaml.safe_dump(scene))
    return dest


def _snakemake(cwd, *extra):
    return [sys.executable, "-m", "snakemake", "--cores", "1", "--configfile", "inputs/studies/ci.yaml",
            *extra, "--", TARGET]


@pytest.mark.slow
def test_killed_confinement_resumes_and_matches_uninterrupted_run(tmp_path):
    # a checkpoint at every servo check in both projects, so that their checkpoint steps
    # coincide and the resumed run can be held to the uninterrupted one bit for bit
    killed = _copy_project(tmp_path / "killed", 1.0e-9)
    reference = _copy_project(tmp_path / "reference", 1.0e-9)

    proc = subprocess.Popen(_snakemake(killed), cwd=killed, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    checkpoint = killed / WORK / "checkpoint.json"
    deadline = time.time() + 300
    kill_after = random.Random(5).uniform(0.5, 3.0)  # seconds after the first checkpoint
    first = None
    while time.time() < deadline and proc.poll() is None:
        if first is None and checkpoint.exists():
            first = time.time()
        if first is not None and time.time() - first > kill_after:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (killed / TARGET).exists()
    saved_step = json.loads(checkpoint.read_text())["step"]

    # what a user does after a hard kill: unlock, then rerun (incomplete outputs are redone)
    unlock = subprocess.run(_snakemake(killed, "--unlock"), cwd=killed, capture_output=True, text=True, timeout=120)
    assert unlock.returncode == 0, unlock.stderr[-2000:]
    again = subprocess.run(_snakemake(killed, "--rerun-incomplete"), cwd=killed, capture_output=True, text=True,
                           timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    log = (killed / "logs/ci/confined/periodic/1MPa/n300/r0.log").read_text()
    assert "resuming from the checkpoint at step" in log
    resumed_at = int(log.split("resuming from the checkpoint at step")[1].split()[0])
    assert resumed_at >= saved_step > 0
    assert not (killed / WORK).exists()  # the work folder is cleaned after success

    ref = subprocess.run(_snakemake(reference), cwd=reference, capture_output=True, text=True, timeout=900)
    assert ref.returncode == 0, ref.stderr[-3000:]
    a = pd.read_csv(killed / TARGET.replace(".h5", ".summary.csv")).iloc[0]
    b = pd.read_csv(reference / TARGET.replace(".h5", ".summary.csv")).iloc[0]
    assert a.steps > resumed_at
    # the resumed run continued the uninterrupted trajectory: the same packing, bit for bit
    # (granular confinement is chaotic: a 1e-13 change of one contact force ends this cell
    # anywhere in porosity 0.38-0.40)
    for column in b.index:
        if column != "wall_time_s":
            assert a[column] == b[column] or (pd.isna(a[column]) and pd.isna(b[column])), column
    history_a = pd.read_csv(killed / TARGET.replace(".h5", ".history.csv"))
    history_b = pd.read_csv(reference / TARGET.replace(".h5", ".history.csv"))
    pd.testing.assert_frame_equal(history_a, history_b, check_exact=True)
