"""Domain partitioning of a periodic realization: exact cover, tiling, face grains, comparison table."""
import numpy as np
import pandas as pd
import pytest

from analysis.partition import (compare_modulus_distributions, partition_table, partition_versus_periodic,
                                plot_partition_versus_periodic)
from dem.partition import (assign_cells, partition, partition_state, subdomain_batches, subdomain_faces,
                           subdomain_state, wrap_positions, write_subdomain_data_file)


def _realization(n=2000, seed=3):
    rng = np.random.default_rng(seed)
    box = np.array([[-1.0e-3, 2.0e-3], [0.5e-3, 3.1e-3], [0.0, 2.7e-3]])
    length = box[:, 1] - box[:, 0]
    pos = box[:, 0] + rng.random((n, 3)) * length
    # grains several periodic images away (unwrapped coordinates of a long run)
    pos += rng.integers(-3, 4, size=(n, 3)) * length
    radii = rng.uniform(20e-6, 60e-6, n)
    return pos, radii, box


@pytest.mark.parametrize("k", [1, 2, 3])
def test_union_is_grain_set_and_disjoint(k):
    pos, radii, box = _realization()
    ids = np.arange(1, len(radii) + 1)
    subs = partition(pos, radii, box, k, properties={"id": ids})
    assert len(subs) == k ** 3
    all_ids = np.concatenate([s.arrays["id"] for s in subs])
    # exact cover: every id once, none twice
    assert len(all_ids) == len(ids)
    assert np.array_equal(np.sort(all_ids), ids)
    # carried properties follow their grain
    for s in subs:
        assert np.array_equal(s.arrays["id"], ids[s.grain_index])
        assert np.array_equal(s.arrays["radius"], radii[s.grain_index])


def test_cells_tile_the_box_and_contain_their_centres():
    pos, radii, box = _realization()
    k = 3
    subs = partition(pos, radii, box, k)
    length = box[:, 1] - box[:, 0]
    # volumes sum to the box volume (relative 1e-12: floating-point rounding of the faces)
    vol = sum(np.prod(s.cell[:, 1] - s.cell[:, 0]) for s in subs)
    assert vol == pytest.approx(np.prod(length), rel=1e-12)
    faces = subdomain_faces(box, k)
    assert np.array_equal(faces[:, 0], box[:, 0]) and np.array_equal(faces[:, -1], box[:, 1])
    for s in subs:
        # neighbouring cells share the same face numbers: no gap or overlap
        for a in range(3):
            assert s.origin[a] == faces[a, s.index[a]]
        # shifted centres lie in the half-open cell [0, size)
        p = s.arrays["position"]
        assert np.all(p >= 0.0)
        assert np.all(p < s.cell[:, 1])
        # the bounding box holds every grain entirely
        bb = s.bounding_box()
        assert np.all(p - s.arrays["radius"][:, None] >= bb[:, 0])
        assert np.all(p + s.arrays["radius"][:, None] <= bb[:, 1])


def test_grains_on_box_faces():
    box = np.array([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
    # centres exactly on lo, exactly on hi (the same periodic point as lo), on an interior face,
    # and a hair below hi
    pos = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.5, 0.5, 0.5], [1.0 - 1e-17, 0.2, 0.2],
                    [-1e-18, 0.7, 0.7]])
    radii = np.full(len(pos), 0.01)
    wrapped = wrap_positions(pos, box)
    assert np.all(wrapped >= box[:, 0]) and np.all(wrapped < box[:, 1])
    cells = assign_cells(pos, box, 2)
    assert cells.tolist()[0] == [0, 0, 0]
    assert cells.tolist()[1] == [0, 0, 0]      # hi is the image of lo
    assert cells.tolist()[2] == [1, 1, 1]      # an interior face belongs to the upper cell
    subs = partition(pos, radii, box, 2)
    assert sum(s.n_grains for s in subs) == len(pos)


