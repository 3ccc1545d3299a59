"""Weighted alpha-shape boundary: invariants, equivariance, Laguerre property, FCC block."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial.transform import Rotation

from dem.boundary.alpha import AlphaCaps, alpha_caps, default_alpha, write_surface_vtk

# Invariants are sums of O(n_b) floating-point terms of size |x||A|; 1e-10 relative leaves
# a factor ~1e5 above double rounding for these sizes, and any construction error (an open
# seam, a missing triangle, a lumping error) is orders of magnitude larger.
REL = 1e-10


def jittered_lattice(n, spacing=1e-3, jitter=0.2, rmin=0.4, rmax=0.65, seed=0, offset=(0.0, 0.0, 0.0)):
    """Dense polydisperse packing: n^3 cubic lattice sites jittered, radii uniform (overlaps allowed)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = (g + rng.uniform(-jitter, jitter, g.shape)) * spacing + np.asarray(offset)
    r = rng.uniform(rmin, rmax, len(x)) * spacing
    return x, r


def random_ball(n, radius=5e-3, seed=0):
    """Random points in a ball, radii so that the spheres fill about 60 % of it (overlapping)."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    x = v * radius * rng.uniform(0, 1, n)[:, None] ** (1 / 3)
    rbar = radius * (0.6 / n) ** (1 / 3)
    r = rbar * rng.uniform(0.7, 1.3, n)
    return x, r


def fcc_block(cells, a=1.0e-3):
    """FCC sites of a cells^3 block of cubic unit cells (lattice constant a), touching spheres."""
    m = 2 * cells + 1
    g = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3)
    g = g[g.sum(1) % 2 == 0]
    x = g * (a / 2)
    r = np.full(len(x), a / (2 * np.sqrt(2)))
    outer = np.any((g == 0) | (g == m - 1), axis=1)
    return x, r, outer


@pytest.fixture(scope="module")
def lattice_case():
    x, r = jittered_lattice(10, offset=(2e-3, -1e-3, 5e-3))
    return x, r, alpha_caps(x, r)


@pytest.fixture(scope="module")
def ball_case():
    x, r = random_ball(1500, seed=3)
    return x, r, alpha_caps(x, r)


def _sym(seed):
    s = np.random.default_rng(seed).normal(size=(3, 3))
    return s + s.T


@pytest.mark.parametrize("case", ["lattice_case", "ball_case"])
def test_closure_and_zero_net_force(case, request):
    """sum A_q = 0 (a closed surface; nothing in the construction enforces it) and hence no net
    force from a uniform traction.  The Gauss identity sum x_q (x) A_q = V I is not asserted:
    the centroid shift enforces it, so it holds whatever V and A_q are."""
    x, r, caps = request.getfixturevalue(case)
    a, xq = caps.area, caps.centroid
    amag = np.linalg.norm(a, axis=1).sum()
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(xq))
    assert np.linalg.norm(a.sum(0)) / amag < REL
    assert caps.volume > 0
    for seed in range(3):
        s = _sym(seed)
        f = a @ s.T  # sigma . A_q
        assert np.linalg.norm(f.sum(0)) / (np.linalg.norm(s, 2) * amag) < REL


def fcc_ball(radius_cells, a=1.0e-3):
    """FCC sites (lattice constant a) within radius_cells * a of a site, touching spheres r = a/(2 sqrt 2)."""
    m = 2 * int(np.ceil(radius_cells)) + 2
    g = np.stack(np.meshgrid(*[np.arange(-m, m + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    g = g[g.sum(1) % 2 == 0]
    x = g * (a / 2)
    x = x[np.linalg.norm(x, axis=1) <= radius_cells * a * (1 + 1e-12)]
    return x, np.full(len(x), a / (2 * np.sqrt(2)))


def test_fcc_ball_against_the_sphere():
    """A ball of radius R = 6a cut from an FCC lattice of touching spheres, default alpha.

    Bounds that follow from the lattice and the documented construction, not from the code:
    - deep grains (|x| <= R - a) are not on the boundary: every lattice cell (tetrahedral and
      octahedral holes, circumradius <= a/2, vertices within a of each other) around them is
      a cell of the finite set, with orthoradius^2 = a^2/4 - r^2 = a^2/8 < alpha = (4 r)^2;
    - V >= N_deep a^3/4: the rhombic-dodecahedral Laguerre cell (a^3/4) of a deep grain lies
      in its solid star, and the solid lies inside the cap surface;
    - V <= (4/3) pi (R + a/2)^3 and every cap point lies within R + a/2 of the centre: the cap
      vertices sit at most 2 kappa r_f = a/2 outside facets that lie within the ball R;
    - the cap centroids of boundary grains lie between R - a and R + a/2 (plus the reported
      centroid shift).
    """
    a, R = 1.0e-3, 6.0e-3
    x, r = fcc_ball(6.0, a)
    caps = alpha_caps(x, r)
    dist = np.linalg.norm(x, axis=1)
    deep = dist <= R - a
    assert not np.any(np.isin(np.nonzero(deep)[0], caps.ids))
    amag = np.linalg.norm(caps.area, axis=1).sum()
    assert np.linalg.norm(caps.area.sum(0)) / amag < REL
    assert caps.volume >= deep.sum() * a**3 / 4
    assert caps.volume <= 4 / 3 * np.pi * (R + a / 2) ** 3
    assert np.linalg.norm(caps.vertices, axis=1).max() <= (R + a / 2) * (1 + 1e-12)
    rq = np.linalg.norm(caps.centroid, axis=1)
    assert rq.min() >= R - a - caps.centroid_shift and rq.max() <= R + a / 2 + caps.centroid_shift
    # outward: the caps' vector areas point away from the centre, so the radial flux
    # sum A_q . x_q/|x_q| is positive and at most the total cap area
    flux = (caps.area * (caps.centroid / rq[:, None])).sum()
    assert 0.9 * amag < flux <= amag * (1 + 1e-12)


@pytest.mark.parametrize("case", ["lattice_case", "ball_case"])
def test_mesh_is_closed_and_consistent_with_caps(case, request):
    x, r, caps = request.getfixturevalue(case)
    v, f, owner = caps.triangles
    # every directed edge is matched by its reverse: a closed, consistently oriented 2-chain
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = e[e[:, 0] != e[:, 1]]
    fwd = {}
    for i, j in map(tuple, e):
        fwd[(i, j)] = fwd.get((i, j), 0) + 1
    assert all(fwd.get((j, i), 0) == c for (i, j), c in fwd.items())
    # cap area vectors and the volume recomputed from the triangles alone
    tri_area = 0.5 * np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    pos = np.searchsorted(caps.ids, owner)
    assert np.array_equal(caps.ids[pos], owner)
    a_re = np.zeros_like(caps.area)
    np.add.at(a_re, pos, tri_area)
    amag = np.linalg.norm(caps.area, axis=1).sum()
    assert np.abs(a_re - caps.area).max() / amag < REL
    vol = np.einsum("ki,ki->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])) / 6
    assert abs(vol - caps.volume) / caps.volume < 1e-9  # origin far: cancellation in the triple products
    # outward: the total vector area of each patch points away from the aggregate centre
    out = ((caps.centroid - x.mean(0)) * caps.area).sum(1)
    assert np.mean(out > 0) > 0.95
    # boundary grains are exactly the facet vertices, sorted, unique
    assert np.array_equal(caps.ids, np.unique(caps.facets))


def _facet_power_centres(x, r, facets):
    """Point in each facet plane with equal power |y - c|^2 - r^2 to its three grains."""
    a, b, c = x[facets[:, 0]], x[facets[:, 1]], x[facets[:, 2]]
    w = r[facets] ** 2
    n = np.cross(b - a, c - a)
    mat = np.stack([2 * (b - a), 2 * (c - a), n], axis=1)
    rhs = np.stack(
        [(b * b).sum(1) - w[:, 1] - (a * a).sum(1) + w[:, 0], (c * c).sum(1) - w[:, 2] - (a * a).sum(1) + w[:, 0], (n * a).sum(1)],
        axis=1,
    )
    y = np.linalg.solve(mat, rhs[..., None])[..., 0]
    # barycentric coordinates
    inside = np.ones(len(y), bool)
    for p, q, o in ((b, c, a), (c, a, b), (a, b, c)):
        inside &= (np.cross(q - p, y - p) * n).sum(1) >= 0
    return y, inside


def test_rims_lie_on_power_edges(ball_case):
    """Rim vertices of facets whose power centre lies inside the triangle are on the power
    edge dual to the facet (equal power to its three grains), above the power centre along the
    outward normal; so the rims between neighbouring caps lie on their radical planes.  Obtuse
    facets are moved into the triangle by design."""
    x, r, caps = ball_case
    v, f, owner = caps.triangles
    y, inside = _facet_power_centres(x, r, caps.facets)
    assert inside.sum() > 0.3 * inside.size
    tol = 1e-9 * (np.abs(x).max() ** 2)  # powers are O(R^2) differences of squares
    vf = v[: len(caps.facets)][inside]
    fac = caps.facets[inside]
    pf = ((vf[:, None, :] - x[fac]) ** 2).sum(-1) - r[fac] ** 2
    assert np.ptp(pf, axis=1).max() < tol
    # the vertex sits above the power centre along the facet normal
    d = vf - y[inside]
    n = np.cross(x[fac[:, 1]] - x[fac[:, 0]], x[fac[:, 2]] - x[fac[:, 0]])
    assert np.all(np.linalg.norm(np.cross(d, n), axis=1) <= 1e-9 * np.linalg.norm(d, axis=1) * np.linalg.norm(n, axis=1) + 1e-30)
    assert np.all((d * n).sum(1) > 0)


def test_permutation(lattice_case):
    x, r, caps = lattice_case
    perm = np.random.default_rng(7).permutation(len(r))
    c2 = alpha_caps(x[perm], r[perm])
    ids_back = perm[c2.ids]
    order = np.argsort(ids_back)
    assert np.array_equal(ids_back[order], caps.ids)
    amag = np.linalg.norm(caps.area, axis=1).max()
    # generic input: the regular triangulation is unique, so only the summation order (and
    # the centroid of the input, used as working origin) differs: agreement to rounding
    assert np.abs(c2.area[order] - caps.area).max() < 1e-12 * amag
    assert np.abs(c2.centroid[order] - caps.centroid).max() < 1e-12 * np.abs(x).max()
    assert abs(c2.volume - caps.volume) < 1e-12 * caps.volume


def test_rotation_and_translation(ball_case):
    x, r, caps = ball_case
    rot = Rotation.from_euler("zyx", [0.7, -0.4, 1.9]).as_matrix()
    b = np.array([3e-3, -2e-3, 1e-3])
    c2 = alpha_caps(x @ rot.T + b, r)
    assert np.array_equal(c2.ids, caps.ids)
    amag = np.linalg.norm(caps.area, axis=1).max()
    # rotation changes the floating-point input, not the combinatorics: agreement to rounding
    # amplified by the facet geometry (1e-9 relative is far below any combinatorial change)
    assert np.abs(c2.area - caps.area @ rot.T).max() < 1e-9 * amag
    L = np.ptp(x, axis=0).max()
    assert np.abs(c2.centroid - (caps.centroid @ rot.T + b)).max() < 1e-9 * L
    assert abs(c2.volume - caps.volume) < 1e-9 * caps.volume


@pytest.mark.parametrize("s", [0.01, 3.7])
def test_scaling(lattice_case, s):
    x, r, caps = lattice_case
    c2 = alpha_caps(x * s, r * s)
    assert np.array_equal(c2.ids, caps.ids)
    assert c2.alpha == pytest.approx(caps.alpha * s**2, rel=1e-14)
    amag = np.linalg.norm(caps.area, axis=1).max()
    assert np.abs(c2.area - caps.area * s**2).max() < 1e-9 * amag * s**2
    assert c2.volume == pytest.approx(caps.volume * s**3, rel=1e-9)
    assert np.abs(c2.centroid - caps.centroid * s).max() < 1e-9 * np.abs(x).max() * s


def test_default_alpha_rule():
    x, r = jittered_lattice(4)
    assert default_alpha(r) == pytest.approx((4 * r.mean()) ** 2, rel=1e-15)
    assert alpha_caps(x, r).alpha == pytest.approx((4 * r.mean()) ** 2, rel=1e-15)


def test_large_alpha_gives_convex_hull(ball_case):
    """alpha -> infinity: the solid is the convex hull; the surface lies between the hull and
    the hull pushed out by the largest cap offset."""
    x, r, _ = ball_case
    caps = alpha_caps(x, r, alpha=1e6 * r.max() ** 2)
    hull = ConvexHull(x)
    hv = np.unique(hull.simplices)
    assert np.all(np.isin(hv, caps.ids))
    # near-flat hull tetrahedra (a point just below a hull facet) have orthoradii beyond any
    # finite alpha and stay outside: such extra boundary grains lie within 1e-4 L of the hull
    extra = np.setdiff1d(caps.ids, hv)
    dist = x[extra] @ hull.equations[:, :3].T + hull.equations[:, 3]
    L = np.ptp(x, axis=0).max()
    assert extra.size <= 3 and (extra.size == 0 or np.all(dist.max(axis=1) > -1e-4 * L))
    # each surface vertex sits t_f above its facet plane, r_f/sqrt2 <= t_f <= 2 r_f/sqrt2
    # (r_f: mean radius of the facet's grains; the upper value where the solid tetrahedron's
    # orthocentre lies outside)
    fac = caps.facets
    nrm = np.cross(x[fac[:, 1]] - x[fac[:, 0]], x[fac[:, 2]] - x[fac[:, 0]])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    t_f = ((caps.vertices[: len(fac)] - x[fac[:, 0]]) * nrm).sum(1)
    r_f = r[fac].mean(axis=1)
    assert np.all(t_f >= r_f / np.sqrt(2) * (1 - 1e-9)) and np.all(t_f <= 2 * r_f / np.sqrt(2) * (1 + 1e-9))
    # all mesh vertices are convex combinations of points within t_max of every hull plane, so
    # the enclosed volume is at most that of the hull with its planes pushed out by t_max
    hs = hull.equations.copy()
    hs[:, 3] -= t_f.max()
    big = HalfspaceIntersection(hs, x.mean(axis=0))
    assert caps.volume <= ConvexHull(big.intersections).volume * (1 + 1e-12)
    assert caps.volume > hull.volume


def test_fcc_block_outer_layer_and_box_volume():
    """Touching equal spheres, FCC blocks of n^3 cubic unit cells: boundary = outer layer exactly.

    The cap offset a/4 (= r/sqrt 2) is half the (100) layer spacing, so the flat faces of the
    surface lie on the box [-a/4, L + a/4]^3 that holds the N Laguerre cells (a^3/4 each) and
    each face cap is the square Voronoi facet of area a^2/2.  Only the 12 box edges and 8
    corners are cut: the caps of edge grains span from one face plane to the other within
    half a lattice spacing of the edge, so the cut cross-section is at most (a/2)(a/4) and the
    deficit at most 12 (L + a/2) a^2/8 (7.5 % of the box for n = 5).  Because the edge pattern
    is periodic with period a, the deficit is exactly affine in n (zero second difference).
    """
    a = 1.0e-3
    deficit = []
    for cells in (3, 4, 5):
        x, r, outer = fcc_block(cells, a)
        caps = alpha_caps(x, r)
        assert np.array_equal(caps.ids, np.nonzero(outer)[0])
        L = cells * a
        box = (L + a / 2) ** 3
        assert caps.volume <= box * (1 + 1e-12)
        assert box - caps.volume <= 12 * (L + a / 2) * a**2 / 8
        deficit.append(box - caps.volume)
        # the vertices of every facet cap lie on the box faces
        vf = caps.vertices[: len(caps.facets)]
        np.testing.assert_allclose(np.maximum(-vf, vf - L).max(axis=1), a / 4, rtol=1e-9)
        # a (100) face cap away from the edges is the square Voronoi facet a^2/2
        g = np.rint(x[caps.ids] / (a / 2)).astype(int)
        m = 2 * cells
        face_x0 = (g[:, 0] == 0) & np.all((g[:, 1:] > 1) & (g[:, 1:] < m - 1), axis=1)
        assert face_x0.sum() > 0
        np.testing.assert_allclose(
            caps.area[face_x0], np.tile([-(a**2) / 2, 0, 0], (face_x0.sum(), 1)), atol=1e-12 * a**2
        )
    # second difference: rounding of O(a^3 n^3) volumes, 1e-9 of the box is ample
    assert abs(deficit[2] - 2 * deficit[1] + deficit[0]) < 1e-9 * (5.5 * a) ** 3


def test_vtk_writer_roundtrip(tmp_path, ball_case):
    _, _, caps = ball_case
    path = tmp_path / "surf" / "caps.vtk"
    write_surface_vtk(caps, path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# vtk DataFile")
    assert "DATASET POLYDATA" in lines
    i = next(k for k, s in enumerate(lines) if s.startswith("POINTS"))
    npts = int(lines[i].split()[1])
    pts = np.array([list(map(float, s.split())) for s in lines[i + 1 : i + 1 + npts]])
    np.testing.assert_array_equal(pts, caps.vertices)  # %.17g round-trips doubles
    j = next(k for k, s in enumerate(lines) if s.startswith("POLYGONS"))
    nf = int(lines[j].split()[1])
    polys = np.array([list(map(int, s.split())) for s in lines[j + 1 : j + 1 + nf]])
    assert np.all(polys[:, 0] == 3)
    np.testing.assert_array_equal(polys[:, 1:], caps.faces)
    k = lines.index("SCALARS grain_id int 1")
    owner = np.array(lines[k + 2 : k + 2 + nf], dtype=int)
    np.testing.assert_array_equal(owner, caps.face_owner)


@pytest.mark.parametrize(
    "centers, radii, alpha, match",
    [
        (np.zeros((10, 2)), np.ones(10), None, "centers must have shape"),
        (np.zeros((10, 3)), np.ones(9), None, "radii must have shape"),
        (np.full((10, 3), np.nan), np.ones(10), None, "centers must be finite"),
        (np.random.default_rng(0).random((10, 3)), -np.ones(10), None, "radii must be finite and > 0"),
        (np.random.default_rng(0).random((10, 3)), np.ones(10), -1.0, "alpha must be"),
        (np.random.default_rng(0).random((10, 3)), np.ones(10), np.inf, "alpha must be"),
    ],
)
def test_bad_input(centers, radii, alpha, match):
    with pytest.raises(ValueError, match=match):
        alpha_caps(centers, radii, alpha)


def test_result_is_frozen(lattice_case):
    _, _, caps = lattice_case
    assert isinstance(caps, AlphaCaps)
    with pytest.raises(Exception):
        caps.volume = 1.0


def test_surface_shell_equals_full_triangulation():
    """The shell prefilter triangulates only grains near the surface; with its certificate the
    result must equal the full computation (same ids, areas and volume to rounding)."""
    from dem.boundary import alpha as mod

    x, r = jittered_lattice(22, seed=11)
    cand = mod._shell_candidates(x - x.mean(0), r, mod.default_alpha(r))
    assert cand is not None and cand.size < 0.8 * len(r)  # the shell path is really taken
    full = alpha_caps(x, r, shell=False)
    part = alpha_caps(x, r, shell=True)
    assert np.array_equal(part.ids, full.ids)
    amag = np.abs(full.area).max()
    assert np.abs(part.area - full.area).max() < 1e-12 * amag
    assert part.volume == pytest.approx(full.volume, rel=1e-12)


def test_shell_certificate_rejects_too_thin_shell():
    """A shell of only the outermost grains must fail the certificate (its solid cells would
    otherwise be accepted although removed grains enter their orthospheres)."""
    from dem.boundary import alpha as mod

    x, r = jittered_lattice(12, seed=12)
    xs = x - x.mean(0)
    w = r * r
    keep = np.arange(len(r))
    full = alpha_caps(x, r)
    # only the current boundary grains: everything below them is removed
    sub = full.ids
    res = mod._caps_from_subset(xs, r, w, sub, full.alpha, mod.DEFAULT_CAP_OFFSET, want_check=True)
    assert not mod._shell_certified(xs, w, keep, sub, res)


def test_previous_boundary_seed_gives_the_full_result():
    """`near` (the previous boundary of a moving aggregate) seeds a thinner shell; the result is
    the full computation's, also when the seed is far off (the certificate then falls back)."""
    x, r = jittered_lattice(22, seed=13)
    full = alpha_caps(x, r, shell=False)
    moved = x + np.random.default_rng(3).normal(scale=0.02e-3, size=x.shape)  # 2 % of a spacing
    fresh = alpha_caps(moved, r, shell=False)
    one_face = np.nonzero(x[:, 0] < x[:, 0].min() + 1e-3)[0]  # a seed that misses five faces
    amag = np.abs(full.area).max()
    for centres, ref, seed in ((x, full, full.ids), (moved, fresh, full.ids), (x, full, one_face)):
        part = alpha_caps(centres, r, near=seed)
        assert np.array_equal(part.ids, ref.ids)
        assert np.abs(part.area - ref.area).max() < 1e-12 * amag
        assert part.volume == pytest.approx(ref.volume, rel=1e-12)


