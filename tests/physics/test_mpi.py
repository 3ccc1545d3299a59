"""Two MPI ranks: same physics as one rank, and identical micro-boundary forces."""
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
from dem.confine import confine
from dem.state import write_state

MPIEXEC = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")
pytestmark = [pytest.mark.slow, pytest.mark.skipif(MPIEXEC is None, reason="mpiexec of the mpich wheel not found")]


def _cli_confine(tmp_path, realization_file, scene, index, ranks):
    out = tmp_path / f"{scene}_r{index}_np{ranks}"
    cmd = [MPIEXEC, "-n", str(ranks), sys.executable, "-m", "dem.cli", "confine",
           "--realization", str(realization_file), "--scene-file", str(ROOT / f"inputs/scenes/{scene}_confine.yaml"),
           "--material-file", str(ROOT / "inputs/materials/eglin_sand.yaml"), "--sigma-c", "1e6",
           "--study", "mpi-test", "--seed", "5", "--bins", "2", "2", "--realization-index", str(index),
           "--state", f"{out}.h5", "--restart", f"{out}.restart", "--summary", f"{out}.csv",
           "--history", f"{out}.history.csv", "--log", f"{out}.log"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:] + open(f"{out}.log").read()[-3000:]
    return pd.read_csv(f"{out}.csv").iloc[0], f"{out}.restart"


@pytest.fixture(scope="module")
def realizations(tmp_path_factory, eglin):
    d = tmp_path_factory.mktemp("mpi")
    write_source_model(d / "source.h5", eglin, 20_000, seed=5, chunk=10_000)
    paths = []
    for r in range(3):
        p = d / f"r{r}.h5"
        write_state(p, draw_realization(d / "source.h5", 300, seed=5, realization=r), {"realization": r})
        paths.append(p)
    return paths


def test_two_rank_confinement_agrees_with_serial_within_ensemble_scatter(tmp_path, realizations):
    """Porosity and coordination of realization 0 on 2 ranks versus 1 rank.

    Floating-point sums run in another order on two ranks, so the trajectories part; what must
    hold is that the difference is no larger than the spread between serial realizations of
    the same size (here: the range over 3 realizations, stated in the assertion).
    """
    serial = [_cli_confine(tmp_path, p, "periodic", r, 1)[0] for r, p in enumerate(realizations)]
    parallel, _ = _cli_confine(tmp_path, realizations[0], "periodic", 0, 2)
    assert abs(parallel.mean_stress_Pa - 1e6) / 1e6 < 0.01
    for column in ("porosity", "coordination_number"):
        values = np.array([s[column] for s in serial])
        spread = values.max() - values.min()
        assert abs(parallel[column] - serial[0][column]) <= spread, (column, parallel[column], values)


def test_boundary_forces_identical_on_one_and_two_ranks(tmp_path, realizations):
    """SUBC forces f_q = sigma . A_q written into per-atom data: the same on 1 and 2 ranks.

    At the first update both runs see the same restart, so the geometry and every force must
    agree to rounding (1e-12 relative).  (Later the trajectories part by floating-point
    summation order, as any two granular runs do, so later forces are not compared.)
    The 500 coupled steps check that the two-rank run keeps going with its scattered data.
    Rank 0 alone computes the surface (one alpha-shape computation per update) and the
    other rank takes it from the broadcast.
    """
    _, restart = _cli_confine(tmp_path, realizations[0], "box", 0, 1)
    scene = ROOT / "inputs/scenes/subc_confine.yaml"
    results = []
    for ranks in (1, 2):
        out = tmp_path / f"forces_np{ranks}.npz"
        done = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, str(ROOT / "tests/physics/mpi_boundary_forces.py"),
                               restart, str(scene), "1e6", str(out)], capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-3000:]
        results.append(np.load(out))
    one, two = results
    np.testing.assert_array_equal(one["ids_first"], two["ids_first"])
    scale = np.abs(one["first"]).max()
    assert scale > 0
    np.testing.assert_allclose(two["first"], one["first"], rtol=0, atol=1e-12 * scale)
    assert np.count_nonzero(np.linalg.norm(one["first"], axis=1)) == len(one["ids_first"])
    assert np.isfinite(two["later"]).all() and np.abs(two["later"]).max() > 0
    for run in (one, two):
        assert run["n_updates"] >= 1
        by_rank = run["computations_by_rank"]
        np.testing.assert_array_equal(by_rank, [run["n_updates"]] + [0] * (len(by_rank) - 1))


def _cli(ranks, command, *args):
    done = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, "-m", "dem.cli", command,
                           "--tasks", str(ranks), *map(str, args)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]


