"""The paper study's DAG: a dry run through the cluster profile builds every job the study
asks for; its wall and CPU time go to the benchmark table benchmarks/out/dag_build.csv
(benchmarks/dag_build.py), where the time target of the DAG build is followed (not asserted
here: the machine may be shared)."""
import csv
import math

import pytest

from conftest import ROOT, benchmark_module


def dag_build():
    return benchmark_module("dag_build")


@pytest.mark.slow
def test_paper_dag_builds_every_job_and_is_timed_in_the_benchmark_table():
    from dem.config import load_study_files

    bench = dag_build()
    row = bench.dry_run("paper", ROOT)
    bench.append_row(row, ROOT / bench.TABLE)

    study = load_study_files([ROOT / "inputs/studies/paper.yaml"], {})
    sizes, sigmas = study["ensembles"]["sizes"], study["confinements_Pa"]
    n_r = study["ensembles"]["realizations"]
    part, comm, fs = study["partition"], study["comminuted"], study["finite_strain"]
    # periodic cells of the partition comparison: one grain count per k, drawn and confined
    # at partition.confinement_Pa (none of them is an ensemble size)
    cells = len(part["k"]) * part["realizations"]
    assert not {max(2, round(part["n_grains"] / k ** 3)) for k in part["k"]} & set(sizes)
    # comminuted ensembles: each level at its own confinement (pair_with_levels)
    comm_pairs = sum(1 for level in comm["levels_Pa"] for conf in comm["confinements_Pa"]
                     if abs(conf - level) <= 1e-9 * level)
    expected = {
        "realization": len(sizes) * n_r + cells,
        "confine": 2 * len(sigmas) * len(sizes) * n_r + cells,  # box and periodic
        "subc_confine": len(sigmas) * len(sizes) * n_r,
        "moduli_probes": len(sigmas) * len(sizes) * n_r,
        "partition_subdomain_probes": sum(math.ceil(k ** 3 / part["subdomains_per_job"]) for k in part["k"]),
        "comminuted_realization": len(comm["levels_Pa"]) * len(comm["sizes"]) * comm["realizations"],
        "comminuted_confine": comm_pairs * len(comm["sizes"]) * comm["realizations"],
        "comminuted_moduli_probes": comm_pairs * len(comm["sizes"]) * comm["realizations"],
        # isotropic and isotropic_crushing per finite-strain realization, plus the crush-ups of the
        # comminution sizes (Table 5.2)
        "isotropic_path": 2 * len(fs["sizes"]) * fs["realizations"]
        + sum(c["realizations"] for c in fs["comminution_sizes"]),
        "all": 1,
    }
    assert {rule: row["rules"].get(rule) for rule in expected} == expected
    assert row["jobs"] == sum(row["rules"].values())
    # Table 5.2: every pair of sizes crushed to a level gives a row; the paper's sizes and top
    # levels give the dissertation's seven (1e3/1e4/1e5 at 20 MPa, 1e3/1e4 at 50-400 MPa)
    tops = {n: max(fs["isotropic_levels_Pa"]) for n in fs["sizes"]}
    tops.update({c["n_grains"]: c["top_level_Pa"] for c in fs["comminution_sizes"]})
    rows = sum(1 for level in fs["isotropic_levels_Pa"] for a in tops for b in tops
               if a < b and tops[a] >= level and tops[b] >= level)
    assert rows == 7

    with (ROOT / bench.TABLE).open() as f:
        last = list(csv.DictReader(f))[-1]
    assert last["study"] == "paper" and last["profile"] == "slurm" and int(last["jobs"]) == row["jobs"]
    assert float(last["wall_s"]) > 0 and float(last["cpu_s"]) > 0