def test_subdomain_state_and_bad_input():
    pos, radii, box = _realization(200)
    sub = partition(pos, radii, box, 2)[5]
    arrays, attrs = subdomain_state(sub, {"study": "demo"})
    assert np.array_equal(arrays["parent_index"], sub.grain_index)
    assert attrs["subdomain_index"] == list(sub.index) and attrs["study"] == "demo"
    with pytest.raises(ValueError, match="k"):
        partition(pos, radii, box, 0)
    with pytest.raises(ValueError, match="radii"):
        partition(pos, radii[:-1], box, 2)
    with pytest.raises(ValueError, match="properties"):
        partition(pos, radii, box, 2, properties={"id": np.arange(3)})
    with pytest.raises(ValueError, match="box"):
        partition(pos, radii, box[:, ::-1], 2)


def test_comparison_table():
    rng = np.random.default_rng(0)
    a = pd.DataFrame({"realization": range(400), "bulk_modulus_Pa": rng.normal(1e9, 1e8, 400)})
    b_same = pd.DataFrame({"realization": range(400), "bulk_modulus_Pa": rng.normal(1e9, 1e8, 400)})
    b_shift = pd.DataFrame({"realization": range(400), "bulk_modulus_Pa": rng.normal(1.5e9, 1e8, 400)})
    same = compare_modulus_distributions(a, b_same).iloc[0]
    shift = compare_modulus_distributions(a, b_shift).iloc[0]
    assert list(compare_modulus_distributions(a, b_same)["modulus"]) == ["bulk_modulus_Pa"]
    # W1 of two normals with equal spread is the shift of the means: 5e8 Pa; sampling error of
    # the means with 400 draws each is ~7e6 Pa, so 5 % (2.5e7) is a safe bound
    assert shift["wasserstein_Pa"] == pytest.approx(5e8, rel=0.05)
    # same law: W1 of order of the sampling error (<< 0.1 sigma), KS not rejected at 1e-3
    assert same["wasserstein_Pa"] < 2e7
    assert same["ks_pvalue"] > 1e-3 and shift["ks_pvalue"] < 1e-10
    with pytest.raises(ValueError, match="no modulus column"):
        compare_modulus_distributions(a[["realization"]], b_same[["realization"]])


def test_partition_state_carries_arrays_and_writes_data_file(tmp_path):
    pos, radii, box = _realization(300)
    n = len(radii)
    state = {"id": np.arange(1, n + 1), "type": np.arange(n) % 2 + 1, "position": pos, "radius": radii,
             "box": box, "image": np.zeros((n, 3), int), "type_youngs_modulus": np.array([1e10, 2e10]),
             "type_friction": np.array([0.5, 0.6])}
    subs = partition_state(state, 2)
    assert sum(s.n_grains for s in subs) == n
    sub = max(subs, key=lambda s: s.n_grains)
    assert np.array_equal(sub.arrays["type"], state["type"][sub.grain_index])
    assert np.array_equal(sub.arrays["type_youngs_modulus"], state["type_youngs_modulus"])
    assert "image" not in sub.arrays
    path = tmp_path / "sub.data"
    bounds = write_subdomain_data_file(sub, path, 2650.0, 2)
    text = path.read_text().splitlines()
    assert f"{sub.n_grains} atoms" in text
    body = np.loadtxt(text[text.index("Atoms # sphere") + 2:])
    # diameters and positions as carried; every grain inside the written box
    assert np.allclose(body[:, 2], 2 * sub.arrays["radius"], rtol=1e-15)
    assert np.all(body[:, 4:7] - body[:, [2]] / 2 >= bounds[:, 0] - 1e-18)
    assert np.all(body[:, 4:7] + body[:, [2]] / 2 <= bounds[:, 1] + 1e-18)


def _probe_rows(boundary, n, k_mean, seed, n_grains=125):
    """Synthetic probe rows (dem.probes format): secant and tangent moduli per realization."""
    rng = np.random.default_rng(seed)
    rows = []
    for r in range(n):
        k = rng.normal(k_mean, 0.05 * k_mean)
        g = 0.6 * k
        for kind, f in (("secant", 1.0), ("tangent", 1.1)):
            rows.append({"realization": r, "boundary": boundary, "modulus_kind": kind, "n_grains": n_grains + r % 3,
                         "K_Pa": f * k, "G_Pa": f * g, "E_Pa": 9 * f * k * f * g / (3 * f * k + f * g)})
    return pd.DataFrame(rows)


