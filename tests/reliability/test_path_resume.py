"""A finite-strain path killed after a checkpoint and resumed follows the uninterrupted path bit
for bit (dem.paths.PeriodicPath: a checkpoint at the end of every isotropic stage and, in the
axial stage of a CTC, every dem.run.checkpoint_interval steps; the running path continues from each
checkpoint it writes through the commands a resumed job sends).

Three paths from one 150-grain cell confined to 1 MPa: isotropic load-unload-reload without
crushing; isotropic with crushing to 40 MPa (grains break, the fragment, mass and dust books
and the energy audit move); CTC with the energy audit, a checkpoint at every axial record.  The
kill comes right after the K-th checkpoint is on disk (what a SIGKILL anywhere before the next
one leaves behind); the resumed job is a new PeriodicPath on the same work folder.  History,
summary, PSD snapshots and the crushing books must equal the uninterrupted run's exactly: a
granular packing is chaotic (a 1e-13 change of one contact force ends 300 grains at porosity
0.380-0.400, tests/reliability/test_confinement_resume.py), so a resume that lost or changed any
piece of state would not land on the same numbers.
"""
import math

import numpy as np
import pandas as pd
import pytest

from conftest import CheckpointKill as Killed, killed_after_checkpoint, periodic_confined_restart, scene_copy

BINS = {"youngs_modulus": 2, "friction": 2}
SIGMA_C = 1.0e6  # Pa, the confinement every path starts from


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin, periodic_scene):
    """150 grains confined in a periodic cell to 1 MPa, with the restart of that state."""
    return periodic_confined_restart(tmp_path_factory.mktemp("confined"), eglin, periodic_scene, 150, SIGMA_C, BINS)


def _drive(confined, eglin, scene, workdir, drive, kill_after=None, energy_every=None):
    """Run ``drive(path)`` on a PeriodicPath checkpointing into ``workdir``; with kill_after=K
    the job dies right after its K-th checkpoint.  Returns (result, crushing books, steps of
    the checkpoints written)."""
    from dem.paths import PeriodicPath

    restart, state = confined
    with killed_after_checkpoint(kill_after) as saves:
        with PeriodicPath(restart, scene, eglin, state, seed=4, progress=lambda m: None, workdir=workdir,
                          path_inputs={"test": scene["name"]}, energy_every=energy_every) as path:
            result = drive(path)
            books = None if path.crushing is None else path.crushing.checkpoint_state()
    return result, books, saves


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _assert_same_results(resumed, reference, k):
    (res, res_books, _), (ref, ref_books, _) = resumed, reference
    assert list(res.history.columns) == list(ref.history.columns)
    pd.testing.assert_frame_equal(res.history, ref.history, check_exact=True, obj=f"history (kill {k})")
    for key, value in ref.summary.items():
        assert _same(res.summary[key], value), (k, key, res.summary[key], value)
    assert set(res.summary) == set(ref.summary)
    assert len(res.psd_snapshots) == len(ref.psd_snapshots)
    for a, b in zip(res.psd_snapshots, ref.psd_snapshots):
        for name in ("id", "diameter", "mass"):
            assert np.array_equal(np.asarray(a[name]), np.asarray(b[name])), (k, name)
        assert {n: v for n, v in a.items() if n not in ("id", "diameter", "mass")} == \
               {n: v for n, v in b.items() if n not in ("id", "diameter", "mass")}
    if ref_books is not None:
        for name, value in ref_books.items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(res_books[name], value, equal_nan=value.dtype.kind == "f"), (k, name)
            else:
                assert res_books[name] == value, (k, name)


def _kill_and_resume(tmp_path, confined, eglin, scene, drive, kills, energy_every=None):
    reference = _drive(confined, eglin, scene, tmp_path / "reference", drive, energy_every=energy_every)
    steps = reference[2]
    assert len(steps) > max(kills), f"{len(steps)} checkpoints, too few to place the kills {kills}"
    for k in kills:
        work = tmp_path / f"killed_{k}"
        with pytest.raises(Killed):
            _drive(confined, eglin, scene, work, drive, kill_after=k, energy_every=energy_every)
        assert (work / "checkpoint.json").exists()
        resumed = _drive(confined, eglin, scene, work, drive, energy_every=energy_every)
        # the resumed job wrote only the checkpoints after the K-th
        assert resumed[2] == steps[k:], (k, resumed[2], steps)
        _assert_same_results(resumed, reference, k)
    return reference


