"""Alpha-shape boundary at scale: the shell paths (occupancy grid, previous-boundary seed) and
their certificate give the full triangulation's boundary, whatever the order of the grains."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dem.boundary import alpha as mod
from dem.boundary.alpha import alpha_caps

# The shell and the full triangulation give the same boundary facets; areas, centroids and the
# volume are then sums of the same O(n_b) terms in another order: 1e-12 relative is a factor
# ~1e3 above double rounding for these sizes, while one facet more or less changes a grain's
# area vector by about 1/6 of its size.
REL = 1e-12


def polydisperse_block(n, rmin=0.25, rmax=1.0, spacing=1e-3, seed=0):
    """n^3 jittered cubic sites, radii uniform in [rmin, rmax] spacing (r_max / rbar = 1.6)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = (g + rng.uniform(-0.25, 0.25, g.shape)) * spacing
    r = rng.uniform(rmin, rmax, len(x)) * spacing
    return x, r


def carved_ball(n, seed=0, spacing=1e-3):
    """Non-convex polydisperse aggregate: the sites of an n^3 jittered lattice inside a ball,
    less a ball-shaped bite out of one side; radii from a wide skewed distribution."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    g -= (n - 1) / 2
    big = 0.5 * n
    bite = np.array([0.55 * n, 0.0, 0.0])
    keep = (np.linalg.norm(g, axis=1) < big) & (np.linalg.norm(g - bite, axis=1) > 0.45 * n)
    x = (g[keep] + rng.uniform(-0.25, 0.25, (keep.sum(), 3))) * spacing
    r = spacing * np.clip(0.35 * rng.lognormal(0.0, 0.45, len(x)), 0.12, 1.2)
    return x, r


def moved(x, r, frac, seed):
    """Positions of an earlier update: every grain displaced by frac * r in a random direction."""
    d = np.random.default_rng(seed).normal(size=x.shape)
    return x + d * (frac * r / np.linalg.norm(d, axis=1))[:, None]


def facet_set(facets):
    """Oriented facets as a set of rotations starting at the smallest index (order-free)."""
    f = np.asarray(facets)
    k = np.argmin(f, axis=1)
    rot = np.stack([f[np.arange(len(f)), (k + i) % 3] for i in range(3)], axis=1)
    return set(map(tuple, rot.tolist()))


def assert_same_boundary(caps, ref):
    assert np.array_equal(caps.ids, ref.ids)
    assert facet_set(caps.facets) == facet_set(ref.facets)
    amag = np.abs(ref.area).max()
    assert np.abs(caps.area - ref.area).max() < REL * amag
    size = np.abs(ref.centroid - ref.centroid.mean(0)).max()
    assert np.abs(caps.centroid - ref.centroid).max() < REL * size
    assert caps.volume == pytest.approx(ref.volume, rel=REL)


CASES = {  # aggregate, and the path of a first update (no seed)
    "narrow-PSD block": (lambda: polydisperse_block(20, rmin=0.4, rmax=0.65, seed=4), "grid"),
    # r_max / rbar = 3: the occupancy-grid shell would keep most grains, so the full
    # triangulation takes the first update
    "wide-PSD carved ball": (lambda: carved_ball(25, seed=5), "full"),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    make, first_path = CASES[request.param]
    x, r = make()
    assert len(r) > 5_000  # the shell is used by default
    return x, r, alpha_caps(x, r, shell=False), first_path


def test_shell_paths_equal_full_triangulation(case):
    """The first update (occupancy-grid shell where it pays) and the later ones (previous-boundary
    shell) give the full triangulation's boundary, and they take the paths they should."""
    x, r, full, first_path = case
    t = {}
    first = alpha_caps(x, r, timings=t)
    assert t["path"] == first_path
    assert_same_boundary(first, full)
    seed = alpha_caps(moved(x, r, 0.1, seed=1), r).ids
    seeded = alpha_caps(x, r, near=seed, timings=t)
    assert t["path"] == "near"
    assert_same_boundary(seeded, full)


