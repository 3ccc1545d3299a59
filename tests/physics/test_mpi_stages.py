"""Every MPI stage kind on 2 ranks against 1 rank: periodic probes, isotropic and CTC paths,
the crushing path, the energy audit, the partition subdomain probes and the accuracy sweep's
runs, each run as its rule
runs it (``mpiexec -n N python -m dem.cli <command> --tasks N``).

Two ranks sum forces in another order, and a granular run carries that rounding to another
trajectory, so a 2-rank run is compared with the 1-rank run of the same start against the
realization scatter: the range of the same quantity over three serial realizations (three
subdomains for the partition).  Where both runs start from one state and run a few thousand
steps (the probes) the difference is rounding carried by a jammed packing, bounded by 1e-2 as
in test_mpi.py.  The crushing books close to 1e-9 of the initial mass on both (the bound the
replacement itself enforces, dem.fragmentation).
"""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT
from dem.cloud import draw_realization, write_source_model
from dem.config import load_config
from dem.material import Material
from dem.state import read_state, write_state

MPIEXEC = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")
pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="mpiexec of the mpich wheel not found")
MATERIAL = ROOT / "inputs/materials/eglin_sand.yaml"
REALIZATIONS = 3
N_GRAINS = 300
SIGMA_START = 1.0e6  # Pa, the ci study's finite_strain.start_confinement_Pa


def cli(ranks, command, *args):
    """``python -m dem.cli command --tasks ranks args`` under ``mpiexec -n ranks``."""
    done = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, "-m", "dem.cli", command, "--tasks", str(ranks),
                           *map(str, args)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def scene_json(name, **changes):
    scene = load_config(ROOT / f"inputs/scenes/{name}.yaml", "scene")
    for section, values in changes.items():
        scene[section] = {**scene[section], **values}
    return json.dumps(scene)


def within_scatter(value, serial, what):
    """|value - serial[0]| no larger than the range of the serial realizations (which must be > 0)."""
    serial = np.asarray(serial, dtype=float)
    spread = serial.max() - serial.min()
    assert spread > 0, (what, serial)
    assert abs(value - serial[0]) <= spread, (what, value, serial)


@pytest.fixture(scope="module")
def confined(tmp_path_factory):
    """Three realizations of 300 grains confined (1 rank) in a periodic cell at 1 MPa: their
    state/restart prefixes."""
    d = tmp_path_factory.mktemp("mpi_stages")
    write_source_model(d / "source.h5", Material.from_yaml(MATERIAL), 20_000, seed=5, chunk=10_000)
    prefixes = []
    for r in range(REALIZATIONS):
        write_state(d / f"r{r}.h5", draw_realization(d / "source.h5", N_GRAINS, seed=5, realization=r), {"realization": r})
        out = d / f"confined_r{r}"
        cli(1, "confine", "--realization", d / f"r{r}.h5", "--scene-file", ROOT / "inputs/scenes/periodic_confine.yaml",
            "--material-file", MATERIAL, "--sigma-c", SIGMA_START, "--study", "mpi-stages", "--seed", 5, "--bins", 2, 2,
            "--realization-index", r, "--state", f"{out}.h5", "--restart", f"{out}.restart", "--summary", f"{out}.csv",
            "--history", f"{out}.history.csv", "--log", f"{out}.log")
        prefixes.append(out)
    return d, prefixes


def path_runs(confined, scene, tag, *path_args):
    """The path of ``scene`` (JSON) from every serial realization on 1 rank and from
    realization 0 on 2 ranks: (summaries [r0, r1, r2], 2-rank summary, histories likewise,
    2-rank PSD file)."""
    d, prefixes = confined
    out = {}
    for r, ranks in [(0, 2)] + [(r, 1) for r in range(REALIZATIONS)]:  # a 2-rank failure shows first
        name = d / f"{tag}_r{r}_np{ranks}"
        cli(ranks, "path", "--state", f"{prefixes[r]}.h5", "--restart", f"{prefixes[r]}.restart", "--study", "mpi-stages",
            "--seed", 5, "--material-file", MATERIAL, "--scene", scene, "--realization-index", r, *path_args,
            "--history", f"{name}.history.csv", "--summary", f"{name}.csv", "--psd", f"{name}.psd.h5",
            "--log", f"{name}.log")
        out[(r, ranks)] = (pd.read_csv(f"{name}.csv").iloc[0], pd.read_csv(f"{name}.history.csv"), f"{name}.psd.h5")
    serial = [out[(r, 1)] for r in range(REALIZATIONS)]
    return [s[0] for s in serial], out[(0, 2)][0], [s[1] for s in serial], out[(0, 2)][1], out[(0, 2)][2]