@pytest.mark.slow
def test_resumed_isotropic_path_is_the_uninterrupted_one(tmp_path, eglin, confined):
    """Load to 2 and 4 MPa, unload to 2, reload to 4, a checkpoint at every record
    (checkpoint_seconds tiny) besides the four at the stage ends; killed within the first
    stage and within the third (the 3rd and 55th of 79 checkpoints; the stage ends are the
    29th, 51st, 62nd, 79th, measured).  Kills at stage ends: the crushing test."""
    scene = scene_copy("isotropic")
    scene["numerics"]["checkpoint_seconds"] = 1.0e-9

    def drive(path):
        return path.isotropic([2.0e6, 4.0e6], unload_levels_Pa=[4.0e6], unload_fraction=0.5)

    reference = _kill_and_resume(tmp_path, confined, eglin, scene, drive, kills=[3, 55])
    hist = reference[0].history
    ends = hist[hist.get("stage_end", False) == True]  # noqa: E712
    assert list(ends["stage"]) == ["load_2e+06", "load_4e+06", "unload_4e+06", "reload_4e+06"]
    # a continuation does not change the state it continues from: the first record of the next
    # stage (same step, read after the checkpoint) has the stage end's stress average and cell
    # exactly, and its kinetic energy to rounding (the restart may hold the atoms in another
    # order, and compute ke sums over them: 1e-12 relative bounds a sum of 150 positive terms)
    for index in ends.index[:-1]:
        end, first = hist.loc[index], hist.loc[index + 1]
        assert first["step"] == end["step"] and first["stage"] != end["stage"]
        for name in ["mean_stress_Pa", "volume_m3", "porosity", "time_s", "volumetric_strain"] + \
                [f"stress_{a}_Pa" for a in ("xx", "yy", "zz", "xy", "xz", "yz")]:
            assert first[name] == end[name], (index, name, first[name], end[name])
        assert first["kinetic_energy_J"] == pytest.approx(end["kinetic_energy_J"], rel=1e-12)


@pytest.mark.slow
def test_resumed_crushing_path_is_the_uninterrupted_one(tmp_path, eglin, confined):
    """Isotropic crushing to 20, 30 and 40 MPa with the energy audit (every 100 steps: the
    books' accuracy is not what is tested here): grains break in the stages after the first
    checkpoint (at 30 MPa grains at the comminution limit turn to dust, at 40 MPa tens break
    into fragments), so a resume must carry the strengths, the next atom id, the fragment, mass
    and dust books, the check phase and the audit's books; killed after the first and the
    second level."""
    scene = scene_copy("isotropic_crushing")
    scene["crushing"]["d_min"] = 0.2e-3  # fewer, larger fragments: a small, quick run
    scene["crushing"]["check_interval"] = 400
    # the stage ends only (the step interval of 1e9 nominal seconds is never reached)
    scene["numerics"]["checkpoint_seconds"] = 1.0e9

    def drive(path):
        return path.isotropic([20.0e6, 30.0e6, 40.0e6], [])

    reference = _kill_and_resume(tmp_path, confined, eglin, scene, drive, kills=[1, 2], energy_every=100)
    hist = reference[0].history
    ends = hist[hist.get("stage_end", False) == True]  # noqa: E712
    # grains broke after the first checkpoint, else the resume of the books is not tested
    assert ends["n_broken"].iloc[-1] > ends["n_broken"].iloc[0], ends["n_broken"].tolist()
    assert ends["n_fragments"].iloc[-1] > 0 and hist["dissipated_crushing_J"].iloc[-1] > 0
    assert len(reference[0].psd_snapshots) == 3


@pytest.mark.slow
def test_resumed_ctc_is_the_uninterrupted_one(tmp_path, eglin, confined):
    """CTC at 1 MPa to 0.5 % axial strain with the energy audit (every 50 steps), a checkpoint
    at every axial record (checkpoint_seconds tiny); killed after the isotropic stage's
    checkpoint and after two axial ones."""
    scene = scene_copy("ctc")
    scene["numerics"]["checkpoint_seconds"] = 1.0e-9

    def drive(path):
        return path.ctc(SIGMA_C, axial_strain=0.005)

    reference = _kill_and_resume(tmp_path, confined, eglin, scene, drive, kills=[1, 3], energy_every=50)
    assert (reference[0].history["stage"] == "shear").sum() > 5



@pytest.mark.slow
def test_rule_resumes_its_own_checkpoint_only_and_clears_the_work_folder(root, tmp_path, eglin, confined):
    """run_path_rule checkpoints into <history>.work/: killed after its first level and rerun,
    it resumes (the first level is not run again: the killed job's checkpoint is on disk) and
    removes the folder once the outputs are written; a checkpoint of other levels (another
    fingerprint) is ignored, and that run equals a run with no work folder left behind."""
    from dem.paths import run_path_rule
    from dem.state import write_state

    restart, state = confined
    state_path = tmp_path / "state.h5"
    write_state(state_path, state, {"study": "test"})
    scene = scene_copy("isotropic")
    material = root / "inputs/materials/eglin_sand.yaml"

    def rule(name, levels, kill_after=None):
        outputs = {"history": tmp_path / f"{name}.csv", "summary": tmp_path / f"{name}_summary.csv"}
        with killed_after_checkpoint(kill_after, record=lambda state: state["stages_done"]) as saves:
            result = run_path_rule(state_path, restart, {"study": "test", "seed": 3}, material, scene, 0, outputs,
                                   tmp_path / f"{name}.log", levels_Pa=levels, unload_levels_Pa=[])
        return result, saves, outputs

    with pytest.raises(Killed):
        rule("a", [2.0e6, 3.0e6], kill_after=1)
    work = (tmp_path / "a.csv").with_suffix(".work")
    assert (work / "checkpoint.json").exists()
    resumed, saves, outputs = rule("a", [2.0e6, 3.0e6])
    assert saves == [2]  # only the second level ran
    assert not work.exists() and outputs["history"].exists()
    # a stale checkpoint of other inputs in the folder: not taken up
    with pytest.raises(Killed):
        rule("b", [2.0e6, 3.0e6], kill_after=1)
    other, saves, _ = rule("b", [3.0e6])
    assert saves == [1]
    fresh, _, _ = rule("c", [3.0e6])
    pd.testing.assert_frame_equal(other.history, fresh.history, check_exact=True)
