"""The crushing volume split (analysis.finite_strain.crushing_volume_split) on hand-built
histories whose volumes are known: pore compaction, replacement loss and released pores, and
the double porosity (inter- + intra-granular)."""
import math

import numpy as np
import pandas as pd
import pytest

from analysis.finite_strain import crushing_volume_split, plot_volume_split, volume_split_table


def _history(volume, sphere, solid, v0):
    """A crushing-path history of cell volumes, sphere volumes and solid volumes (m^3, any scale)."""
    volume, sphere, solid = (np.asarray(a, float) for a in (volume, sphere, solid))
    return pd.DataFrame({"stage": ["load_1", "load_1", "load_2"], "step": [0, 100, 200],
                         "mean_stress_Pa": [1e6, 2e6, 4e6], "volume_m3": volume,
                         "volumetric_strain": np.log(v0 / volume), "porosity": 1.0 - sphere / volume,
                         "solid_volume_m3": solid, "total_porosity": 1.0 - solid / volume,
                         "stage_end": [False, True, True]})


def test_split_of_a_replacement_without_internal_porosity():
    # V0 = 10 (restart), first row 10; the pores close by 1 at constant solid 6; then a grain of
    # volume 1 breaks into fragments that fill 0.6 of it (loss 0.4) and the cell ends at 8.5
    h = crushing_volume_split(_history([10.0, 9.0, 8.5], [6.0, 6.0, 5.6], [6.0, 6.0, 5.6], v0=10.0))
    last = h.iloc[-1]
    # exact arithmetic on the hand-built volumes: round-off only (1e-12)
    assert last["replacement_loss_m3"] == pytest.approx(0.4, rel=1e-12)
    assert last["pore_compaction_strain"] == pytest.approx(math.log(10.0 / 8.9), rel=1e-12)
    assert last["replacement_loss_strain"] == pytest.approx(math.log(8.9 / 8.5), rel=1e-12)
    assert last["released_pore_strain"] == pytest.approx(0.0, abs=1e-15)
    # before anything broke the whole strain is pore compaction
    assert h["pore_compaction_strain"].iloc[1] == pytest.approx(math.log(10.0 / 9.0), rel=1e-12)
    assert h["replacement_loss_strain"].iloc[1] == 0.0
    # the unfilled 0.4 is intra-granular pore space: inter (8.5 - 5.6 - 0.4) / 8.5, intra 0.4 / 8.5
    assert last["intra_granular_porosity"] == pytest.approx(0.4 / 8.5, rel=1e-12)
    assert last["inter_granular_porosity"] == pytest.approx(2.5 / 8.5, rel=1e-12)


def test_split_with_released_internal_pores():
    # initial grains with internal porosity 0.1: spheres 6, solid 5.4; a grain of sphere volume
    # 1 breaks: its solid 0.9 is packed into fragments filling 0.6 of it (0.54), so it releases
    # 0.1 of pores and loses 0.36 of solid
    sphere = [6.0, 6.0, 5.0 + 0.54]
    solid = [5.4, 5.4, 4.5 + 0.54]
    h = crushing_volume_split(_history([10.0, 9.0, 8.5], sphere, solid, v0=10.5))
    last = h.iloc[-1]
    assert last["replacement_loss_m3"] == pytest.approx(0.36, rel=1e-12)
    assert last["released_pore_volume_m3"] == pytest.approx(0.1, rel=1e-12)
    assert last["pore_compaction_strain"] == pytest.approx(math.log(10.5 / (8.5 + 0.46)), rel=1e-12)
    assert last["released_pore_strain"] == pytest.approx(math.log(8.96 / 8.86), rel=1e-12)
    assert last["replacement_loss_strain"] == pytest.approx(math.log(8.86 / 8.5), rel=1e-12)
    # intra-granular: the intact grains' pores (0.5) and the unfilled solid (0.36)
    assert last["intra_granular_porosity"] == pytest.approx(0.86 / 8.5, rel=1e-12)


def test_parts_sum_to_the_measured_strain_and_porosities_to_the_total():
    rng = np.random.default_rng(7)
    volume = np.sort(rng.uniform(8.0, 10.0, 3))[::-1]
    sphere = np.array([6.0, 5.8, 5.5])
    solid = sphere - np.array([0.6, 0.5, 0.3])
    h = crushing_volume_split(_history(volume, sphere, solid, v0=10.2))
    parts = h["pore_compaction_strain"] + h["replacement_loss_strain"] + h["released_pore_strain"]
    np.testing.assert_allclose(parts, h["volumetric_strain"], rtol=0, atol=1e-14)  # round-off of logs
    np.testing.assert_allclose(h["inter_granular_porosity"] + h["intra_granular_porosity"], h["total_porosity"],
                               rtol=0, atol=1e-14)


def test_table_figure_and_errors():
    a = _history([10.0, 9.0, 8.5], [6.0, 6.0, 5.6], [6.0, 6.0, 5.6], v0=10.0)
    b = _history([10.0, 9.1, 8.4], [6.0, 6.0, 5.5], [6.0, 6.0, 5.5], v0=10.0)
    t = volume_split_table({(100, 0): a, (100, 1): b})
    assert list(t[["n", "realization"]].drop_duplicates().itertuples(index=False, name=None)) == [(100, 0), (100, 1)]
    assert len(t) == 6
    fig = plot_volume_split(t)
    # one mean line per part and size with its error bars; the last stage mean is the mean of the runs
    loss = [c for c in fig.axes[0].containers if c.get_label().startswith("replacement loss")][0]
    y = loss.lines[0].get_ydata()
    assert y[-1] == pytest.approx(0.5 * (math.log(8.9 / 8.5) + math.log(8.9 / 8.4)), rel=1e-12)
    with pytest.raises(ValueError, match=r"n100 r1.*solid_volume_m3"):
        volume_split_table({(100, 1): a.drop(columns="solid_volume_m3")})
