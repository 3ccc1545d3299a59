"""What the crushing effect adds to a run in which nothing breaks (1 MPa): no change to the model
and bounded bookkeeping.  The wall-time comparison lives in the benchmark table
(benchmarks/crush_up.py --overhead: interleaved repeats with and without the effect, and the
CPU time spent in the crushing code); here the parts of it that do not depend on timing."""
import numpy as np

from conftest import periodic_confined_restart, scene_copy
from dem.paths import PeriodicPath

BINS = {"youngs_modulus": 2, "friction": 2}


def _masses(path):
    lmp = path.engine.lmp
    n = lmp.extract_global("nlocal")
    ids = lmp.numpy.extract_atom("id")[:n]
    return np.array(lmp.numpy.extract_atom("rmass")[:n])[np.argsort(ids)]


def test_crushing_effect_leaves_the_model_alone_while_nothing_breaks(tmp_path, eglin, periodic_scene):
    """At 1 MPa: the crushing scene starts with the time step and inertial masses of the same scene
    without the effect, bit for bit (the DEM is chaotic, so a last-bit difference would already
    send it elsewhere); along the path no grain breaks, and the crushing books of the history rows
    are computed once, not at every row (they change only when grains are replaced)."""
    restart, state = periodic_confined_restart(tmp_path, eglin, periodic_scene, 250, 1.0e6, BINS, seed=22)
    crushing = scene_copy("isotropic_crushing")
    without = scene_copy("isotropic_crushing")
    without["effects"] = [e for e in without["effects"] if e != "crushing"]
    del without["crushing"]
    with PeriodicPath(restart, without, eglin, state, progress=lambda m: None) as plain:
        dt0, m0 = float(plain.engine.lmp.extract_global("dt")), _masses(plain)
    with PeriodicPath(restart, crushing, eglin, state, progress=lambda m: None) as path:
        assert float(path.engine.lmp.extract_global("dt")) == dt0
        np.testing.assert_array_equal(_masses(path), m0)
        frag = path.crushing
        calls = {"n": 0}
        fraction = frag.crushed_mass_fraction

        def counted():
            calls["n"] += 1
            return fraction()
        frag.crushed_mass_fraction = counted
        result = path.isotropic([1.0e6], [1.0e6])
        np.testing.assert_array_equal(_masses(path), m0)  # nothing rescaled
    assert frag.n_broken == 0
    hist = result.history
    assert len(hist) > 20 and (hist["n_grains"] == len(state["id"])).all()
    assert (hist["crushed_mass_fraction"] == 0.0).all()
    # one computation for the books, one per PSD snapshot (three stage ends)
    assert calls["n"] == 1 + len(result.psd_snapshots) == 4
    assert frag.last_check > 0  # the breakage checks ran
