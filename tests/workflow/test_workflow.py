"""The workflow: every study dry-runs; the ci study runs end to end with real LAMMPS runs."""
import hashlib
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT
from dem.config import config_hash, load_config, load_study_files
from dem.provenance import read_provenance


def snakemake(*args, cwd=ROOT, timeout=3600):
    return subprocess.run([sys.executable, "-m", "snakemake", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def test_the_scaling_study_probes_each_size_with_its_own_realizations():
    """inputs/studies/scaling.yaml: ensembles.realizations [8, 4, 2] for sizes 1e3, 1e4, 1e5 gives
    that many probe jobs of each size, and its homogenization target needs nothing else."""
    out = snakemake("-n", "-F", "--cores", "1", "homogenization", "subc_summary",
                    "--configfile", "inputs/studies/scaling.yaml")
    assert out.returncode == 0, out.stderr[-3000:]
    for n, count in {1000: 8, 10000: 4, 100000: 2}.items():
        outputs = {line.split()[1] for line in out.stdout.splitlines()
                   if line.strip().startswith("output:") and f"results/scaling/probes/5MPa/n{n}/" in line}
        assert outputs == {f"results/scaling/probes/5MPa/n{n}/r{r}.csv" for r in range(count)}, (n, sorted(outputs))
    assert "/confined/periodic/" not in out.stdout
    for rule in ("isotropic_path", "hep_bulk_calibration", "accuracy_run"):
        assert f"rule {rule}:" not in out.stdout, rule


@pytest.mark.parametrize("study", ["demo", "ci", "paper"])
def test_every_study_dry_runs(study):
    out = snakemake("-n", "-F", "--cores", "1", "--configfile", f"inputs/studies/{study}.yaml")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "confine" in out.stdout and "ensemble_summary" in out.stdout
    # the partition stage: parent cut, probe jobs of subdomains (grouped per k) and one per
    # periodic cell, comparison
    for rule in ("partition_parent", "partition_subdomain_probes", "partition_periodic_probes",
                 "partition_comparison"):
        assert f"rule {rule}:" in out.stdout or f"localrule {rule}:" in out.stdout, rule
    # every k of partition.k: its k^3 subdomains in ceil(k^3 / subdomains_per_job) jobs
    jobs = {"demo": {2: 1}, "ci": {2: 1}, "paper": {8: 8, 17: 77}}[study]
    for k, count in jobs.items():
        outputs = [line for line in out.stdout.splitlines()
                   if line.strip().startswith("output:") and f"partition/k{k}/probes/b" in line]
        assert len(outputs) == count, (k, count)
        assert f"partition/k{k}/subdomains/s{k ** 3 - 1}.h5" in out.stdout
    # double-porosity variants (finite_strain.internal_porosity): one extra isotropic crushing
    # path per non-zero value (demo: 0.2; paper: 0.1 and 0.2), none in ci (0 only: the run itself)
    extra = out.stdout.count("rule internal_porosity_path:") + out.stdout.count("localrule internal_porosity_path:")
    assert extra == {"demo": 1, "ci": 0, "paper": 2}[study]
    assert "rule internal_porosity_variants:" in out.stdout or "localrule internal_porosity_variants:" in out.stdout


def test_default_study_is_demo():
    out = snakemake("-n", "-F", "--cores", "1")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "results/demo/" in out.stdout


def report_categories(path):
    """The figure list per report category, read from the report's embedded JSON."""
    import json
    import re
    text = path.read_text()
    match = re.search(r"var categories = (\{.*?\});\s*</script>", text, re.S)
    assert match, "no category table in the report"
    return json.loads(match.group(1))


@pytest.fixture
def project_copy(tmp_path):
    for name in ("Snakefile", "workflow", "inputs"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / name)
    return tmp_path


@pytest.mark.slow
def test_ci_study_runs_end_to_end_and_one_rule_reruns_alone(project_copy):
    out = snakemake("--cores", "2", "--configfile", "inputs/studies/ci.yaml", cwd=project_copy)
    assert out.returncode == 0, out.stderr[-5000:]
    table = pd.read_csv(project_copy / "results/ci/tables/confinement_summary.csv")
    # 2 boundaries x 1 confinement x 2 sizes x 2 realizations, all at sigma_c within 1 %
    assert len(table) == 8
    assert ((table.mean_stress_Pa - table.sigma_c_Pa).abs() / table.sigma_c_Pa < 0.01).all()
    assert (table.lost_atoms == 0).all()
    assert (project_copy / "results/ci/figures/window_size_and_porosity.png").stat().st_size > 10_000
    # a state, a table and a figure name the study file they were made from, byte for byte
    study_file = {"path": "inputs/studies/ci.yaml",
                  "sha256": hashlib.sha256((project_copy / "inputs/studies/ci.yaml").read_bytes()).hexdigest()}
    study_hash = config_hash(load_study_files([project_copy / "inputs/studies/ci.yaml"]))
    for output in ("confined/box/1MPa/n150/r0.h5", "tables/confinement_summary.csv",
                   "figures/window_size_and_porosity.png"):
        record = read_provenance(project_copy / "results/ci" / output)
        assert record["study_files"] == [study_file] and record["study_hash"] == study_hash, (output, record)
    # homogenization: every realization has KUBC and SUBC moduli; positive, finite
    moduli = pd.read_csv(project_copy / "results/ci/homogenization/moduli.csv")
    assert len(moduli) == 2 * 2 * 2 * 2  # sizes x realizations x boundaries x kinds
    secant = moduli[moduli.kind == "secant"]
    assert (secant[["E", "G", "K"]] > 0).all().all()
    # tangent moduli from the unloading half of each probe: positive under KUBC; under SUBC the
    # tangent volumetric compliance of a 150-grain window is within its own noise (realization
    # 0: K -3.1 GPa against a secant 0.32 GPa, on this code and on the code before it), so only
    # its E and G are held positive here (the K estimator is open in the physics issue)
    tangent = moduli[moduli.kind == "tangent"]
    assert (tangent[tangent.boundary == "KUBC"][["E", "G", "K"]] > 0).all().all()
    assert (tangent[["E", "G"]] > 0).all().all()
    # Hill's order on the ensemble means (kinematic boundaries above static ones, for every
    # modulus and both kinds); per-realization violations are the table's to count, not asserted
    means = moduli.groupby(["kind", "n", "boundary"])[["E", "G", "K"]].mean()
    for kind in ("secant", "tangent"):
        for n in (150, 300):
            assert (means.loc[(kind, n, "KUBC")] > means.loc[(kind, n, "SUBC")]).all(), means
    violations = pd.read_csv(project_copy / "results/ci/homogenization/kubc_below_subc.csv")
    assert {"n", "kind", "realization", "modulus", "KUBC", "SUBC"} <= set(violations.columns)
    # the bounds close with n: the secant E and G ratios of the 300-grain ensemble lie below the
    # 150-grain ones with non-overlapping 95 % bootstrap intervals (a one-sided test at 2.5 % or
    # stricter); K, whose SUBC estimate is the noisiest, by its point estimate
    ratios = pd.read_csv(project_copy / "results/ci/homogenization/bound_ratios.csv")
    secant_ratios = ratios[ratios.kind == "secant"].set_index(["modulus", "n"])
    for m in ("E", "G"):
        assert secant_ratios.loc[(m, 300), "ci_high"] < secant_ratios.loc[(m, 150), "ci_low"], secant_ratios
    assert secant_ratios.loc[("K", 300), "ratio"] < secant_ratios.loc[("K", 150), "ratio"]
    # the window-size law of the boxes (w = c n^(1/3)) and the dissertation's RVE read through it
    rve = pd.read_csv(project_copy / "results/ci/homogenization/rve_size.csv")
    # w^3 = n v / (1 - porosity): 1/3, moved by porosity drifting with n (a drift of 0.05 over the
    # doubling 150 -> 300 moves it by about 0.04); the band allows twice that
    assert rve.window_law_exponent.between(0.25, 0.42).all()
    assert (rve.reference_window_n > 0).all() and (rve.reference_n_window_mm > 0).all()
    # partition against periodic cells: 2^3 subdomains and 2 periodic cells (ci.yaml, k = [2]),
    # KUBC and SUBC, every subdomain held at sigma_c within the SUBC probe scene's stress
    # tolerance, every statistic finite
    comparison = pd.read_csv(project_copy / "results/ci/partition/partition_versus_periodic.csv")
    tol = load_config(project_copy / "inputs/scenes/subc_probe.yaml", "scene")["equilibrium"]["stress_tolerance"]
    assert (comparison.k == 2).all() and set(comparison.boundary) == {"kubc", "subc"}
    for col in ("held_stress_ratio_partition_min", "held_stress_ratio_partition_max"):
        assert ((comparison[col] - 1.0).abs() <= tol).all()
    assert len(comparison) == 2 * 2 * 3  # boundaries x kinds x moduli
    assert (comparison.n_partition + comparison.n_excluded_partition == 8).all() and (comparison.n_periodic == 2).all()
    assert comparison[["mean_partition_Pa", "mean_periodic_Pa", "wasserstein_Pa", "ks_pvalue"]].notna().all().all()
    variants = pd.read_csv(project_copy / "results/ci/tables/internal_porosity.csv")
    # without intra-granular pores the total porosity is the inter-granular one (the two are
    # computed from different sums: equal to round-off, 1e-12)
    assert (variants.internal_porosity == 0.0).all()
    assert np.allclose(variants.total_porosity, variants.porosity, rtol=1e-12, atol=0)
    crushing = pd.read_csv(project_copy / "results/ci/tables/crushing_by_pressure.csv")
    assert set(crushing.level_Pa) == {5e6, 20e6}  # finite_strain.isotropic_levels_Pa of ci.yaml
    # Table 5.2's shape: the 150-grain crush-ups against the 300-grain one (comminution_sizes, to
    # 5 MPa only): one row. Both ensembles are drawn from the same source PSD and crushed at the
    # same level, so their PSDs differ by sampling and by what little crushed: a few per cent of
    # the median diameter (the dissertation's Table 5.2: 0.9-3.9 % between ensembles of 1e3-1e5
    # grains; pools of 300 grains add sampling noise, hence the wider 10 %), not zero
    wasserstein = pd.read_csv(project_copy / "results/ci/tables/psd_wasserstein.csv")
    assert list(zip(wasserstein.level_Pa, wasserstein.n_a, wasserstein.n_b)) == [(5e6, 150, 300)]
    assert 0 < wasserstein.wasserstein_percent.iloc[0] < 10
    # comminuted (20 MPa PSD) against virgin ensembles: both at 1 MPa, n = 150, kinds x moduli each
    comminuted = pd.read_csv(project_copy / "results/ci/comminuted/comminuted_vs_virgin.csv")
    assert len(comminuted) == 2 * 2 * 3
    secant = comminuted[comminuted.kind == "secant"]
    assert (secant[["KUBC_mean_Pa", "SUBC_mean_Pa", "ratio"]] > 0).all().all()
    # a tangent mean can be pulled below zero by one realization's SUBC tangent K (see the
    # moduli above); the table must then count that realization
    assert (comminuted.KUBC_mean_Pa > 0).all()
    negative = comminuted[comminuted.SUBC_mean_Pa <= 0]
    assert (negative.kind == "tangent").all() and (negative.SUBC_nonpositive >= 1).all(), negative
    # every rule left a log and a benchmark
    assert list((project_copy / "logs/ci/confined").rglob("*.log"))
    assert list((project_copy / "benchmarks/out/ci/confined").rglob("*.tsv"))
    # the HTML report has every stage's figures, grouped by stage
    report = project_copy / "results/ci/report.html"
    rep = snakemake("--report", str(report), "--configfile", "inputs/studies/ci.yaml", cwd=project_copy)
    assert rep.returncode == 0, rep.stderr[-3000:]
    categories = report_categories(report)
    expected = {"Ensembles": 1, "Micro-boundaries": 1, "Homogenization": 6, "Finite strain": 2, "Crushing": 2,
                "HEP model": 10, "Partitioning": 2, "Comminuted ensembles": 2, "Accuracy and cost": 2}
    for stage, count in expected.items():
        figures = [f for group in categories.get(stage, {}).values() for f in group]
        assert len(figures) >= count, (stage, figures)
        for f in figures:  # figures are real images; tables have at least their header (none may be empty)
            assert (project_copy / f).stat().st_size > (5_000 if f.endswith(".png") else 20), f
    # the whole study once more: nothing to do
    noop = snakemake("-n", "--cores", "1", "--configfile", "inputs/studies/ci.yaml", cwd=project_copy)
    assert noop.returncode == 0, noop.stderr[-3000:]
    assert "Nothing to be done" in noop.stdout + noop.stderr
    # one knob of the KUBC probe scene changed: exactly the jobs that use that scene, and the
    # tables gathered from them, are to be redone (Snakemake sees the scene through the rules'
    # params), none of the confinements, paths or HEP steps
    scene = project_copy / "inputs/scenes/kubc_probe.yaml"
    text = scene.read_text()
    assert "probe_strain:" in text
    scene.write_text(text.replace("probe_strain:", "probe_strain: 2.0e-4 #", 1))
    knob = snakemake("-n", "--cores", "1", "--configfile", "inputs/studies/ci.yaml", cwd=project_copy)
    assert knob.returncode == 0, knob.stderr[-3000:]
    jobs = dry_run_job_counts(knob.stdout)
    assert jobs.get("moduli_probes") == 4  # 2 sizes x 2 realizations at 1 MPa
    assert jobs.get("partition_subdomain_probes", 0) >= 1
    untouched = {"source_model", "realization", "confine", "subc_confine", "subc_summary", "ensemble_summary",
                 "isotropic_path", "ctc_path", "energy_books", "partition_parent", "partition_periodic_probes",
                 "hep_library_curves", "hep_bulk_calibration", "hep_deviatoric_calibration"}
    assert not untouched & set(jobs), jobs

    scene.write_text(text)  # back to the study as run
    # rerun one realization's confinement alone by naming its output
    target = "results/ci/confined/periodic/1MPa/n150/r1.summary.csv"
    again = snakemake("--cores", "1", "--configfile", "inputs/studies/ci.yaml", "--forcerun", "confine",
                      "--allowed-rules", "confine", "--", target, cwd=project_copy)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "1 of 1 steps" in again.stderr

def dry_run_job_counts(stdout: str) -> dict:
    """{rule: job count} from the 'Job stats' table of a Snakemake dry run."""
    lines = stdout.split("Job stats:", 1)[1].splitlines()
    counts = {}
    for line in lines[3:]:
        parts = line.split()
        if len(parts) != 2 or not parts[1].isdigit():
            break
        counts[parts[0]] = int(parts[1])
    return counts


@pytest.mark.slow
def test_paper_study_dry_runs_on_the_slurm_profile_with_mpi_tasks():
    """The cluster path: the paper study through the SLURM executor plugin's profile.

    Realizations of n >= mpi.min_grains (1e5 in paper.yaml) run LAMMPS on mpi.tasks ranks:
    3 sizes (1e5, 1e6, 5e6) x 100 realizations x 7 confinements x 2 boundaries = 4200
    confinements, and as many SUBC confinements and probe sets as there are box confinements
    (2100 each); the comminuted ensembles of those sizes, 5 levels (each at its own
    confinement) x 3 sizes x 100 realizations, add 1500 each of box confinement, SUBC
    confinement and probe sets; and the crush-up paths of Table 5.2's 1e5-grain comminuted PSD
    (finite_strain.comminution_sizes: 10 realizations) are 10 isotropic paths.
    """
    out = snakemake("-n", "-F", "-p", "--profile", "workflow/profiles/slurm", "--configfile",
                    "inputs/studies/paper.yaml")
    assert out.returncode == 0, out.stderr[-3000:]
    text = out.stdout + out.stderr
    assert text.count("mpi=srun, tasks=16") == 4200 + 1500 + 2 * (2100 + 1500) + 10
    for command in ("confine", "subc-confine", "moduli-probes"):
        assert f"srun -n 16 python -m dem.cli {command} --tasks 16" in text, command
