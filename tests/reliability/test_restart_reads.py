"""Restart reads: the same confined state started from its restart in many separate processes
comes back with the contact forces it was written with, under SUBC, KUBC and periodic cells.

Cause of the fault once seen in about one start in ten (mean stress half of sigma_c, binning
errors): pair granular read back from a restart has no pairwise cutoff ("master list distance
cutoff = 0" in the LAMMPS log), so the neighbour bins collapse and contacts with periodic images
are missed.  dem.engine.restart_commands now always issues the pair model again; the
``--without-pair-reissue`` starts below show the fault the count would catch.
"""
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from conftest import ROOT, scene_copy

HERE = ROOT / "tests/reliability"
STARTS_PER_KIND = 34  # 102 process starts in all


def _confined_states(work, material):
    """(kind -> (restart, state h5, scene yaml, contact virial written)) for 200 Eglin grains at 1 MPa."""
    from dem.cloud import draw_realization, write_source_model
    from dem.confine import confine
    from dem.engine import AtomTypes
    from dem.micro_run import subc_confine
    from dem.state import write_state

    src = work / "source.h5"
    write_source_model(src, material, 20_000, seed=4, chunk=20_000)
    grains = draw_realization(src, 200, seed=4, realization=0)
    bins = {"youngs_modulus": 2, "friction": 2}
    out = {}
    box = confine(grains, material, scene_copy("box_confine"), 1.0e6, bins, seed=5, workdir=work / "box",
                  restart_path=str(work / "box.restart"), progress=lambda m: None)
    write_state(work / "box.h5", box.arrays, {})
    types = AtomTypes.from_state(box.arrays, material.poisson_ratio, material.restitution)
    run, _ = subc_confine(str(work / "box.restart"), scene_copy("subc_confine"), 1.0e6, material.density,
                          progress=lambda m: None, types=types)
    with run:
        virial = run.write_restart(str(work / "subc.restart"))
    for kind in ("subc", "kubc"):
        out[kind] = (work / "subc.restart", work / "box.h5", ROOT / f"inputs/scenes/{kind}_probe.yaml", virial)
    cell = confine(grains, material, scene_copy("periodic_confine"), 1.0e6, bins, seed=5, workdir=work / "cell",
                   restart_path=str(work / "cell.restart"), progress=lambda m: None)
    write_state(work / "cell.h5", cell.arrays, {})
    out["periodic"] = (work / "cell.restart", work / "cell.h5", ROOT / "inputs/scenes/periodic_probe.yaml",
                       cell.contact_virial)
    return out


def _start(kind, restart, state, scene, *extra):
    done = subprocess.run([sys.executable, str(HERE / "restart_read_once.py"), kind, str(restart), str(state),
                           str(scene), *extra], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return np.array(json.loads(done.stdout.strip().splitlines()[-1])["virial_J"])


def _mismatches(kind, spec, starts, *extra):
    from dem.engine import RestartMismatch, check_restart_read
    restart, state, scene, written = spec
    with ThreadPoolExecutor(max_workers=2) as pool:  # two processes at once, as two jobs would
        read = list(pool.map(lambda _: _start(kind, restart, state, scene, *extra), range(starts)))
    bad = 0
    for virial in read:
        try:
            check_restart_read(virial, written, restart, "the test")
        except RestartMismatch:
            bad += 1
    return bad


@pytest.fixture(scope="module")
def confined_states(tmp_path_factory, eglin):
    return _confined_states(tmp_path_factory.mktemp("restart_reads"), eglin)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["subc", "kubc", "periodic"])
def test_every_process_start_reads_back_the_written_contact_forces(confined_states, kind):
    assert _mismatches(kind, confined_states[kind], STARTS_PER_KIND) == 0


@pytest.mark.slow
def test_periodic_starts_without_the_pair_model_reissued_lose_contacts(confined_states):
    # the fault the count above is there to catch: every such start reads the cell back with
    # contacts missing (measured: 0.737 MPa for a cell written at 0.996 MPa)
    assert _mismatches("periodic", confined_states["periodic"], 4, "--without-pair-reissue") == 4


def test_a_restart_read_that_does_not_match_names_the_file_and_its_rule():
    from dem.engine import RestartMismatch, check_restart_read
    written = np.array([3.0, 3.0, 3.0, 0.1, 0.0, 0.0])
    check_restart_read(written * (1 + 1e-12), written, "a.restart", "rule subc_confine")  # round-off passes
    with pytest.raises(RestartMismatch, match=r"a\.restart.*rerun rule subc_confine"):
        check_restart_read(written * 0.74, written, "a.restart", "rule subc_confine")
    with pytest.raises(RestartMismatch):
        check_restart_read(np.full(6, np.nan), written, "a.restart", "rule subc_confine")


def test_a_restart_is_never_read_without_its_pair_model(periodic_scene):
    from dem.boundary import Periodic
    from dem.engine import restart_commands
    with pytest.raises(ValueError, match="needs its atom types"):
        restart_commands("cell.restart", Periodic(), periodic_scene["effects"], periodic_scene["numerics"], 1e-6)