def test_bad_seed_falls_back_to_the_same_result(case):
    """A seed that misses most of the surface fails the certificate; the grid shell then decides."""
    x, r, full, _ = case
    one_side = np.nonzero(x[:, 2] < x[:, 2].min() + 2e-3)[0]
    t = {}
    caps = alpha_caps(x, r, near=one_side, timings=t)
    assert t["path"] in ("grid", "full")
    assert_same_boundary(caps, full)


def test_result_independent_of_grain_order(case):
    """Permuting the grains permutes the boundary: same grains, same caps, same volume."""
    x, r, full, _ = case
    perm = np.random.default_rng(7).permutation(len(r))
    inv = np.argsort(perm)
    seed = inv[alpha_caps(moved(x, r, 0.1, seed=2), r).ids]  # previous boundary, permuted labels
    for near in (None, seed):
        caps = alpha_caps(x[perm], r[perm], near=near)
        ids = perm[caps.ids]
        order = np.argsort(ids)
        assert np.array_equal(ids[order], full.ids)
        amag = np.abs(full.area).max()
        assert np.abs(caps.area[order] - full.area).max() < REL * amag
        size = np.abs(full.centroid - full.centroid.mean(0)).max()
        assert np.abs(caps.centroid[order] - full.centroid).max() < REL * size
        assert caps.volume == pytest.approx(full.volume, rel=REL)


def test_perfect_lattice_shell_equals_full():
    """Cospherical points everywhere (a perfect simple cubic lattice of equal grains): removed
    grains lie exactly on orthospheres, the shell and full triangulations may split the square
    faces differently, and the caps must still agree."""
    n = 18
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = g * 1e-3
    r = np.full(len(x), 0.5e-3)
    full = alpha_caps(x, r, shell=False)
    for near in (None, full.ids):
        caps = alpha_caps(x, r, near=near)
        assert np.array_equal(caps.ids, full.ids)
        amag = np.abs(full.area).max()
        assert np.abs(caps.area - full.area).max() < REL * amag
        assert caps.volume == pytest.approx(full.volume, rel=REL)


