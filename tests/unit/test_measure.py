"""Tests of dem.measure: stress averages, kinematics, ancillary grid, finite-strain measures."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from dem.measure import (
    AncillaryGrid,
    biot_strain,
    biot_stress,
    contact_stress,
    cube_surface_grid,
    deformation_gradient,
    first_piola_kirchhoff,
    green_lagrange_strain,
    hencky_strain,
    jacobian,
    love_weber_stress,
    mean_stress,
    polar_decomposition,
    second_piola_kirchhoff,
    triangle_area_vectors,
    velocity_gradient,
    vertex_area_vectors,
)

# Round-off tolerance for exact identities in double precision on O(1) data: sums of a few
# thousand products lose a few ulps each, so 1e-12 leaves margin and still catches any real
# error (which would be O(mesh size) or O(1)).
EXACT = 1e-12


def _sphere_mesh(n=400, radius=1.3, seed=0):
    """Closed triangulated sphere-like polyhedron (hull of random points), outward faces."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p = radius * p / np.linalg.norm(p, axis=1, keepdims=True)
    t = ConvexHull(p).simplices
    a = triangle_area_vectors(p, t)
    cen = p[t].mean(axis=1)
    flip = np.einsum("ij,ij->i", a, cen) < 0
    t[flip] = t[flip][:, [0, 2, 1]]
    return p, t


def _faces(p, t):
    """Face centroids, area vectors and enclosed volume of a closed mesh."""
    a = triangle_area_vectors(p, t)
    c = p[t].mean(axis=1)
    return c, a, float(np.einsum("ij,ij->", c, a) / 3.0)


def _random_F(rng, amp=0.3):
    F = np.eye(3) + amp * rng.uniform(-1, 1, (3, 3))
    assert np.linalg.det(F) > 0
    return F


def test_closed_surface_identities():
    p, t = _sphere_mesh()
    c, a, V = _faces(p, t)
    assert np.abs(a.sum(axis=0)).max() < EXACT * np.abs(a).sum()
    np.testing.assert_allclose(c.T @ a, V * np.eye(3), atol=EXACT * V)
    B = vertex_area_vectors(p, t)
    np.testing.assert_allclose(p.T @ B, V * np.eye(3), atol=EXACT * V)


def test_cube_surface_grid_is_closed_cube():
    v, t = cube_surface_grid(5)
    assert v.shape == (6 * 25 + 2, 3) and t.shape == (12 * 25, 3)
    B = vertex_area_vectors(v, t)
    # Closed, outward, volume 8 of the cube [-1,1]^3 (exact for planar faces).
    assert np.abs(B.sum(axis=0)).max() < EXACT
    np.testing.assert_allclose(v.T @ B, 8.0 * np.eye(3), atol=EXACT * 8)
    # Each edge used exactly twice in opposite directions (a closed oriented 2-manifold).
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    fwd = {tuple(x) for x in e}
    assert len(fwd) == len(e) and all((b, a) in fwd for a, b in fwd)


def test_love_weber_recovers_uniform_traction_stress():
    p, t = _sphere_mesh()
    x, A, V = _faces(p, t)
    rng = np.random.default_rng(1)
    s = rng.normal(size=(3, 3))
    sigma = 1e6 * (s + s.T)  # Pa
    res = love_weber_stress(A @ sigma.T, x, V)  # f_q = sigma A_q
    np.testing.assert_allclose(res.stress, sigma, atol=EXACT * np.abs(sigma).max())
    assert res.skew < EXACT * np.abs(sigma).max()
    assert np.abs(res.net_force).max() < EXACT * np.abs(sigma).max() * np.abs(A).sum()
    # A non-symmetric traction map shows up in the skew part, not in the stress.
    W = 1e5 * np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 0.0]])
    res2 = love_weber_stress(A @ (sigma + W).T, x, V)
    np.testing.assert_allclose(res2.stress, sigma, atol=EXACT * np.abs(sigma).max())
    assert res2.skew == pytest.approx(np.linalg.norm(W), rel=1e-10)
    assert 0 < res2.relative_skew < 1