def test_partition_versus_periodic_table_columns_and_statistics():
    part = _probe_rows("kubc", 8, 200e6, 1)
    same = _probe_rows("periodic", 8, 200e6, 2)
    table = partition_versus_periodic(part, same)
    assert list(table.columns[:5]) == ["modulus_kind", "boundary_partition", "boundary_periodic",
                                       "n_grains_partition", "n_grains_periodic"]
    for col in ("modulus", "n_partition", "n_periodic", "mean_partition_Pa", "mean_periodic_Pa", "std_partition_Pa",
                "std_periodic_Pa", "wasserstein_Pa", "wasserstein_relative", "ks_statistic", "ks_pvalue"):
        assert col in table
    # one row per kind x modulus, in that order
    assert list(zip(table.modulus_kind, table.modulus)) == [(k, m) for k in ("secant", "tangent")
                                                             for m in ("K_Pa", "G_Pa", "E_Pa")]
    assert (table.n_partition == 8).all() and (table.n_periodic == 8).all()
    assert (table.boundary_partition == "kubc").all() and (table.boundary_periodic == "periodic").all()
    sec_k = table[(table.modulus_kind == "secant") & (table.modulus == "K_Pa")].iloc[0]
    assert sec_k.mean_partition_Pa == pytest.approx(part[part.modulus_kind == "secant"].K_Pa.mean(), rel=1e-12)
    assert sec_k.std_periodic_Pa == pytest.approx(same[same.modulus_kind == "secant"].K_Pa.std(ddof=1), rel=1e-12)
    # a shift of 2.5 standard deviations is resolved by 8 against 8: W1 near the shift
    # (sampling error of a difference of means 0.5 sigma), KS rejects at 1e-2
    shifted = _probe_rows("periodic", 8, 250e6, 2)
    far = partition_versus_periodic(part, shifted)
    row = far[(far.modulus_kind == "secant") & (far.modulus == "K_Pa")].iloc[0]
    assert row.wasserstein_Pa == pytest.approx(50e6, rel=0.3)
    assert row.ks_pvalue < 1e-2 and sec_k.ks_pvalue > row.ks_pvalue
    with pytest.raises(ValueError, match="no column 'modulus_kind'"):
        partition_versus_periodic(part.drop(columns="modulus_kind"), same)
    with pytest.raises(ValueError, match="modulus kind 'tangent'"):
        partition_versus_periodic(part[part.modulus_kind == "secant"], same)


def _subdomain_rows(n, k_mean, seed, n_grains=125, sigma_c=5e6):
    """Synthetic partition rows: KUBC and SUBC of every subdomain, each held at sigma_c."""
    both = []
    for boundary, factor in (("kubc", 1.0), ("subc", 0.2)):
        rows = _probe_rows(boundary, n, factor * k_mean, seed, n_grains)
        rows["sigma_c_Pa"] = sigma_c
        rows["held_mean_stress_Pa"] = sigma_c * (1.0 + 1e-3 * (rows["realization"] % 3 - 1))
        rows["status"] = "settled"
        both.append(rows)
    return pd.concat(both, ignore_index=True)