@pytest.mark.parametrize("depth", [1.0, 2.0, 3.0])
def test_certificate_agrees_with_every_sphere_against_every_removed_grain(depth):
    """On an aggregate large enough for the grid split (band, far grains), the certificate
    decides as the check of every sphere against every removed grain, for shells that pass and
    shells that fail (at 2 rbar only grains of the band enter the spheres)."""
    x, r = polydisperse_block(18, seed=9)
    xs = x - x.mean(0)
    w = r * r
    full = alpha_caps(x, r, shell=False)
    tree = cKDTree(xs[full.ids])
    d, _ = tree.query(xs, k=1)
    sub = np.nonzero(d <= depth * r.mean())[0]
    removed = np.setdiff1d(np.arange(len(r)), sub)
    res = mod._caps_from_subset(xs, r, w, sub, full.alpha, mod.DEFAULT_CAP_OFFSET, want_check=True)
    z, rho2 = res["check_spheres"]
    brute = True
    for chunk in np.array_split(np.arange(len(z)), max(1, len(z) // 200)):
        power = ((z[chunk, None, :] - xs[removed][None, :, :]) ** 2).sum(2) - w[removed][None, :]
        brute &= bool(np.all(power >= rho2[chunk, None]))
        if not brute:
            break
    assert mod._shell_certified(xs, w, np.arange(len(r)), sub, res) == brute
    assert brute == (depth >= 3.0)  # both outcomes are exercised


def test_cell_bound_never_clears_a_point_within_reach():
    """`_clear_of_cells` must not clear a point that has some occupied cell within its reach
    (exact distance to each cell's box), on grids with holes, tunnels and outliers, for points
    inside and outside the grid; and it must clear most far points (not vacuous)."""
    rng = np.random.default_rng(11)
    s = 0.7
    lo = np.array([-1.0, 2.0, 0.5])
    cleared_any = 0
    for trial in range(4):
        occ = rng.uniform(size=(9, 8, 10)) < 0.35 + 0.1 * trial
        occ[2:6, 2:6, :] = trial % 2 == 0  # a tunnel or a full core
        cells = np.argwhere(occ)
        z = lo + rng.uniform(-6.0, 16.0, size=(2500, 3)) * s
        reach2 = (rng.uniform(0.0, 6.0, len(z)) * s) ** 2
        ok = mod._clear_of_cells(occ, lo, s, z, reach2)
        box_lo = lo + cells * s
        gap = np.maximum(np.maximum(box_lo[None] - z[:, None], z[:, None] - (box_lo[None] + s)), 0.0)
        dmin2 = (gap * gap).sum(2).min(axis=1)
        assert not np.any(ok & (dmin2 < reach2))
        cleared_any += ok.sum()
    assert cleared_any > 0.3 * 4 * 2500


def test_seeded_update_of_a_20k_grain_lattice_equals_full_triangulation():
    """A running coupling's update (the shell seeded by the boundary of displaced positions) and
    a first update (occupancy-grid shell) of a 27^3 jittered lattice: same boundary grains and
    facets as the full triangulation, same caps, centroids and volume to rounding."""
    x, r = polydisperse_block(27, rmin=0.4, rmax=0.65, seed=17)
    full = alpha_caps(x, r, shell=False)
    seed = alpha_caps(moved(x, r, 0.1, seed=3), r).ids
    t = {}
    seeded = alpha_caps(x, r, near=seed, timings=t)
    assert t["path"] == "near"
    assert_same_boundary(seeded, full)
    first = alpha_caps(x, r, timings=t)
    assert t["path"] == "grid"
    assert_same_boundary(first, full)


def hollow_block(n, void_radius, seed=0):
    """n^3 jittered lattice (radii 0.4 to 0.65 spacing) less the sites within void_radius
    (in spacings) of its centre: an inner cavity far wider than the default probe."""
    x, r = polydisperse_block(n, rmin=0.4, rmax=0.65, seed=seed)
    c = x.mean(0)
    keep = np.linalg.norm(x - c, axis=1) > void_radius * 1e-3
    return x[keep], r[keep]


def test_exterior_front_equals_the_out_cell_component_of_the_outside():
    """The exterior grown outside-in is the set of out-cells (rho^2 > alpha) connected through
    out-out facets to an infinite cell, computed here from every cell's orthosphere by graph
    components; a cavity of out-cells inside stays solid, and every solid cell on the exterior
    gets the same orthosphere as from the all-cells computation."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    x, r = hollow_block(14, void_radius=4.5, seed=8)
    xs = x - x.mean(0)
    w = r * r
    alpha = mod.default_alpha(r)
    cells, nbrs = mod._triangulate(xs, w)
    finite = cells.min(axis=1) >= 0
    z_ref = np.full((len(cells), 3), np.nan)
    rho2_ref = np.full(len(cells), np.inf)
    z_ref[finite], rho2_ref[finite] = mod._cell_orthospheres(xs, w, cells[finite])
    out = rho2_ref > alpha
    m = len(cells)
    src = np.repeat(np.arange(m), 4)
    dst = nbrs.ravel()
    link = out[src] & out[dst]
    g = csr_matrix((np.ones(link.sum()), (src[link], dst[link])), shape=(m, m))
    _, lab = connected_components(g, directed=False)
    ext_ref = out & np.isin(lab, lab[~finite])
    assert (out & ~ext_ref).sum() > 20  # the cavity is there, so the test can tell

    exterior, seen, z, rho2 = mod._exterior_cells(xs, w, cells, nbrs, finite, alpha)
    assert np.array_equal(exterior, ext_ref)
    touching = ~ext_ref & ext_ref[nbrs].any(axis=1)
    assert np.all(seen[touching])
    fin_seen = seen & finite
    assert np.array_equal(rho2[seen], rho2_ref[seen])
    assert np.array_equal(z[fin_seen], z_ref[fin_seen], equal_nan=True)
    assert seen.sum() < 0.8 * m  # the front does not visit the cavity or the deep interior