def test_contact_stress_equals_love_weber_in_equilibrium():
    # Grains with arbitrary pair forces; each grain's external force balances its contacts.
    # Then sum_c f_c (x) l_c = sum_p f_p^ext (x) x_p exactly (per-grain force balance).
    rng = np.random.default_rng(2)
    n = 60
    xg = rng.uniform(0, 1e-2, (n, 3))
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.1])
    fc = rng.normal(size=(len(pairs), 3))  # force on grain i from grain j, N
    fext = np.zeros((n, 3))
    np.add.at(fext, pairs[:, 0], -fc)
    np.add.at(fext, pairs[:, 1], fc)
    V = 1e-6
    cs = contact_stress(fc, xg[pairs[:, 1]] - xg[pairs[:, 0]], V)
    lw = love_weber_stress(fext, xg, V)
    np.testing.assert_allclose(cs.full, lw.full, atol=1e-10 * np.abs(lw.full).max())
    assert cs.net_force is None


def test_contact_stress_sign_repulsion_is_compressive():
    # Two grains pushed apart along x by a repulsive contact: f on grain i points from j to i.
    l = np.array([[2e-3, 0, 0]])
    f_on_i = np.array([[-5.0, 0, 0]])
    s = contact_stress(f_on_i, l, 1e-9).stress
    assert s[0, 0] == pytest.approx(-5.0 * 2e-3 / 1e-9) and s[0, 0] < 0


def test_direct_F_and_L_exact_on_closed_surface():
    p, t = _sphere_mesh()
    X, A0, V0 = _faces(p, t)
    rng = np.random.default_rng(3)
    F = _random_F(rng)
    shift = np.array([0.2, -0.1, 3.0])
    np.testing.assert_allclose(deformation_gradient(X @ F.T + shift, A0, V0), F, atol=EXACT)
    L = rng.normal(size=(3, 3))
    np.testing.assert_allclose(velocity_gradient(X @ L.T + shift, A0, V0), L, atol=EXACT * np.abs(L).max())


