"""A confinement killed after a checkpoint and resumed follows the uninterrupted trajectory
bit for bit (dem.confine: a run continues from every checkpoint it writes through the same
commands a resumed job sends).

Both runs checkpoint at every servo check (numerics.checkpoint_seconds tiny), so their
checkpoint steps coincide; the kill comes right after the K-th checkpoint is on disk, which is
what a SIGKILL anywhere before the next checkpoint leaves behind.  Granular confinement is
chaotic (a 1e-13 change of one contact force ends 300 grains at porosity 0.380-0.400), so
anything short of the same trajectory would show as a different final packing.
"""
import math

import numpy as np
import pytest

from conftest import killed_after_checkpoint, scene_copy

# columns that measure the run's own wall clock, not the packing
CLOCK_COLUMNS = {"wall_time_s"}


def _grains(material, n_grains, seed):
    from dem.material import sample_grains
    return sample_grains(material, np.random.default_rng(seed), n_grains)


def _confine(grains, material, scene, workdir, kill_after=None):
    """Confine to 1 MPa; with kill_after=K the run dies right after its K-th checkpoint."""
    from dem.confine import confine

    with killed_after_checkpoint(kill_after) as saves:
        return confine(grains, material, scene, 1.0e6, {"youngs_modulus": 2, "friction": 2}, seed=11,
                       workdir=workdir, progress=lambda m: None), saves


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


@pytest.mark.slow
@pytest.mark.parametrize("scene_name", ["periodic_confine", "box_confine"])
def test_resumed_confinement_is_the_uninterrupted_one_bit_for_bit(tmp_path, eglin, scene_name):
    scene = scene_copy(scene_name)
    scene["numerics"]["checkpoint_seconds"] = 1.0e-9  # a checkpoint at every servo check
    grains = _grains(eglin, 150, seed=5)
    reference, steps = _confine(grains, eglin, scene, tmp_path / "reference")
    assert len(steps) > 20, "too few checkpoints to place kills"
    kills = np.random.default_rng(2).choice(np.arange(1, len(steps)), size=3, replace=False)
    for k in sorted(int(k) for k in kills):
        work = tmp_path / f"killed_{k}"
        with pytest.raises(KeyboardInterrupt):
            _confine(grains, eglin, scene, work, kill_after=k)
        assert (work / "checkpoint.json").exists()
        resumed, _ = _confine(grains, eglin, scene, work)
        for key, value in reference.summary.items():
            if key not in CLOCK_COLUMNS:
                assert _same(resumed.summary[key], value), (k, key, resumed.summary[key], value)
        assert len(resumed.history) == len(reference.history)
        for row_a, row_b in zip(resumed.history, reference.history):
            assert [c for c in row_b if not _same(row_a[c], row_b[c])] == [], (k, row_b["step"], [(c, row_a[c], row_b[c]) for c in row_b if not _same(row_a[c], row_b[c])])
        for name in ("position", "velocity", "angular_velocity", "radius"):
            assert np.array_equal(resumed.arrays[name], reference.arrays[name]), (k, name)


def test_checkpoints_fall_on_steps_fixed_by_the_inputs_not_on_the_clock(tmp_path, eglin, monkeypatch):
    """A run continues from every checkpoint through its restart, which changes a few contact
    forces in their last bit; checkpoints taken off the wall clock would make a run's packing
    depend on the machine's speed.  The same run on a clock that runs 1000 times faster
    checkpoints at the same steps and ends at the same packing, bit for bit."""
    import time

    from dem.run import checkpoint_interval

    scene = scene_copy("periodic_confine")
    interval = scene["numerics"]["check_interval"]
    n_grains = 100
    # nominally three servo checks between checkpoints at the scene's throughput
    scene["numerics"]["checkpoint_seconds"] = 3 * interval * n_grains / scene["numerics"]["checkpoint_throughput"]
    assert checkpoint_interval(scene["numerics"], n_grains) == 3 * interval
    grains = _grains(eglin, n_grains, seed=4)
    reference, steps = _confine(grains, eglin, scene, tmp_path / "reference")
    assert len(steps) >= 3 and all(b - a >= 3 * interval for a, b in zip(steps, steps[1:]))

    real = time.time
    start = real()
    monkeypatch.setattr(time, "time", lambda: start + 1000.0 * (real() - start))
    fast, fast_steps = _confine(grains, eglin, scene, tmp_path / "fast_clock")
    monkeypatch.undo()
    assert fast_steps == steps
    for name in ("position", "velocity", "radius"):
        assert np.array_equal(fast.arrays[name], reference.arrays[name]), name