def _subc(tmp_path, box_restart, ranks, tag):
    """SUBC confinement of a box-confined state at 1 MPa on ``ranks`` ranks: (summary row, state prefix)."""
    box = box_restart.replace(".restart", "")
    out = tmp_path / f"subc_{tag}_np{ranks}"
    _cli(ranks, "subc-confine", "--box-state", f"{box}.h5", "--box-restart", box_restart,
         "--scene-file", ROOT / "inputs/scenes/subc_confine.yaml",
         "--material-file", ROOT / "inputs/materials/eglin_sand.yaml", "--sigma-c", "1e6", "--study", "mpi-test",
         "--seed", "5", "--state", f"{out}.h5", "--restart", f"{out}.restart", "--history", f"{out}.history.csv",
         "--summary", f"{out}.csv", "--surface", f"{out}.vtk", "--grains", f"{out}.dump", "--log", f"{out}.log")
    return pd.read_csv(f"{out}.csv").iloc[0], out


def _probes(tmp_path, subc, ranks, tag):
    """The KUBC and SUBC probe sets of a SUBC state on ``ranks`` ranks, indexed by (boundary, kind)."""
    probes = tmp_path / f"probes_{tag}_np{ranks}.csv"
    _cli(ranks, "moduli-probes", "--state", f"{subc}.h5", "--restart", f"{subc}.restart",
         "--scene-files", ROOT / "inputs/scenes/kubc_probe.yaml", ROOT / "inputs/scenes/subc_probe.yaml",
         "--material-file", ROOT / "inputs/materials/eglin_sand.yaml", "--sigma-c", "1e6", "--study", "mpi-test",
         "--realization-index", "0", "--output", probes, "--log", tmp_path / f"probes_{tag}_np{ranks}.log")
    return pd.read_csv(probes).set_index(["boundary", "modulus_kind"])


MODULI = [(key, column) for key in (("kubc", "secant"), ("subc", "secant")) for column in ("E_Pa", "G_Pa", "K_Pa")]


def test_two_rank_subc_confinement_and_probes_agree_with_serial_within_ensemble_scatter(tmp_path, realizations):
    """SUBC confinement and KUBC/SUBC probes on 2 ranks against 1 rank.

    From the same SUBC state the probes on two ranks differ from one rank only by the order of
    floating-point sums, which a probe of a few thousand steps in a jammed packing carries to
    1e-7 (KUBC) and 1e-4 (SUBC) of the moduli (measured on 150 grains); 1e-2 bounds that with
    room, and is far below the realization scatter.  The whole chain on two ranks ends in
    another packing (the confinement is chaotic), whose moduli must lie within the range of
    three serial realizations.
    """
    boxes = [_cli_confine(tmp_path, realizations[r], "box", r, 1)[1] for r in range(3)]
    serial = [_subc(tmp_path, boxes[r], 1, f"r{r}") for r in range(3)]
    serial_moduli = [_probes(tmp_path, serial[r][1], 1, f"r{r}") for r in range(3)]
    same_state = _probes(tmp_path, serial[0][1], 2, "r0_serial_state")
    for key, column in MODULI:
        assert abs(same_state.loc[key, column] / serial_moduli[0].loc[key, column] - 1) < 1e-2, (key, column)
    # the SUBC state is held at sigma_c on both: the stress is the servo's, not the packing's
    tolerance = load_config(ROOT / "inputs/scenes/subc_confine.yaml", "scene")["equilibrium"]["stress_tolerance"]
    parallel, subc2 = _subc(tmp_path, boxes[0], 2, "r0")
    for summary in (parallel, serial[0][0]):
        assert abs(summary.contact_mean_stress_Pa - 1e6) / 1e6 < 2 * tolerance
    chain = _probes(tmp_path, subc2, 2, "r0")
    for key, column in MODULI:
        values = [m.loc[key, column] for m in serial_moduli]
        assert min(values) - (max(values) - min(values)) <= chain.loc[key, column] <= max(values) + (
            max(values) - min(values)), (key, column, chain.loc[key, column], values)


def test_a_run_that_does_not_get_its_mpi_ranks_stops(tmp_path):
    # what an srun that does not reach the mpich wheel's MPI does: N serial copies, each world size 1
    done = subprocess.run([sys.executable, "-m", "dem.cli", "confine", "--tasks", "2", "--realization", "x.h5",
                           "--scene-file", "s", "--material-file", "m", "--study", "s", "--state", "o.h5",
                           "--restart", "o.r", "--summary", "o.csv", "--history", "h.csv", "--log", "o.log",
                           "--sigma-c", "1e6", "--seed", "1", "--bins", "2", "2", "--realization-index", "0"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2
    assert "LAMMPS runs on 1 MPI rank(s), but the job was given 2 task(s)" in done.stderr
    assert "Traceback" not in done.stderr
