"""A truncated or corrupt rule input stops the rule with one message that names the file and
the rule that writes it (dem.rule_inputs), without a traceback."""
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT


def _truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def test_the_writer_of_every_kind_of_output_is_found():
    from dem.rule_inputs import writer_of
    assert writer_of("results/ci/realizations/n150/r0.h5") == "realization"
    assert writer_of("/any/where/results/demo/confined/box/5MPa/n1000/r2.restart") == "confine"
    assert writer_of("results/ci/micro/subc/1MPa/n150/r0.h5") == "subc_confine"
    assert writer_of("results/ci/comminuted/20MPa/confined/box/1MPa/n150/r0.restart") == "comminuted_confine"
    assert writer_of("results/ci/probes/1MPa/n150/r0.csv") == "moduli_probes"
    assert writer_of("elsewhere/table.csv") is None


def test_truncated_state_and_table_name_the_file_and_the_rule(tmp_path):
    from dem.rule_inputs import RuleInputError
    from dem.state import read_state, read_table, write_state
    state = tmp_path / "results/ci/realizations/n150/r0.h5"
    state.parent.mkdir(parents=True)
    write_state(state, {"diameter": np.ones(1000)}, {"seed": 1})
    read_state(state)  # whole, it reads
    _truncate(state)
    with pytest.raises(RuleInputError, match=r"r0\.h5: not a readable HDF5 state.*rule 'realization'"):
        read_state(state)
    table = tmp_path / "results/ci/confined/box/1MPa/n150/r0.summary.csv"
    table.parent.mkdir(parents=True)
    table.write_text("")
    with pytest.raises(RuleInputError, match=r"r0\.summary\.csv: not a readable CSV.*rule 'confine'"):
        read_table(table)
    table.write_text("a,b\n")  # the header alone: a write cut short
    with pytest.raises(RuleInputError, match="without rows"):
        read_table(table)


@pytest.mark.slow
def test_a_rule_given_a_truncated_state_or_restart_says_which_rule_to_rerun(tmp_path):
    for name in ("Snakefile", "workflow", "inputs"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / name)

    def snakemake(*target):
        return subprocess.run([sys.executable, "-m", "snakemake", "--cores", "1", "--configfile",
                               "inputs/studies/ci.yaml", "--", *target], cwd=tmp_path, capture_output=True,
                              text=True, timeout=900)

    realization = tmp_path / "results/ci/realizations/n150/r0.h5"
    assert snakemake(str(realization.relative_to(tmp_path))).returncode == 0
    _truncate(realization)
    box = "results/ci/confined/box/1MPa/n150/r0.h5"
    out = snakemake(box)  # the confinement reads it (rule confine, under the MPI launcher)
    assert out.returncode != 0
    assert "r0.h5: not a readable HDF5 state" in out.stderr and "rule 'realization'" in out.stderr
    assert "Traceback" not in out.stderr
    # a whole realization again, a real confinement, then its restart cut short
    realization.unlink()
    assert snakemake(box).returncode == 0, "the confinement of a whole realization runs"
    _truncate(tmp_path / box.replace(".h5", ".restart"))
    out = snakemake("results/ci/micro/subc/1MPa/n150/r0.h5")
    assert out.returncode != 0
    assert "r0.restart: LAMMPS cannot read it as a restart" in out.stderr and "rule 'confine'" in out.stderr
    assert "Traceback" not in out.stderr