def _aggregate(seed=4, n_surface=600, n_interior=400, shape="sphere"):
    """Grain centres: a rough star-shaped outer layer plus interior grains (m)."""
    rng = np.random.default_rng(seed)
    if shape == "sphere":
        d = rng.normal(size=(n_surface, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        surf = d * (5e-3 * (1 + 0.03 * rng.uniform(-1, 1, (n_surface, 1))))
    else:  # a box 10 x 6 x 4 mm with jittered points on its faces
        u = rng.uniform(-1, 1, (n_surface, 3))
        ax = rng.integers(0, 3, n_surface)
        u[np.arange(n_surface), ax] = np.sign(u[np.arange(n_surface), ax])
        surf = u * np.array([5e-3, 3e-3, 2e-3]) + 5e-5 * rng.uniform(-1, 1, (n_surface, 3))
    inner = rng.uniform(-1.5e-3, 1.5e-3, (n_interior, 3))
    centres = np.concatenate([inner, surf]) + np.array([1e-2, 2e-2, -3e-3])
    return centres, np.arange(n_interior, n_interior + n_surface)


ROT = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()
HOMOGENEOUS = {
    "identity": np.eye(3),
    "stretch": np.diag([1.2, 0.9, 0.76]),
    "simple_shear": np.array([[1, 0.4, 0], [0, 1, 0], [0, 0, 1.0]]),
    "rotation": ROT,
    "general": ROT @ np.array([[1.1, 0.05, -0.2], [0.0, 0.8, 0.1], [0.03, 0.0, 1.3]]),
}


@pytest.mark.parametrize("shape", ["sphere", "box"])
@pytest.mark.parametrize("name", list(HOMOGENEOUS))
def test_ancillary_grid_F_exact_for_homogeneous_deformation(shape, name):
    X, bids = _aggregate(shape=shape)
    grid = AncillaryGrid.from_reference(X, bids, n_cells=6)
    np.testing.assert_allclose(grid.ref_points.T @ grid.ref_area, grid.ref_volume * np.eye(3),
                               atol=EXACT * grid.ref_volume)
    F = HOMOGENEOUS[name]
    x = X @ F.T + np.array([1e-3, -4e-3, 2e-3])  # plus a rigid translation
    np.testing.assert_allclose(grid.deformation_gradient(x), F, atol=EXACT)
    assert grid.volume(x) == pytest.approx(np.linalg.det(F) * grid.ref_volume, rel=1e-10)
    # A homogeneous velocity field v = L x gives L back.
    L = np.array([[0.1, -2.0, 0.3], [0.5, 0.0, 1.0], [-0.2, 0.4, -0.7]])
    np.testing.assert_allclose(grid.velocity_gradient(x, x @ L.T), L, atol=EXACT * 10)


def test_ancillary_grid_tracks_material_points_when_boundary_changes():
    # The grid depends only on the reference boundary grains; the current boundary set is
    # irrelevant. Grains added, reordered interior grains, extra grains: F unchanged.
    X, bids = _aggregate()
    grid = AncillaryGrid.from_reference(X, bids, n_cells=4)
    F = HOMOGENEOUS["general"]
    extra = np.random.default_rng(5).uniform(-1, 1, (50, 3))
    x = np.concatenate([X @ F.T, extra])
    np.testing.assert_allclose(grid.deformation_gradient(x), F, atol=EXACT)


def test_ancillary_grid_exact_with_dented_boundary_and_repeated_directions():
    # Boundary list holding interior grains (a dented, non-star-shaped surface) and a grain
    # exactly behind another as seen from the centre: the grid stays closed and F exact.
    X, bids = _aggregate()
    c = X[bids].mean(axis=0)
    behind = c + 0.5 * (X[bids[0]] - c)
    X2 = np.concatenate([X, behind[None]])
    ids = np.concatenate([bids, np.arange(50), [X2.shape[0] - 1]])
    grid = AncillaryGrid.from_reference(X2, ids, n_cells=6, center=c)
    assert np.abs(grid.ref_area.sum(axis=0)).max() < EXACT * np.abs(grid.ref_area).sum()
    F = HOMOGENEOUS["general"]
    np.testing.assert_allclose(grid.deformation_gradient(X2 @ F.T), F, atol=EXACT)


def test_ancillary_grid_with_grain_fluctuations_is_close():
    # Non-affine grain displacements of relative size eta perturb F by O(eta); the average
    # over hundreds of grid points reduces it further. eta = 1e-3 -> require < 1e-3.
    X, bids = _aggregate()
    grid = AncillaryGrid.from_reference(X, bids, n_cells=8)
    F = np.diag([1.001, 1.001, 0.998])
    rng = np.random.default_rng(6)
    x = X @ F.T + 1e-3 * 5e-3 * rng.normal(size=X.shape)
    assert np.abs(grid.deformation_gradient(x) - F).max() < 1e-3


def test_ancillary_grid_bad_input():
    X, bids = _aggregate()
    with pytest.raises(ValueError, match="at least 4"):
        AncillaryGrid.from_reference(X, bids[:3])
    with pytest.raises(ValueError, match="surround"):
        # centre outside the aggregate
        AncillaryGrid.from_reference(X, bids, center=X.mean(axis=0) + 1.0)
    with pytest.raises(ValueError, match="finite"):
        Xn = X.copy()
        Xn[0, 0] = np.nan
        AncillaryGrid.from_reference(Xn, bids)


def test_strain_measures_uniaxial_stretch():
    lam = 1.25
    F = np.diag([lam, 1.0, 1.0])
    E, H, Bt = green_lagrange_strain(F), hencky_strain(F), biot_strain(F)
    np.testing.assert_allclose(E, np.diag([(lam**2 - 1) / 2, 0, 0]), atol=EXACT)
    np.testing.assert_allclose(H, np.diag([np.log(lam), 0, 0]), atol=EXACT)
    np.testing.assert_allclose(hencky_strain(F, "spatial"), H, atol=EXACT)
    np.testing.assert_allclose(Bt, np.diag([lam - 1, 0, 0]), atol=EXACT)
    assert jacobian(F) == pytest.approx(lam)


def test_strain_measures_vanish_for_rotation():
    for F in (ROT, ROT.T, Rotation.from_rotvec([0, 0, 3.0]).as_matrix()):
        for m in (green_lagrange_strain(F), hencky_strain(F), hencky_strain(F, "spatial"), biot_strain(F)):
            assert np.abs(m).max() < EXACT


def test_polar_decomposition_and_hencky_of_simple_shear():
    g = 0.8
    F = np.array([[1, g, 0], [0, 1, 0], [0, 0, 1.0]])
    R, U, V = polar_decomposition(F)
    np.testing.assert_allclose(R @ U, F, atol=EXACT)
    np.testing.assert_allclose(V @ R, F, atol=EXACT)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=EXACT)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(U, U.T, atol=EXACT)
    assert np.all(np.linalg.eigvalsh(U) > 0)
    # Closed form: principal stretches of simple shear are g/2 +- sqrt(1 + g^2/4), 1.
    l1 = g / 2 + np.sqrt(1 + g**2 / 4)
    np.testing.assert_allclose(np.linalg.eigvalsh(hencky_strain(F)), [-np.log(l1), 0, np.log(l1)], atol=EXACT)
    np.testing.assert_allclose(green_lagrange_strain(F), [[0, g / 2, 0], [g / 2, g**2 / 2, 0], [0, 0, 0]], atol=EXACT)
    # Hencky: exp(2H) = C
    lam, N = np.linalg.eigh(hencky_strain(F))
    np.testing.assert_allclose(N @ np.diag(np.exp(2 * lam)) @ N.T, F.T @ F, atol=1e-12)


def test_stress_measure_identities():
    rng = np.random.default_rng(7)
    s = rng.normal(size=(3, 3))
    sigma = 1e6 * (s + s.T)
    F = HOMOGENEOUS["general"]
    J = np.linalg.det(F)
    P = first_piola_kirchhoff(sigma, F)
    S = second_piola_kirchhoff(sigma, F)
    T = biot_stress(sigma, F)
    R = polar_decomposition(F)[0]
    tol = EXACT * 1e6 * 10
    np.testing.assert_allclose(P @ F.T, J * sigma, atol=tol)
    np.testing.assert_allclose(S, S.T, atol=tol)
    np.testing.assert_allclose(S, np.linalg.solve(F, P), atol=tol)
    np.testing.assert_allclose(F @ S @ F.T, J * sigma, atol=tol)
    np.testing.assert_allclose(R @ T, P, atol=tol)
    np.testing.assert_allclose(biot_stress(sigma, F, symmetric=True), 0.5 * (T + T.T), atol=tol)


def test_work_conjugacy_along_a_path():
    # P : F_dot = S : E_dot = sym(T_Biot) : U_dot = J sigma : D, checked with central
    # differences (step 1e-6: truncation error ~1e-12 relative, round-off ~1e-10).
    rng = np.random.default_rng(8)
    s = rng.normal(size=(3, 3))
    sigma = s + s.T
    F0 = HOMOGENEOUS["general"]
    Fd = rng.normal(size=(3, 3))
    h = 1e-6
    Fp, Fm = F0 + h * Fd, F0 - h * Fd
    Edot = (green_lagrange_strain(Fp) - green_lagrange_strain(Fm)) / (2 * h)
    Udot = (polar_decomposition(Fp)[1] - polar_decomposition(Fm)[1]) / (2 * h)
    L = Fd @ np.linalg.inv(F0)
    D = 0.5 * (L + L.T)
    w_P = np.sum(first_piola_kirchhoff(sigma, F0) * Fd)
    w_S = np.sum(second_piola_kirchhoff(sigma, F0) * Edot)
    w_T = np.sum(biot_stress(sigma, F0, symmetric=True) * Udot)
    w_s = np.linalg.det(F0) * np.sum(sigma * D)
    for w in (w_S, w_T, w_s):
        assert w == pytest.approx(w_P, rel=1e-7)


def test_stacked_tensors_and_bad_input():
    Fs = np.stack([HOMOGENEOUS[k] for k in HOMOGENEOUS])
    E = green_lagrange_strain(Fs)
    for i, F in enumerate(Fs):
        np.testing.assert_allclose(E[i], green_lagrange_strain(F), atol=EXACT)
        np.testing.assert_allclose(hencky_strain(Fs)[i], hencky_strain(F), atol=EXACT)
    with pytest.raises(ValueError, match="determinant"):
        green_lagrange_strain(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="finite"):
        hencky_strain(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="frame"):
        hencky_strain(np.eye(3), "lab")
    with pytest.raises(ValueError, match="volume"):
        love_weber_stress(np.ones((2, 3)), np.ones((2, 3)), 0.0)
    with pytest.raises(ValueError, match="rows"):
        love_weber_stress(np.ones((2, 3)), np.ones((3, 3)), 1.0)


def test_mean_stress_is_compression_positive_of_a_tension_positive_tensor():
    """p = -tr(sigma)/3: an isotropic compression -p I (tension positive) gives +p, as a (3,3)
    tensor and as its six components; a shear-only state gives 0; other shapes are refused."""
    p = 2.5e6
    assert mean_stress(-p * np.eye(3)) == p
    assert mean_stress(np.array([-p, -p, -p, 1.0e5, 0.0, -3.0e4])) == p
    assert mean_stress(np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [2.0, 3.0, 0.0]])) == 0.0
    with pytest.raises(ValueError, match="shape"):
        mean_stress(np.zeros(3))