def test_partition_table_has_one_block_per_k_and_boundary():
    by_k = {3: (_subdomain_rows(27, 220e6, 1, n_grains=37), _probe_rows("periodic", 8, 200e6, 2, n_grains=37)),
            2: (_subdomain_rows(8, 200e6, 3), _probe_rows("periodic", 8, 200e6, 4))}
    by_k[2][1]["settled_mean_stress_Pa"], by_k[2][1]["sigma_c_Pa"] = 0.999 * 5e6, 5e6
    # two subdomains of k = 3 whose SUBC probes did not settle: nan moduli, status says why
    part3 = by_k[3][0]
    bad = (part3.boundary == "subc") & part3.realization.isin([4, 11])
    part3.loc[bad, "status"] = "probe_unsettled"
    part3.loc[bad, ["K_Pa", "G_Pa", "E_Pa"]] = np.nan
    table = partition_table(by_k)
    assert list(table.columns[:2]) == ["k", "boundary"]
    # k ascending, KUBC before SUBC, each block the table of partition_versus_periodic of the
    # boundary's settled rows
    assert list(zip(table.k, table.boundary)) == [(k, b) for k in (2, 3) for b in ("kubc", "subc") for _ in range(6)]
    extra = ["k", "boundary", "n_excluded_partition", "held_stress_ratio_partition",
             "held_stress_ratio_partition_min", "held_stress_ratio_partition_max", "held_stress_ratio_periodic"]
    block = table[(table.k == 3) & (table.boundary == "subc")].drop(columns=extra).reset_index(drop=True)
    settled = part3[(part3.boundary == "subc") & (part3.status == "settled")]
    pd.testing.assert_frame_equal(block, partition_versus_periodic(settled, by_k[3][1]))
    n = table.set_index(["k", "boundary"]).n_partition
    assert (n.loc[(3, "kubc")] == 27).all() and (n.loc[(3, "subc")] == 25).all() and (n.loc[(2, "subc")] == 8).all()
    excluded = table.set_index(["k", "boundary"]).n_excluded_partition
    assert (excluded.loc[(3, "subc")] == 2).all() and (excluded.loc[(3, "kubc")] == 0).all()
    # held ratios: 1 -+ 1e-3 as built; the periodic cells' from settled_mean_stress_Pa where present
    assert np.allclose(table.held_stress_ratio_partition, 1.0, atol=1e-3)
    assert np.allclose(table.held_stress_ratio_partition_min, 0.999) and np.allclose(
        table.held_stress_ratio_partition_max, 1.001)
    assert np.allclose(table[table.k == 2].held_stress_ratio_periodic, 0.999, rtol=1e-12)
    assert table[table.k == 3].held_stress_ratio_periodic.isna().all()  # rows without the column
    with pytest.raises(ValueError, match="no k"):
        partition_table({})
    # no settled SUBC subdomain: the block is there with the count and no statistics
    part3.loc[part3.boundary == "subc", "status"] = "hold_unsettled"
    none = partition_table(by_k).set_index(["k", "boundary"])
    assert (none.loc[(3, "subc")].n_partition == 0).all() and (none.loc[(3, "subc")].n_excluded_partition == 27).all()
    assert none.loc[(3, "subc")].wasserstein_Pa.isna().all() and none.loc[(3, "kubc")].wasserstein_Pa.notna().all()
    assert list(none.columns) == list(table.set_index(["k", "boundary"]).columns)


def test_subdomain_batches_cover_every_subdomain_once():
    assert subdomain_batches(8, None) == [list(range(8))]
    batches = subdomain_batches(27, 10)
    assert [len(b) for b in batches] == [10, 10, 7]
    assert sum(batches, []) == list(range(27))
    assert len(subdomain_batches(17 ** 3, 64)) == -(-17 ** 3 // 64)  # ceil: known at DAG build
    with pytest.raises(ValueError, match="subdomains_per_job"):
        subdomain_batches(8, 0)


def test_partition_figure_has_one_row_of_panels_per_k():
    by_k = {2: (_subdomain_rows(8, 200e6, 1), _probe_rows("periodic", 6, 200e6, 2)),
            3: (_subdomain_rows(27, 200e6, 3, n_grains=37), _probe_rows("periodic", 6, 200e6, 4, n_grains=37))}
    part3 = by_k[3][0]
    part3.loc[(part3.boundary == "subc") & (part3.realization == 5), "status"] = "hold_unsettled"
    fig = plot_partition_versus_periodic(by_k)
    axes = fig.get_axes()
    assert len(axes) == 2 * 3
    assert all("MPa" in ax.get_xlabel() for ax in axes)
    # three distribution functions per panel (KUBC, SUBC, periodic), each rising from 0 to 1
    for ax in axes:
        lines = ax.get_lines()
        assert len(lines) == 3
        assert all(line.get_ydata()[0] == 0.0 and line.get_ydata()[-1] == 1.0 for line in lines)
    assert axes[0].get_title(loc="left").startswith("k = 2") and axes[3].get_title(loc="left").startswith("k = 3")
    legend = [t.get_text() for t in axes[3].get_legend().get_texts()]
    assert "KUBC" in legend[0] and "n = 27" in legend[0] and "p 1.000 sigma_c" in legend[0]
    assert "SUBC" in legend[1] and "n = 26, 1 unsettled left out" in legend[1]
    assert "periodic" in legend[2] and "38 grains" in legend[2]  # 37 + r % 3 over 6 cells
