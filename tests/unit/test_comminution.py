"""Comminution tables from PSD snapshot files."""
import h5py
import numpy as np
import pytest

from analysis.comminution import crushing_table, pool_by_level, read_snapshots, wasserstein_table


def _write(path, levels):
    """levels: list of (stage, level, diameters, crushed fraction)."""
    with h5py.File(path, "w") as h5:
        for k, (stage, level, d, frac) in enumerate(levels):
            g = h5.create_group(f"snapshot_{k:03d}")
            g.create_dataset("diameter", data=d)
            g.create_dataset("mass", data=d ** 3)
            g.create_dataset("id", data=np.arange(len(d)))
            g.attrs.update(stage=stage, target_pressure_Pa=level, crushed_mass_fraction=frac)


def test_tables_from_snapshots(tmp_path):
    d0 = np.linspace(0.2e-3, 0.6e-3, 50)
    finer = np.concatenate([d0[:40], np.repeat(d0[40:] / 2.0, 4)])
    _write(tmp_path / "a.h5", [("load_5e6", 5e6, d0, 0.0), ("unload_5e6", 2.5e6, d0, 0.0),
                               ("load_2e7", 20e6, finer, 0.3)])
    _write(tmp_path / "b.h5", [("load_5e6", 5e6, d0, 0.0), ("load_2e7", 20e6, d0 * 0.9, 0.1)])
    snaps = read_snapshots(tmp_path / "a.h5", 100, 0) + read_snapshots(tmp_path / "b.h5", 200, 0)
    # the unload point is not a pressure level
    assert sorted({s["level_Pa"] for s in snaps}) == [5e6, 20e6]
    table = crushing_table(snaps)
    row = table[(table.n == 100) & (table.level_Pa == 20e6)].iloc[0]
    assert row.crushed_mass_fraction_mean == pytest.approx(0.3)
    assert row.n_grains_mean == 80
    pooled = pool_by_level(snaps)
    w = wasserstein_table(pooled, reference_diameter=0.4e-3)
    # identical PSDs at 5 MPa: zero distance; at 20 MPa the PSDs differ
    assert w[w.level_Pa == 5e6].wasserstein_percent.iloc[0] == pytest.approx(0.0, abs=1e-12)
    assert w[w.level_Pa == 20e6].wasserstein_percent.iloc[0] > 1.0