LEVELS = ["--levels", 5.0e6, 20.0e6, "--unload"]


@pytest.fixture(scope="module")
def isotropic(confined):
    """Isotropic path 1 -> 5 -> 20 MPa, with the energy audit (every 20 steps, the ci study's)."""
    return path_runs(confined, scene_json("isotropic"), "iso", *LEVELS, "--energy-every", 20)


@pytest.mark.slow
def test_two_rank_isotropic_path_agrees_with_one_rank_within_scatter(isotropic):
    """Volumetric strain and porosity at the end of each level within the realization range;
    every level ends at its target within the scene's stress tolerance on 2 ranks too."""
    serial, parallel, serial_hist, parallel_hist, _ = isotropic
    tol = load_config(ROOT / "inputs/scenes/isotropic.yaml", "scene")["equilibrium"]["stress_tolerance"]
    within_scatter(parallel.final_volumetric_strain, [s.final_volumetric_strain for s in serial], "volumetric strain")
    ends = lambda h: h.groupby("stage").tail(1).set_index("stage")  # noqa: E731
    for stage in ends(serial_hist[0]).index:
        within_scatter(ends(parallel_hist).loc[stage, "porosity"], [ends(h).loc[stage, "porosity"] for h in serial_hist],
                       f"porosity at {stage}")
    for stage, row in ends(parallel_hist).iterrows():
        target = {"load_5MPa": 5.0e6, "load_20MPa": 20.0e6}.get(stage)
        if target is not None:
            for axis in ("xx", "yy", "zz"):
                assert abs(-row[f"stress_{axis}_Pa"] / target - 1) < tol, (stage, axis)  # tension positive
    assert parallel.n_grains == N_GRAINS


@pytest.mark.slow
def test_two_rank_energy_audit_closes_and_agrees_with_one_rank_within_scatter(isotropic):
    """The energy books of the audited isotropic path: on 2 ranks (contacts gathered from both
    ranks, each once) the books close as on one (relative residual below 0.05, the bound of
    test_energy.py's audited paths), and the boundary work and the stored normal energy lie
    within the realization range."""
    serial, parallel, serial_hist, parallel_hist, _ = isotropic
    for summary in (*serial, parallel):
        assert abs(summary.energy_relative_residual) < 0.05
    for column in ("work_J", "stored_normal_J"):
        value = parallel_hist[column].iloc[-1]
        assert value > 0
        within_scatter(value, [h[column].iloc[-1] for h in serial_hist], column)


@pytest.mark.slow
def test_two_rank_ctc_path_agrees_with_one_rank_within_scatter(confined):
    """CTC at 5 MPa to 3 % axial strain: q and volumetric strain at the end within the
    realization range; the lateral stress held within 1 % (the paths' bound) on 2 ranks too."""
    serial, parallel, _, _, _ = path_runs(confined, scene_json("ctc"), "ctc", "--sigma-c", 5.0e6,
                                          "--axial-strain", 0.03)
    assert parallel.max_lateral_error < 0.01
    for column in ("final_q_Pa", "final_volumetric_strain"):
        within_scatter(parallel[column], [s[column] for s in serial], column)


