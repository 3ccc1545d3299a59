"""A SUBC confinement killed after a checkpoint and resumed writes the outputs of the
uninterrupted run bit for bit (dem.micro_run: the run continues from every checkpoint it writes
through the same commands a resumed job sends; rule entry point dem.stages.run_subc_confinement_rule).

Both runs checkpoint at every equilibrium check (numerics.checkpoint_seconds tiny), so their
checkpoint steps coincide; the kill comes right after the K-th checkpoint is on disk, which is
what a SIGKILL anywhere before the next checkpoint leaves behind.  The aggregate under SUBC
is chaotic like any granular run (a restart read alone, which changes the summation order of a
few contact forces, moves its final mean stress by 1e-5 relative), so anything short of the
same trajectory shows in the compared outputs.  A rerun from scratch would follow the same
trajectory too, so the resumed job must also write only the checkpoints after the K-th.
"""
import json

import numpy as np
import pytest

from conftest import ROOT, killed_after_checkpoint, scene_copy

SIGMA_C = 1.0e6  # Pa
N_GRAINS = 150
BINS = {"youngs_modulus": 2, "friction": 2}
# the rule's outputs compared byte for byte (text written with round-trip precision)
TEXT_OUTPUTS = ("summary", "history", "grains", "surface")


@pytest.fixture(scope="module")
def box_confined(tmp_path_factory, eglin):
    """(state HDF5, restart) of N_GRAINS Eglin grains confined in the box at SIGMA_C."""
    from dem.confine import confine
    from dem.material import sample_grains
    from dem.state import write_state

    work = tmp_path_factory.mktemp("subc_resume_box")
    grains = sample_grains(eglin, np.random.default_rng(5), N_GRAINS)
    restart = work / "box.restart"
    result = confine(grains, eglin, scene_copy("box_confine"), SIGMA_C, BINS, seed=11, workdir=work / "box.work",
                     restart_path=str(restart), progress=lambda m: None)
    state = work / "box.h5"
    write_state(state, result.arrays, {"summary": json.dumps(result.summary), "realization": 0})
    return state, restart


def _outputs(folder):
    folder.mkdir(parents=True, exist_ok=True)
    names = {"state": "r0.h5", "restart": "r0.restart", "history": "r0.history.csv", "summary": "r0.summary.csv",
             "surface": "r0.surface.vtk", "grains": "r0.grains.dump"}
    return {key: str(folder / name) for key, name in names.items()}


def _subc(box, scene, folder, kill_after=None, sigma_c=SIGMA_C):
    """The rule's SUBC confinement at sigma_c (Pa) into ``folder``; with kill_after=K the job
    dies right after its K-th checkpoint.  Returns (outputs, (step, Cundall damping) of each
    checkpoint this job wrote)."""
    from dem.stages import run_subc_confinement_rule

    outputs = _outputs(folder)
    with killed_after_checkpoint(kill_after, record=lambda state: (state["step"], state["damping"])) as saves:
        run_subc_confinement_rule(str(box[0]), str(box[1]), {"study": "subc-resume", "seed": 5},
                                  ROOT / "inputs/materials/eglin_sand.yaml", scene, sigma_c, outputs,
                                  str(folder / "r0.log"))
    return outputs, saves


@pytest.mark.slow
def test_resumed_subc_confinement_is_the_uninterrupted_one_bit_for_bit(tmp_path, box_confined):
    from pathlib import Path

    from dem.state import read_state

    scene = scene_copy("subc_confine")
    scene["numerics"]["checkpoint_seconds"] = 1.0e-9  # a checkpoint at every equilibrium check
    # the adaptive damping leaves its maximum a few checks before equilibrium at this inertial
    # number (at the scene's 1e-3 only in the last chunk), so a checkpoint carries an adapted one
    scene["numerics"]["inertial_number"] = 3.0e-3
    reference, steps = _subc(box_confined, scene, tmp_path / "reference")
    assert len(steps) >= 6, f"too few checkpoints to place kills: {steps}"
    assert not Path(reference["state"]).with_suffix(".work").exists(), "work folder left after the outputs"
    arrays_ref, _ = read_state(reference["state"])
    kills = {int(k) for k in np.random.default_rng(2).choice(np.arange(1, len(steps) + 1), size=3, replace=False)}
    # and right after the first checkpoint whose damping is not the scene's
    adapted = [k for k, (_, gamma) in enumerate(steps, start=1) if gamma != scene["numerics"]["damping"]]
    assert adapted, f"no checkpoint with adapted damping: {steps}"
    kills.add(adapted[0])
    for k in sorted(kills):
        folder = tmp_path / f"killed_{k}"
        with pytest.raises(KeyboardInterrupt):
            _subc(box_confined, scene, folder, kill_after=k)
        work = Path(_outputs(folder)["state"]).with_suffix(".work")
        assert (work / "checkpoint.json").exists()
        assert not Path(_outputs(folder)["summary"]).exists()
        resumed, resumed_steps = _subc(box_confined, scene, folder)
        # it went on from the K-th checkpoint, not from the start
        assert resumed_steps == steps[k:], (k, resumed_steps, steps)
        for key in TEXT_OUTPUTS:
            assert Path(resumed[key]).read_bytes() == Path(reference[key]).read_bytes(), (k, key)
        arrays, _ = read_state(resumed["state"])
        assert sorted(arrays) == sorted(arrays_ref)
        for name, values in arrays_ref.items():
            assert np.array_equal(arrays[name], values), (k, name)
        assert not work.exists(), "work folder left after the outputs"


@pytest.mark.slow
def test_a_checkpoint_of_other_inputs_is_not_resumed(tmp_path, box_confined):
    """The work folder of a killed job at sigma_c, run again at another sigma_c: a fresh start
    (the fingerprint holds sigma_c), whose first checkpoint is the first check's."""
    from pathlib import Path

    scene = scene_copy("subc_confine")
    scene["numerics"]["checkpoint_seconds"] = 1.0e-9
    folder = tmp_path / "job"
    with pytest.raises(KeyboardInterrupt):
        _subc(box_confined, scene, folder, kill_after=2)
    work = Path(_outputs(folder)["state"]).with_suffix(".work")
    written = json.loads((work / "checkpoint.json").read_text())
    with pytest.raises(KeyboardInterrupt):
        _subc(box_confined, scene, folder, kill_after=1, sigma_c=1.2 * SIGMA_C)
    again = json.loads((work / "checkpoint.json").read_text())
    interval = 10 * scene["numerics"]["check_interval"]  # steps between two checks (dem.run.Run.equilibrate)
    assert written["step"] == 2 * interval
    assert again["step"] == interval, "resumed a checkpoint written at another sigma_c"
    assert again["fingerprint"] != written["fingerprint"]
