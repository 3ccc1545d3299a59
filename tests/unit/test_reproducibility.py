"""Seeds: identical draws for the same seed, different draws for different seeds."""
import numpy as np
import pytest

from dem.cloud import draw_realization, write_source_model
from dem.confine import confine


@pytest.fixture(scope="module")
def source(tmp_path_factory, eglin):
    path = tmp_path_factory.mktemp("src") / "source.h5"
    write_source_model(path, eglin, 30_000, seed=3, chunk=7_000)
    return path


def test_source_model_is_reproducible_and_chunk_streams_differ(tmp_path, eglin, source):
    again = tmp_path / "again.h5"
    write_source_model(again, eglin, 30_000, seed=3, chunk=7_000)
    import h5py
    with h5py.File(source) as a, h5py.File(again) as b:
        for name in ("diameter", "youngs_modulus", "friction_angle_deg", "survival_draw"):
            np.testing.assert_array_equal(a[name][()], b[name][()])
        d = a["diameter"][()]
    # chunks use distinct streams: the second chunk is not a copy of the first
    assert not np.array_equal(d[:7000], d[7000:14000])


def test_same_seed_same_realization_different_seed_differs(source):
    a = draw_realization(source, 500, seed=1, realization=0)
    b = draw_realization(source, 500, seed=1, realization=0)
    c = draw_realization(source, 500, seed=2, realization=0)
    d = draw_realization(source, 500, seed=1, realization=1)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["source_index"], c["source_index"])
    assert not np.array_equal(a["source_index"], d["source_index"])


def test_draw_is_with_replacement_and_matches_source(source):
    import h5py
    n = 40_000  # more than the source: replacement is the only way
    r = draw_realization(source, n, seed=4, realization=0)
    assert len(np.unique(r["source_index"])) < n
    with h5py.File(source) as h5:
        np.testing.assert_array_equal(r["diameter"], h5["diameter"][()][r["source_index"]])


@pytest.mark.slow
def test_confinement_rerun_gives_same_final_state(tmp_path, source, eglin, periodic_scene):
    """Same inputs, same machine: bitwise-equal positions after a full confinement."""
    grains = draw_realization(source, 200, seed=9, realization=0)
    bins = {"youngs_modulus": 2, "friction": 2}
    runs = [confine(grains, eglin, periodic_scene, 1e6, bins, seed=21, workdir=tmp_path / f"w{i}",
                    progress=lambda m: None) for i in range(2)]
    np.testing.assert_array_equal(runs[0].arrays["position"], runs[1].arrays["position"])
    other = confine(grains, eglin, periodic_scene, 1e6, bins, seed=22, workdir=tmp_path / "w3",
                    progress=lambda m: None)
    assert not np.allclose(other.arrays["position"], runs[0].arrays["position"])