@pytest.mark.slow
def test_two_rank_crushing_path_agrees_with_one_rank_and_conserves_mass(confined):
    """Isotropic crushing path 1 -> 20 -> 40 MPa: the crushed mass fraction on 2 ranks within
    the realization range, grains broken on both, the mass books closed to 1e-9 of the initial
    mass on both, and every grain id of the final PSD unique (fragments made once, on their
    owning rank)."""
    import h5py

    serial, parallel, _, _, psd = path_runs(confined, scene_json("isotropic_crushing"), "crush",
                                            "--levels", 20.0e6, 40.0e6, "--unload")
    for summary in (*serial, parallel):
        assert summary.n_broken > 0 and summary.n_fragments > 0
        assert abs(summary.mass_closure) < 1e-9
    within_scatter(parallel.crushed_mass_fraction, [s.crushed_mass_fraction for s in serial], "crushed mass fraction")
    radius = read_state(f"{confined[1][0]}.h5")[0]["radius"]
    initial = Material.from_yaml(MATERIAL).density * 4.0 / 3.0 * np.pi * float(np.sum(radius ** 3))
    with h5py.File(psd) as h5:
        last = h5[sorted(h5.keys())[-1]]
        ids = np.asarray(last["id"])
        assert ids.size > N_GRAINS and ids.size == np.unique(ids).size
        # the book masses of the grains of the last snapshot plus the fines off the DEM are the
        # mass of the confined state's grains
        held = float(np.sum(last["mass"])) + float(last.attrs["unresolved_mass_kg"])
        assert abs(held - initial) < 1e-9 * initial


@pytest.mark.slow
def test_two_rank_accuracy_runs_agree_with_one_rank_within_scatter(tmp_path):
    """The accuracy sweep's runs under MPI (rule accuracy_ensemble_run, as the paper's 1e4-grain
    sweep runs them): ensemble realization 0 confined on 2 ranks against realizations 0-2 on 1
    rank.  Porosity and coordination number within the realization range, the mean stress at
sigma_c within the stress tolerance; the
    measurement written once (rank 0) and the run's work folder removed."""
    settings = {"n_grains": N_GRAINS, "sigma_c_Pa": SIGMA_START, "seed": 5,
                "property_bins": {"youngs_modulus": 2, "friction": 2}, "ensemble": {"n_grains": N_GRAINS}}
    scene = scene_json("periodic_confine")
    runs = {}
    for index, ranks in [(0, 2), (0, 1), (1, 1), (2, 1)]:
        out = tmp_path / f"e{index}_np{ranks}.json"
        cli(ranks, "accuracy-ensemble", "--settings", json.dumps(settings), "--material-file", MATERIAL,
            "--scene", scene, "--index", index, "--output", out, "--log", tmp_path / f"e{index}_np{ranks}.log")
        assert not out.with_suffix(".work").exists(), "the work folder of a finished run is removed"
        runs[(index, ranks)] = json.loads(out.read_text())
    assert sorted(p.name for p in tmp_path.glob("*.json*")) == sorted(f"e{i}_np{r}.json" for i, r in runs)
    parallel, serial = runs[(0, 2)], [runs[(i, 1)] for i in range(REALIZATIONS)]
    for metric in ("porosity", "coordination_number"):
        within_scatter(parallel[metric], [s[metric] for s in serial], metric)
    # the servo ends each run at sigma_c within the scene's stress tolerance, on any rank count
    tol = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")["equilibrium"]["stress_tolerance"]
    assert abs(parallel["mean_stress_Pa"] / SIGMA_START - 1) <= tol, parallel


@pytest.mark.slow
def test_two_rank_periodic_probes_agree_with_one_rank(confined):
    """Periodic-cell probes of one confined state on 2 ranks against 1 rank: within 1e-2
    (rounding carried by the probes, module doc) and within the realization range."""
    d, prefixes = confined
    scene = scene_json("periodic_probe")
    tables = {}
    for r, ranks in [(r, 1) for r in range(REALIZATIONS)] + [(0, 2)]:
        out = d / f"pp_r{r}_np{ranks}.csv"
        cli(ranks, "periodic-probes", "--state", f"{prefixes[r]}.h5", "--restart", f"{prefixes[r]}.restart",
            "--study", "mpi-stages", "--seed", 5, "--material-file", MATERIAL, "--scene", scene,
            "--sigma-c", SIGMA_START, "--realization-index", r, "--output", out, "--log", d / f"pp_r{r}_np{ranks}.log")
        tables[(r, ranks)] = pd.read_csv(out).set_index("modulus_kind")
    for kind in ("secant", "tangent"):
        for column in ("K_Pa", "G_Pa", "E_Pa"):
            one, two = tables[(0, 1)].loc[kind, column], tables[(0, 2)].loc[kind, column]
            assert one > 0 and abs(two / one - 1) < 1e-2, (kind, column, one, two)
            within_scatter(two, [tables[(r, 1)].loc[kind, column] for r in range(REALIZATIONS)], (kind, column))


