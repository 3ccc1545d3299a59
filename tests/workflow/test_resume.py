"""A killed confinement resumes from its checkpoint when the workflow is rerun."""
import json
import os
import random
import re
import shlex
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


def readme_commands():
    """(run command, [resume commands]) as the README gives them: the snakemake part of the
    first set-up command, and the commands of the 'Interrupted runs' section."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    run = next(b for b in blocks if "snakemake --cores" in b).strip().split("&&")[-1].strip()
    section = text.split("## Interrupted runs", 1)[1]
    resume = re.search(r"```bash\n(.*?)```", section, re.S).group(1).strip().splitlines()
    return run, resume


def _command(line, *extra):
    """A README command line for the ci study and the test's target (same program, the test's Python)."""
    words = shlex.split(line)
    assert words[0] == "snakemake", line
    return [sys.executable, "-m", "snakemake", *words[1:], "--configfile", "inputs/studies/ci.yaml", *extra,
            "--", TARGET]


def _copy_project(dest, checkpoint_seconds):
    dest.mkdir(parents=True)
    for name in ("Snakefile", "workflow", "inputs", "profiles"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, dest / name)
    scene_path = dest / "inputs/scenes/periodic_confine.yaml"
    scene = yaml.safe_load(scene_path.read_text().replace("e-3", "e-03"))
    scene["numerics"]["checkpoint_seconds"] = checkpoint_seconds
    scene_path.write_text(yaml.safe_dump(scene))
    return dest


@pytest.mark.slow
def test_killed_confinement_resumes_and_matches_uninterrupted_run(tmp_path):
    run_line, resume_lines = readme_commands()
    assert [line.split()[:2] for line in resume_lines] == [["snakemake", "--unlock"], run_line.split()[:2]]
    # a checkpoint at every servo check in both projects, so that their checkpoint steps
    # coincide and the resumed run can be held to the uninterrupted one bit for bit
    killed = _copy_project(tmp_path / "killed", 1.0e-9)
    reference = _copy_project(tmp_path / "reference", 1.0e-9)

    proc = subprocess.Popen(_command(run_line), cwd=killed, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    checkpoint = killed / WORK / "checkpoint.json"
    deadline = time.time() + 300
    # a second run in the same directory while the first holds the lock refuses to start
    locks = killed / ".snakemake/locks"
    while time.time() < deadline and proc.poll() is None and not (locks.is_dir() and any(locks.iterdir())):
        time.sleep(0.05)
    second = subprocess.run(_command(run_line), cwd=killed, capture_output=True, text=True, timeout=300)
    assert proc.poll() is None, "the first run ended before the second started; the lock was not tested"
    assert second.returncode != 0 and "Directory cannot be locked" in second.stderr, second.stderr[-2000:]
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

    # what a user does after a hard kill: the README's commands, verbatim
    for line in resume_lines:
        done = subprocess.run(_command(line), cwd=killed, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, (line, done.stderr[-3000:])
    log = (killed / "logs/ci/confined/periodic/1MPa/n300/r0.log").read_text()
    assert "resuming from the checkpoint at step" in log
    resumed_at = int(log.split("resuming from the checkpoint at step")[1].split()[0])
    assert resumed_at >= saved_step > 0
    assert not (killed / WORK).exists()  # the work folder is cleaned after success

    ref = subprocess.run(_command(run_line), cwd=reference, capture_output=True, text=True, timeout=900)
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
