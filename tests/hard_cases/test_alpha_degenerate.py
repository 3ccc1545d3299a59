"""Degenerate input for the alpha-shape boundary: each case gives a correct result or one
clear ValueError, never NaN or a crash."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dem.boundary.alpha import alpha_caps

# see tests/unit/test_alpha.py: invariants are sums of O(n_b) rounded terms
REL = 1e-10


def _check_valid(caps):
    """Finite everywhere, closed (sum A_q = 0), and the volume equal to the one the cap
    triangles enclose (signed tetrahedra on their centroid, computed here).  The Gauss
    identity sum x_q (x) A_q = V I is not checked: the centroid shift enforces it."""
    for arr in (caps.area, caps.centroid, caps.vertices):
        assert np.all(np.isfinite(arr))
    assert np.isfinite(caps.volume) and caps.volume > 0
    amag = np.linalg.norm(caps.area, axis=1).sum()
    assert np.linalg.norm(caps.area.sum(0)) / amag < REL
    v, f, _ = caps.triangles
    v = v - v.mean(axis=0)      # a nearby origin: less cancellation in the triple products
    vol = np.einsum("ki,ki->", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])) / 6
    assert abs(vol - caps.volume) / caps.volume < 1e-9


def simple_cubic(n, a=1e-3):
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    return g * a, np.full(len(g), a / 2), np.any((g == 0) | (g == n - 1), axis=1)


def jittered(n, seed=0, a=1e-3):
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = (g + rng.uniform(-0.2, 0.2, g.shape)) * a
    return x, rng.uniform(0.4, 0.65, len(x)) * a


def test_perfect_simple_cubic_lattice():
    """8 cospherical points per cube, square faces split arbitrarily into two triangles that
    share one power centre (the square centre): boundary = outer layer, and a face-interior
    cap is the square a x a whatever the split."""
    n, a = 6, 1e-3
    x, r, outer = simple_cubic(n, a)
    caps = alpha_caps(x, r)
    _check_valid(caps)
    assert np.array_equal(caps.ids, np.nonzero(outer)[0])
    # the cubes of the lattice (orthoradius^2 = 3a^2/4 - a^2/4 = a^2/2 < alpha = (2a)^2) fill the
    # hull of the centres; every boundary facet lies in a hull face and the cube's orthocentre
    # is inside, so every cap vertex sits kappa r = a/(2 sqrt 2) above its face and the fan
    # points are means of them: V lies between the hull and the box pushed out by kappa r
    side = (n - 1) * a
    assert side**3 < caps.volume <= (side + 2 * a / (2 * np.sqrt(2))) ** 3 * (1 + 1e-12)
    g = np.rint(x[caps.ids] / a).astype(int)
    face = (g[:, 2] == n - 1) & np.all((g[:, :2] > 0) & (g[:, :2] < n - 1), axis=1)
    np.testing.assert_allclose(caps.area[face], np.tile([0, 0, a * a], (face.sum(), 1)), atol=1e-12 * a * a)


def test_perfect_lattice_rotated_and_permuted():
    """Cospherical input in general orientation and order: same boundary set, same volume
    (the caps do not depend on how cospherical polygons are split)."""
    x, r, outer = simple_cubic(5)
    base = alpha_caps(x, r)
    rot = Rotation.from_euler("xyz", [0.3, 1.1, -0.6]).as_matrix()
    perm = np.random.default_rng(1).permutation(len(r))
    c2 = alpha_caps((x @ rot.T)[perm], r[perm])
    _check_valid(c2)
    assert np.array_equal(np.sort(perm[c2.ids]), base.ids)
    # rotation breaks exact cosphericity at rounding level only; 1e-9 relative
    assert c2.volume == pytest.approx(base.volume, rel=1e-9)


def test_nearly_degenerate_lattice_jitter():
    """Jitter at 1e-13 of the spacing: slivers with rounding-level volume must not give NaN.
    A face site pushed below its face plane by the jitter is, exactly, not on the hull, so
    the boundary set is a subset of the outer layer; the volume changes only at the jitter
    level times the surface area (here far below 1e-9 relative)."""
    x, r, outer = simple_cubic(5)
    base = alpha_caps(x, r)
    xj = x + np.random.default_rng(2).uniform(-1e-16, 1e-16, x.shape)
    caps = alpha_caps(xj, r)
    _check_valid(caps)
    assert np.all(outer[caps.ids])
    assert caps.volume == pytest.approx(base.volume, rel=1e-9)


def test_coplanar_points_raise():
    rng = np.random.default_rng(0)
    x = np.c_[rng.random((50, 2)), np.zeros(50)]
    with pytest.raises(ValueError, match="coplanar"):
        alpha_caps(x, np.full(50, 0.05))


def test_collinear_points_raise():
    x = np.c_[np.linspace(0, 1, 20), np.zeros(20), np.zeros(20)]
    with pytest.raises(ValueError, match="coplanar or collinear"):
        alpha_caps(x, np.full(20, 0.05))


def test_duplicate_centres():
    """Duplicates: the smaller (or, equal, the later) copy is hidden; the result equals the
    packing without the copies."""
    x, r = jittered(6)
    base = alpha_caps(x, r)
    dup = base.ids[::3]
    x2 = np.concatenate([x, x[dup], x[dup]])
    r2 = np.concatenate([r, r[dup] * 0.5, r[dup]])  # smaller copies and equal copies
    # same alpha: the default (4 rbar)^2 counts every radius given, hidden ones included
    caps = alpha_caps(x2, r2, alpha=base.alpha)
    _check_valid(caps)
    assert np.array_equal(caps.ids, base.ids)
    np.testing.assert_allclose(caps.area, base.area, rtol=0, atol=1e-12 * np.abs(base.area).max())
    assert caps.volume == pytest.approx(base.volume, rel=1e-12)


def test_duplicate_centre_larger_copy_wins():
    x, r = jittered(5)
    base = alpha_caps(x, r)
    q = base.ids[0]
    x2 = np.concatenate([x, x[[q]]])
    r2 = np.concatenate([r, [r[q] * 1.5]])
    caps = alpha_caps(x2, r2, alpha=base.alpha)
    _check_valid(caps)
    assert len(r) in caps.ids and q not in caps.ids


def test_all_points_identical_raise():
    with pytest.raises(ValueError, match="at least 4 distinct"):
        alpha_caps(np.ones((10, 3)), np.full(10, 0.1))


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_fewer_than_four_grains_raise(n):
    with pytest.raises(ValueError, match="at least 4"):
        alpha_caps(np.random.default_rng(0).random((n, 3)), np.full(n, 0.1))


def test_four_grains_single_tetrahedron():
    """4 grains: one tetrahedron; every grain is on the boundary, sum A_q = 0, and each face's
    vector area is split among its three grains."""
    x = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]) * 1e-3
    r = np.full(4, 0.3e-3)
    caps = alpha_caps(x, r)
    _check_valid(caps)
    assert np.array_equal(caps.ids, np.arange(4))
    assert len(caps.facets) == 4


def test_hidden_grain_inside_larger_one():
    """A small grain concentric with a big boundary grain has larger power everywhere, so its
    power cell is empty: no cap, and the result equals the packing without it.  (An
    off-centre inner grain is not always hidden: its power cell can reach far outside.)"""
    x, r = jittered(6, seed=4)
    base = alpha_caps(x, r)
    q = base.ids[5]
    x2 = np.concatenate([x, x[[q]] + 1e-9 * r[q]])
    r2 = np.concatenate([r, [0.2 * r[q]]])
    caps = alpha_caps(x2, r2, alpha=base.alpha)
    _check_valid(caps)
    assert len(r) not in caps.ids
    assert np.array_equal(caps.ids, base.ids)
    np.testing.assert_allclose(caps.area, base.area, rtol=0, atol=1e-9 * np.abs(base.area).max())


def test_alpha_too_small_raises():
    x, r = jittered(5)
    with pytest.raises(ValueError, match="increase alpha"):
        alpha_caps(x, r, alpha=1e-6 * r.min() ** 2)


def test_two_separate_clusters():
    """Two clusters far apart: two closed surfaces; volume is the sum."""
    x, r = jittered(5, seed=5)
    a = alpha_caps(x, r)
    shift = np.array([0.1, 0, 0])
    both = alpha_caps(np.concatenate([x, x + shift]), np.concatenate([r, r]), alpha=a.alpha)
    _check_valid(both)
    assert both.n_boundary == 2 * a.n_boundary
    assert both.volume == pytest.approx(2 * a.volume, rel=1e-9)


def test_extreme_polydispersity():
    """Radii spanning a factor 100 (crushing fragments among parents): valid result."""
    rng = np.random.default_rng(6)
    x, r = jittered(7, seed=6)
    small = rng.random(len(r)) < 0.3
    r = np.where(small, r * 0.01, r)
    caps = alpha_caps(x, r)
    _check_valid(caps)


def test_near_duplicate_centres_use_exact_vertex_matching(monkeypatch):
    """Centres 1e-10 m apart cannot be told apart in the 6-digit serialization; the exact
    17-digit re-read must be taken, and the result must match a direct exact matching."""
    from dem.boundary import alpha as mod

    x, r = jittered(6, seed=8)
    base = alpha_caps(x, r)
    q = base.ids[:5]
    x2 = np.concatenate([x, x[q] + 1e-10])
    r2 = np.concatenate([r, r[q] * 1.01])  # slightly larger: not hidden
    calls = []
    orig = mod._match_vertices_exact
    monkeypatch.setattr(mod, "_match_vertices_exact", lambda p, xs: calls.append(1) or orig(p, xs))
    caps = alpha_caps(x2, r2, alpha=base.alpha)
    assert calls, "the exact re-read was not used"
    _check_valid(caps)
    # the larger near-copies carry the caps (almost) alone; the volume barely moves
    assert caps.volume == pytest.approx(base.volume, rel=1e-2)


def test_non_manifold_edge(monkeypatch):
    """Two tetrahedra sharing only an edge: four boundary facets meet at that edge; they
    must be paired across the exterior wedges so that the surface stays closed."""
    from dem.boundary import alpha as mod

    x = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0.5], [0.5, 1, 0.5], [-1, 0, 0.5], [-0.5, -1, 0.5]]) * 1e-3
    r = np.full(6, 0.1e-3)
    calls = []
    orig = mod._pair_nonmanifold
    monkeypatch.setattr(mod, "_pair_nonmanifold", lambda *a: calls.append(1) or orig(*a))
    # alpha between the two tetrahedra's orthoradii and those of the cells spanning the gap
    caps = alpha_caps(x, r, alpha=0.5e-6)
    assert calls, "no non-manifold edge was formed"
    _check_valid(caps)
    assert caps.n_boundary == 6
