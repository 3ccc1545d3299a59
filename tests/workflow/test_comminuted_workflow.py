"""The comminuted-ensemble stage in the DAG: the rules it reuses run under its own paths, a study
without the block skips it, and a block that names what the study does not have stops the
workflow at DAG build with one message naming the field."""
import os
import subprocess
import sys

import pytest
import yaml

from dem.config import load_config

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _dry_run(tmp_path, edit):
    study = load_config(os.path.join(ROOT, "inputs/studies/ci.yaml"), "study")
    edit(study)
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study))
    return subprocess.run([sys.executable, "-m", "snakemake", "-n", "-F", "--cores", "1", "--configfile", str(path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ci_comminuted_jobs_reuse_the_virgin_rules(tmp_path):
    out = _dry_run(tmp_path, lambda s: None)
    assert out.returncode == 0, out.stderr[-3000:]
    for rule in ("comminuted_source", "comminuted_realization", "comminuted_confine", "comminuted_subc_confine",
                 "comminuted_moduli_probes", "comminuted_homogenization"):
        assert f"rule {rule}:" in out.stdout
    assert "results/ci/comminuted/20MPa/probes/1MPa/n150/r0.csv" in out.stdout
    off = _dry_run(tmp_path, lambda s: s.pop("comminuted"))
    assert off.returncode == 0, off.stderr[-3000:]
    assert "rule comminuted" not in off.stdout and "results/ci/comminuted" not in off.stdout


CASES = {
    "level without a crush-up snapshot": (lambda s: s["comminuted"].update(levels_Pa=[30e6]), "comminuted.levels_Pa"),
    "size without virgin ensembles": (lambda s: s["comminuted"].update(sizes=[500]), "comminuted.sizes"),
    "confinement without virgin probes": (lambda s: s["comminuted"].update(confinements_Pa=[5e6]),
                                          "comminuted.confinements_Pa"),
    "pairing that pairs nothing": (lambda s: s["comminuted"].update(pair_with_levels=True),
                                   "comminuted.pair_with_levels"),
    "missing field": (lambda s: s["comminuted"].pop("realizations"), "comminuted"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_comminuted_block_stops_before_any_job(tmp_path, case):
    edit, field = CASES[case]
    out = _dry_run(tmp_path, edit)
    assert out.returncode != 0
    messages = [line for line in out.stderr.splitlines() if line.startswith("Invalid input:")]
    assert len(messages) == 1, out.stderr[-3000:]
    assert f"field '{field}'" in messages[0]