@pytest.mark.slow
def test_two_rank_partition_subdomain_probes_agree_with_one_rank_within_scatter(tmp_path):
    """Subdomain probes of a 600-grain periodic parent cut into 2^3: subdomain 0 on 2 ranks
    against 1 rank, within the range over three subdomains (the partition's realizations);
    held at sigma_c and settled on both, as the rule probes them (KUBC and SUBC sets)."""
    from dem.partition import run_partition_rule

    source = tmp_path / "source.h5"
    write_source_model(source, Material.from_yaml(MATERIAL), 20_000, seed=5, chunk=10_000)
    write_state(tmp_path / "parent.h5", draw_realization(source, 600, seed=5, realization=0), {"realization": 0})
    parent = tmp_path / "confined"
    cli(1, "confine", "--realization", tmp_path / "parent.h5", "--scene-file", ROOT / "inputs/scenes/periodic_confine.yaml",
        "--material-file", MATERIAL, "--sigma-c", SIGMA_START, "--study", "mpi-stages", "--seed", 5, "--bins", 2, 2,
        "--realization-index", 0, "--state", f"{parent}.h5", "--restart", f"{parent}.restart",
        "--summary", f"{parent}.csv", "--history", f"{parent}.history.csv", "--log", f"{parent}.log")
    states = [tmp_path / f"s{s}.h5" for s in range(8)]
    run_partition_rule(f"{parent}.h5", {"study": "mpi-stages", "seed": 5}, MATERIAL,
                       load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene"), [2], states,
                       [tmp_path / "subdomains.csv"], tmp_path / "partition.log")
    scenes = json.dumps([load_config(ROOT / f"inputs/scenes/{n}.yaml", "scene") for n in ("kubc_probe", "subc_probe")])
    tables = {}
    for ranks, batch in ((2, states[:1]), (1, states[:REALIZATIONS])):
        out = tmp_path / f"probes_np{ranks}.csv"
        cli(ranks, "subdomain-probes", "--states", *batch, "--study", "mpi-stages", "--seed", 5,
            "--material-file", MATERIAL, "--probe-scenes", scenes, "--output", out, "--log", tmp_path / f"np{ranks}.log")
        tables[ranks] = pd.read_csv(out).set_index(["subdomain", "boundary", "modulus_kind"])
    tolerance = load_config(ROOT / "inputs/scenes/subc_probe.yaml", "scene")["equilibrium"]["stress_tolerance"]
    for table in tables.values():
        assert (table["status"] == "settled").all()
        assert (abs(table["held_stress_ratio"] - 1) < 2 * tolerance).all()
    for boundary in ("kubc", "subc"):
        for column in ("K_Pa", "G_Pa"):
            within_scatter(tables[2].loc[(0, boundary, "secant"), column],
                           [tables[1].loc[(s, boundary, "secant"), column] for s in range(REALIZATIONS)],
                           (boundary, column))


def test_a_run_stops_when_its_world_is_not_the_task_count(monkeypatch):
    """dem.run.Run compares LAMMPS' world size with the task count the job was given (the
    environment dem.cli --tasks sets): a serial run told it has 2 tasks stops, naming both."""
    from dem.run import TASKS_ENV, Run

    scene = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")
    monkeypatch.setenv(TASKS_ENV, "2")
    with pytest.raises(RuntimeError, match=r"LAMMPS runs on 1 MPI rank\(s\), but the job was given 2 task\(s\)"):
        Run(scene)
    monkeypatch.setenv(TASKS_ENV, "1")
    Run(scene).close()