def test_previous_boundary_seed_rejects_bad_indices():
    x, r = jittered_lattice(5, seed=1)
    for near, match in (([0, len(r)], "near: grain indices"), ([0.5, 1.5], "near must be"), ([], "near must be")):
        with pytest.raises(ValueError, match=match):
            alpha_caps(x, r, near=np.asarray(near), shell=True)


@pytest.mark.parametrize("depth", [1.5, 2.0, 2.5, 4.0])
def test_shell_certificate_matches_brute_force(depth):
    """The two-stage certificate (nearest removed grain, then every removed grain within reach
    of the doubtful spheres) decides as the check of every sphere against every removed grain.

    Shells of depth 1.5 / 2 / 2.5 / 4 rbar below the boundary grains: the first two fail (the
    second through the exact stage: about 4 % of the spheres are doubtful), 2.5 rbar passes
    only through the exact stage (one sphere doubtful), 4 rbar passes the quick test."""
    from dem.boundary import alpha as mod

    x, r = jittered_lattice(12, seed=21, rmin=0.2, rmax=1.0)  # r_max / rbar ~ 1.7: the quick test doubts
    xs = x - x.mean(0)
    w = r * r
    keep = np.arange(len(r))
    full = alpha_caps(x, r, shell=False)
    d = np.linalg.norm(xs[:, None, :] - xs[full.ids][None, :, :], axis=2).min(axis=1)
    sub = np.nonzero(d <= depth * r.mean())[0]
    res = mod._caps_from_subset(xs, r, w, sub, full.alpha, mod.DEFAULT_CAP_OFFSET, want_check=True)
    z, rho2 = res["check_spheres"]
    removed = np.setdiff1d(keep, sub)
    power = ((z[:, None, :] - xs[removed][None, :, :]) ** 2).sum(2) - w[removed][None, :]
    brute = bool(np.all(power >= rho2[:, None]))
    assert brute == (depth >= 2.5)
    assert mod._shell_certified(xs, w, keep, sub, res) == brute
