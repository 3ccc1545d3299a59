"""A killed confinement resumes from its checkpoint when the workflow is rerun."""
import json
import os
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
    killed = _copy_project(tmp_path / "killed", 1.0)
    reference = _copy_project(tmp_path / "reference", 1.0)

    proc = subprocess.Popen(_snakemake(killed), cwd=killed, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    checkpoint = killed / WORK / "checkpoint.json"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if checkpoint.exists() and json.loads(checkpoint.read_text())["step"] > 0:
            break
        time.sleep(0.2)
    assert proc.poll() is None, "the run finished before it could be killed; lower checkpoint_seconds"
    saved_step = json.loads(checkpoint.read_text())["step"]
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (killed / TARGET).exists()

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
    scene = yaml.safe_load((killed / "inputs/scenes/periodic_confine.yaml").read_text())
    tol = scene["equilibrium"]["stress_tolerance"]
    # both at equilibrium at sigma_c, so they agree to within twice the stress tolerance
    assert abs(a.mean_stress_Pa - b.mean_stress_Pa) / 1e6 < 2 * tol
    assert a.unbalanced_force_ratio < scene["equilibrium"]["unbalanced_force_tolerance"]
    # the resumed run continued the same packing.  Granular trajectories are chaotic and a
    # checkpoint, written at wall-clock-dependent steps, re-initialises LAMMPS there, so even two
    # uninterrupted runs of these inputs end apart (seen: porosity 0.3876 and 0.3881 after 56 600
    # and 52 000 steps; resumed runs 0.392-0.394): 0.01 bounds that, far below the 0.3 -> 0.39
    # change of the confinement itself
    assert abs(a.porosity - b.porosity) < 0.01
    assert a.steps > resumed_at
