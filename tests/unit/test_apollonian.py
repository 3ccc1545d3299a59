"""3D Apollonian packings of a sphere: the fragments of a crushed grain."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dem import apollonian as ap

R = 0.7e-3  # a sand-grain radius, m; every check is relative to it

# Borkovec, De Paris & Peikert (1994): fractal dimension of the 3D Apollonian packing.
LITERATURE_DIMENSION = 2.4739


@pytest.fixture(scope="module")
def fine():
    """Packing down to R/120 (~3.4e4 fragments, ~1 s)."""
    return ap.apollonian_packing(R, R / 120)


def _same_set(c1, r1, c2, r2, rel=1e-9):
    """True when two packings hold the same spheres (to rel * R), whatever the order."""
    if r1.size != r2.size:
        return False
    dist, idx = cKDTree(c1).query(c2)
    return bool(np.all(dist < rel * R) and np.all(np.abs(r1[idx] - r2) < rel * R)
                and np.unique(idx).size == idx.size)


def test_first_generation_four_equal_tangent_spheres():
    c, r = ap.apollonian_packing(R, 0.4 * R)  # only the first generation is that big
    r1 = R / (1 + math.sqrt(1.5))
    assert r.size == 4
    np.testing.assert_allclose(r, r1, rtol=1e-14)
    assert ap.first_generation_radius(R) == pytest.approx(r1, rel=1e-15)
    # Mutually tangent and internally tangent to the parent (rounding only).
    dist = np.linalg.norm(c[:, None] - c[None], axis=2)[np.triu_indices(4, 1)]
    np.testing.assert_allclose(dist, 2 * r1, rtol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(c, axis=1), R - r1, rtol=1e-13)
    # The fracture axis (z) passes through the midpoints of two opposite edges.
    mid = (c[0] + c[1]) / 2
    np.testing.assert_allclose(mid[:2], 0, atol=1e-15 * R)
    assert mid[2] > 0
    np.testing.assert_allclose((c[2] + c[3]) / 2, -mid, atol=1e-15 * R)
    assert abs(np.dot(c[0] - c[1], c[2] - c[3])) < 1e-20  # opposite edges perpendicular


def test_fragments_disjoint_and_inside_parent(fine):
    c, r = fine
    rep = ap.overlap_report(c, r, R)
    # Required tolerance 1e-9 relative; rounding in the recursion is ~1e-15.
    assert rep["max_pair_overlap"] <= 1e-9
    assert rep["max_protrusion"] <= 1e-9
    assert rep["n_pairs_checked"] > r.size  # the check really looked at neighbours
    # Tangency: the packing is made of kissing spheres, so the closest pair touches.
    assert rep["max_pair_overlap"] > -1e-9


def _naive_reflection_orbit(min_radius, depth):
    """The plain Apollonian-group orbit: reflect every sphere of every Descartes
    quintuple except the one just created (reduced words), with no bookkeeping."""
    r1 = ap.first_generation_radius(1.0)
    a, h = r1, r1 / math.sqrt(2)
    k0 = [-1.0] + [1 / r1] * 4
    b0 = [np.zeros(3)] + [np.array(v) / r1 for v in [(a, 0, h), (-a, 0, h), (0, a, -h), (0, -a, -h)]]
    out_c = [b / k for k, b in zip(k0[1:], b0[1:])]
    out_r = [1 / k for k in k0[1:]]
    stack = [(k0, b0, -1, 0)]
    while stack:
        k, b, last, level = stack.pop()
        if level >= depth:
            continue
        for s in range(5):
            if s == last:
                continue
            kn = sum(k) - 2 * k[s]
            if kn <= 0 or 1 / kn < min_radius:
                continue
            bn = sum(b) - 2 * b[s]
            out_c.append(bn / kn)
            out_r.append(1 / kn)
            k2, b2 = list(k), list(b)
            k2[s], b2[s] = kn, bn
            stack.append((k2, b2, s, level + 1))
    return np.array(out_c), np.array(out_r)


def test_overlap_check_catches_the_duplicates_of_the_plain_orbit():
    # Three reflections round a Soddy hexlet reach the same sphere from both sides: the
    # plain orbit holds coincident (fully overlapping) copies, and the check must see it.
    c, r = _naive_reflection_orbit(0.05, depth=3)
    rep = ap.overlap_report(c, r, 1.0)
    assert rep["max_pair_overlap"] > 0.1
    i, j = rep["worst_pair"]
    assert np.linalg.norm(c[i] - c[j]) < 1e-9 and abs(r[i] - r[j]) < 1e-9  # a duplicate
    # The gap-tracked packing has each of those spheres exactly once.
    cp, rp = ap.apollonian_packing(1.0, 0.05)
    _, first = np.unique(np.round(np.column_stack([c, r]), 9), axis=0, return_index=True)
    dist, _ = cKDTree(cp).query(c[first])
    assert np.all(dist < 1e-9)  # every orbit sphere is in the packing
    assert ap.overlap_report(cp, rp, 1.0)["max_pair_overlap"] <= 1e-9
    # A single duplicated fragment is flagged too.
    c2 = np.vstack([cp, cp[-1] + 1e-12])
    r2 = np.append(rp, rp[-1])
    assert ap.overlap_report(c2, r2, 1.0)["max_pair_overlap"] > 1.9 * rp[-1]


def test_solid_fraction_rises_toward_one(fine):
    c, r = fine
    cuts = R / np.array([5, 10, 30, 60, 120])
    phi = np.array([np.sum((r[r >= x] / R) ** 3) for x in cuts])
    assert np.all(np.diff(phi) > 0)
    # The unfilled volume of an Apollonian packing falls as x^(3 - d) ~ x^0.53: fitting
    # it is a closed-form check that the gaps are being filled (slope 0.4–0.7 allowed,
    # the counting function oscillates log-periodically).
    slope = np.polyfit(np.log(cuts[1:]), np.log(1 - phi[1:]), 1)[0]
    assert 0.4 < slope < 0.7
    assert phi[-1] > 0.9  # 0.914 at R/120 (0.82 at R/30); a missed gap family lowers it


def test_complete_set_above_any_radius_independent_of_cutoff_and_order(fine):
    c, r = fine
    x = R / 60
    ref_c, ref_r = ap.apollonian_packing(R, x)
    above = r >= x
    assert _same_set(c[above], r[above], ref_c, ref_r)
    for order, seed in (("dfs", None), ("shuffled", 1), ("shuffled", 2)):
        c2, r2 = ap.apollonian_packing(R, x, order=order, seed=seed)
        assert _same_set(c2, r2, ref_c, ref_r), order
    # A cutoff that differs by less than the gap between two fragment sizes gives the
    # same set (no fragment is lost at the boundary of the cut).
    c3, r3 = ap.apollonian_packing(R, x * 0.999999)
    keep = r3 >= x
    assert _same_set(c3[keep], r3[keep], ref_c, ref_r)


def test_size_scaling_exponent_near_literature(fine, record_property):
    c, r = fine
    x = np.geomspace(R / 120, R / 12, 25)
    count = np.array([(r >= xx).sum() for xx in x])
    d_fit = -np.polyfit(np.log(x), np.log(count), 1)[0]
    record_property("apollonian_dimension_fit", d_fit)
    record_property("apollonian_fit_range", "R/120..R/12")
    print(f"N(r > x) ~ x^-d: d = {d_fit:.3f} on x in [R/120, R/12] "
          f"({count[-1]}..{count[0]} fragments); literature {LITERATURE_DIMENSION}")
    # One decade of a log-periodic counting function: +-0.05 (measured 2.477).
    assert abs(d_fit - LITERATURE_DIMENSION) < 0.05


def test_packing_has_the_tetrahedral_symmetry():
    # The construction is symmetric under the tetrahedron's group; a missed gap or an
    # extra (duplicate) fragment breaks it. Checked for the half turn about the two-fold
    # axis (1,1,0)/sqrt(2) (which also flips the fracture axis) and the rotoreflection
    # about z (quarter turn times z -> -z).
    c, r = ap.apollonian_packing(R, R / 60)
    u = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    half_turn = 2 * np.outer(u, u) - np.eye(3)
    rotoreflection = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    for op in (half_turn, rotoreflection):
        assert _same_set(c @ op.T, r, c, r)
    # A deliberately removed fragment is noticed by the same comparison.
    assert not _same_set(c[:-1] @ half_turn.T, r[:-1], c, r)


def test_packing_scales_with_parent_radius():
    c1, r1 = ap.apollonian_packing(1.0, 1 / 40)
    c2, r2 = ap.apollonian_packing(R, R / 40)
    np.testing.assert_allclose(r2, r1 * R, rtol=1e-13)
    np.testing.assert_allclose(c2, c1 * R, rtol=1e-13, atol=1e-13 * R)


def test_empty_when_cut_above_first_generation():
    c, r = ap.apollonian_packing(R, 0.5 * R)
    assert c.shape == (0, 3) and r.shape == (0,)


def test_rotate_packing_sets_fracture_axis():
    c, r = ap.apollonian_packing(R, R / 20)
    rng = np.random.default_rng(4)
    for _ in range(5):
        direction = rng.normal(size=3)
        u = direction / np.linalg.norm(direction)
        spin = rng.uniform(0, 2 * np.pi)
        rc = ap.rotate_packing(c, direction, spin=spin)
        # Rigid: distances to the centre and between fragments unchanged.
        np.testing.assert_allclose(np.linalg.norm(rc, axis=1), np.linalg.norm(c, axis=1), rtol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(rc[1:] - rc[0], axis=1),
                                   np.linalg.norm(c[1:] - c[0], axis=1), rtol=1e-12)
        # Edge midpoints of the first generation lie on the target axis.
        mid_top = (rc[0] + rc[1]) / 2
        mid_bottom = (rc[2] + rc[3]) / 2
        np.testing.assert_allclose(np.cross(mid_top, u), 0, atol=1e-12 * R)
        np.testing.assert_allclose(np.cross(mid_bottom, u), 0, atol=1e-12 * R)
        # Proper rotation (no mirror): orientation of the first-generation tetrahedron kept.
        vol0 = np.linalg.det(np.array([c[1] - c[0], c[2] - c[0], c[3] - c[0]]))
        vol1 = np.linalg.det(np.array([rc[1] - rc[0], rc[2] - rc[0], rc[3] - rc[0]]))
        assert vol1 == pytest.approx(vol0, rel=1e-12)
    # Antiparallel and identity cases.
    np.testing.assert_allclose(ap.rotate_packing(c, [0, 0, 1]), c, atol=1e-15)
    flipped = ap.rotate_packing(c, [0, 0, -1])
    np.testing.assert_allclose(np.linalg.norm(flipped, axis=1), np.linalg.norm(c, axis=1), rtol=1e-12)
    np.testing.assert_allclose(np.cross((flipped[0] + flipped[1]) / 2, [0, 0, 1]), 0, atol=1e-15)
    with pytest.raises(ValueError, match="direction"):
        ap.rotate_packing(c, [0, 0, 0])


@pytest.mark.parametrize("rule", ["scale_density", "keep_density"])
def test_comminution_limit_conserves_mass(rule, fine):
    c, r = fine
    rho = 2720.0  # Eglin sand density, kg/m^3
    d_min = 2 * R / 30
    budget = ap.comminution_limit(r, R, rho, d_min, rule=rule)
    parent_mass = rho * 4 / 3 * math.pi * R ** 3
    assert budget.parent_mass == pytest.approx(parent_mass, rel=1e-15)
    # Required: total mass in the books conserved to 1e-12 relative.
    total = budget.masses.sum() + budget.unresolved_mass
    assert abs(total - parent_mass) <= 1e-12 * parent_mass
    np.testing.assert_array_equal(budget.keep, 2 * r >= d_min)
    assert budget.masses.size == budget.keep.sum()
    kept = r[budget.keep]
    assert budget.solid_fraction == pytest.approx(np.sum(kept ** 3) / R ** 3, rel=1e-12)
    if rule == "scale_density":
        assert abs(budget.masses.sum() - parent_mass) <= 1e-12 * parent_mass
        np.testing.assert_allclose(budget.densities, rho / budget.solid_fraction, rtol=1e-12)
    else:
        np.testing.assert_allclose(budget.densities, rho, rtol=0)
        assert budget.unresolved_mass == pytest.approx((1 - budget.solid_fraction) * parent_mass, rel=1e-9)


def test_comminution_limit_errors():
    c, r = ap.apollonian_packing(R, R / 10)
    with pytest.raises(ValueError, match="d_min"):
        ap.comminution_limit(r, R, 2720.0, 2 * R)  # nothing left: grain at the limit
    with pytest.raises(ValueError, match="rule"):
        ap.comminution_limit(r, R, 2720.0, R / 10, rule="lump")
    with pytest.raises(ValueError, match="min_radius"):
        ap.apollonian_packing(R, 0.0)
    with pytest.raises(ValueError, match="order"):
        ap.apollonian_packing(R, R / 10, order="sideways")
