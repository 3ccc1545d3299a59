"""Continuum measures of a grain aggregate from its boundary and its contacts (dissertation ch. 4).

Pure numpy/scipy; the boundary geometry comes in as arrays (boundary grain ids, outward area
vectors A_q, surface points x_q, enclosed volume V, as `dem.boundary.alpha.alpha_caps`
returns them), so this module depends on no particular surface code.

Contents
--------
* Love-Weber stress from boundary forces, sigma = (1/V) sum_q f_q (x) x_q (eq. 4.48), and the
  contact-based average over grains, sigma = (1/V) sum_c f_c (x) l_c.
* Deformation gradient F = (1/V0) sum_q x_q (x) A_q0 (eq. 4.38) and velocity gradient
  L = (1/V) sum_q v_q (x) A_q.
* `AncillaryGrid`: the fixed regular surface grid of ch. 4 (Figs 4.5-4.7) through which F is
  measured while the boundary grain set changes (design in its docstring).
* Finite-strain measures (eqs. 4.49-4.54): polar decomposition, Green-Lagrange, Hencky and
  Biot strains; first and second Piola-Kirchhoff and Biot stresses.

Conventions: tensors are (3, 3) numpy arrays (the strain/stress functions also take stacks
(..., 3, 3)); a (x) b has components a_i b_j; tension is positive. Units SI: forces N,
positions m, areas m^2, volumes m^3, stresses Pa, velocities m/s, L in 1/s.

Sign convention (the project's, at every function and table interface)
----------------------------------------------------------------------
* Every tensor is tension positive: Cauchy stress (3,3) or its six components (6,) in the order
  xx yy zz xy xz yz (``STRESS_COMPONENTS``), the contact virial sum_c f_c (x) l_c (J; V sigma), tractions
  and boundary forces.  A compressed aggregate has a negative diagonal.  Table columns that
  are tensor components (``stress_xx_Pa`` ... ``stress_yz_Pa``) follow it.
* A scalar that is compression positive says so in its name: ``pressure_Pa``,
  ``mean_stress_Pa`` = p = -tr(sigma)/3 (:func:`mean_stress`), ``sigma_c_Pa`` (the confining
  stress), ``q_Pa`` (the deviator of a triaxial path, axial minus lateral compression), and
  the axial/lateral/principal stresses of the continuum (HEP) and crushing criteria, which
  follow the dissertation's compression-positive plots; their docstrings say so.
* LAMMPS' pressure tensor (``compute pressure``) is compression positive; its values are
  turned to this convention where they are read (:meth:`dem.engine.Engine.contact_stress`,
  :meth:`dem.engine.Engine.contact_virial`, the path records of :mod:`dem.paths`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial import ConvexHull

__all__ = [
    "STRESS_COMPONENTS",
    "mean_stress",
    "StressAverage",
    "love_weber_stress",
    "contact_stress",
    "deformation_gradient",
    "velocity_gradient",
    "triangle_area_vectors",
    "vertex_area_vectors",
    "cube_surface_grid",
    "AncillaryGrid",
    "jacobian",
    "polar_decomposition",
    "right_cauchy_green",
    "left_cauchy_green",
    "green_lagrange_strain",
    "hencky_strain",
    "biot_strain",
    "first_piola_kirchhoff",
    "second_piola_kirchhoff",
    "biot_stress",
]


STRESS_COMPONENTS = ("xx", "yy", "zz", "xy", "xz", "yz")  # the order of a (6,) tensor's components


def stress_components(sigma) -> np.ndarray:
    """The six components (6,) in ``STRESS_COMPONENTS`` order of a symmetric (3, 3) tensor."""
    s = np.asarray(sigma, dtype=float)
    if s.shape != (3, 3):
        raise ValueError(f"stress must be (3, 3), got shape {s.shape}")
    return np.array([s[0, 0], s[1, 1], s[2, 2], s[0, 1], s[0, 2], s[1, 2]])


def stress_tensor(components) -> np.ndarray:
    """The symmetric (3, 3) tensor of six components (6,) in ``STRESS_COMPONENTS`` order."""
    xx, yy, zz, xy, xz, yz = np.asarray(components, dtype=float)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def mean_stress(stress) -> float:
    """Mean stress p = -tr(sigma)/3 (Pa, compression positive) of a tension-positive stress,
    given as its six components (6,) in ``STRESS_COMPONENTS`` order or as a (3, 3) tensor."""
    s = np.asarray(stress, dtype=float)
    if s.shape not in ((6,), (3, 3)):
        raise ValueError(f"stress must be (6,) or (3, 3), got shape {s.shape}")
    normal = s[:3] if s.shape == (6,) else np.diagonal(s)
    # -(mean) rather than mean(-s): the same number either way (negation is exact)
    return -float(normal.mean())


# ----------------------------------------------------------------------------- input checks


def vector_rows(a, name: str, n: int | None = None) -> np.ndarray:
    """``a`` as a finite float array of shape (n, 3) (rows: points or vectors), or a
    ValueError naming ``name``; with ``n`` the row count is checked too."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} must have {n} rows, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return a


def _volume(v, name: str = "volume") -> float:
    v = float(v)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {v}")
    return v


def _tensors(a, name: str) -> np.ndarray:
    t = np.asarray(a, dtype=float)
    if t.ndim < 2 or t.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return t


def _deformation(F, name: str = "F") -> tuple[np.ndarray, np.ndarray]:
    F = _tensors(F, name)
    J = np.linalg.det(F)
    if np.any(J <= 0.0):
        raise ValueError(f"{name} must have a positive determinant (J > 0), got min J = {np.min(J)}")
    return F, J


def _T(a):
    return np.swapaxes(a, -1, -2)


# ----------------------------------------------------------------------------- stress averages


class StressAverage(NamedTuple):
    """A volume-averaged stress.

    stress : (3, 3) symmetric part of the average, Pa (the Cauchy stress estimate).
    full : (3, 3) the sum as computed, before symmetrization, Pa.
    skew : Frobenius norm of the skew part of `full`, Pa (zero for a body in moment balance
        with forces at the points used).
    relative_skew : skew / |full| in [0, 1] (0 when full is zero).
    net_force : (3,) sum of the boundary forces, N, for the Love-Weber sum (the average
        depends on the origin unless it is zero); None for the contact average.
    """

    stress: np.ndarray
    full: np.ndarray
    skew: float
    relative_skew: float
    net_force: np.ndarray | None


def _split(full: np.ndarray, net_force) -> StressAverage:
    sym = 0.5 * (full + full.T)
    skew = float(np.linalg.norm(0.5 * (full - full.T)))
    nf = float(np.linalg.norm(full))
    return StressAverage(sym, full, skew, 0.0 if nf == 0.0 else skew / nf, net_force)


def love_weber_stress(forces, positions, volume) -> StressAverage:
    """Love-Weber average Cauchy stress from external boundary forces (eq. 4.48).

    sigma_ij = (1/V) sum_q f_i^q x_j^q

    Parameters
    ----------
    forces : (Q, 3) external forces on the boundary grains, N.
    positions : (Q, 3) points where they act (cap centroids x_q or grain centres), m.
    volume : enclosed volume V, m^3.

    Valid in static equilibrium (the inertial term of eq. 4.47 is dropped). Returns the
    symmetric part as `stress` and the skew part's size separately.
    """
    f = vector_rows(forces, "forces")
    x = vector_rows(positions, "positions", f.shape[0])
    V = _volume(volume)
    return _split(f.T @ x / V, f.sum(axis=0))


def contact_stress(forces, branches, volume) -> StressAverage:
    """Contact-based average stress over the grains, sigma = (1/V) sum_c f_c (x) l_c.

    Parameters
    ----------
    forces : (C, 3) contact force f_c acting on grain i of contact c, exerted by grain j, N.
    branches : (C, 3) branch vector l_c = x_j - x_i from the centre of grain i to that of
        grain j, m. (Flipping both the grain the force acts on and the branch direction gives
        the same product; what matters is that f_c acts on the grain l_c starts from.)
    volume : volume the grains fill together with their voids, m^3.

    With this convention a repulsive contact (f_c pointing from j to i, against l_c) adds a
    compressive, negative, stress. Each contact is listed once. In static equilibrium the
    result equals the Love-Weber sum of the external forces applied at the grain centres.
    """
    f = vector_rows(forces, "forces")
    l = vector_rows(branches, "branches", f.shape[0])
    V = _volume(volume)
    return _split(f.T @ l / V, None)


# ----------------------------------------------------------------------------- kinematics


def deformation_gradient(positions, ref_area, ref_volume) -> np.ndarray:
    """F = (1/V0) sum_q x_q (x) A_q0 (eq. 4.38).

    positions : (Q, 3) current positions of the points that carried the reference area
        vectors, m. ref_area : (Q, 3) reference outward area vectors, m^2. ref_volume : V0,
    m^3. Exact for a homogeneous deformation when the reference surface is closed
    (sum A_q0 = 0, sum X_q (x) A_q0 = V0 I). The set of points must be the same in both
    configurations; with a changing boundary use `AncillaryGrid`.
    """
    A = vector_rows(ref_area, "ref_area")
    x = vector_rows(positions, "positions", A.shape[0])
    return x.T @ A / _volume(ref_volume, "ref_volume")


def velocity_gradient(velocities, area, volume) -> np.ndarray:
    """L = (1/V) sum_q v_q (x) A_q on the current surface, 1/s.

    velocities : (Q, 3) m/s; area : (Q, 3) current outward area vectors, m^2; volume : m^3.
    """
    A = vector_rows(area, "area")
    v = vector_rows(velocities, "velocities", A.shape[0])
    return v.T @ A / _volume(volume)


# ----------------------------------------------------------------------------- meshes


def _triangles(triangles, n_vertices: int) -> np.ndarray:
    t = np.asarray(triangles)
    if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
        raise ValueError(f"triangles must be an integer array of shape (T, 3), got {t.dtype} {t.shape}")
    if t.size and (t.min() < 0 or t.max() >= n_vertices):
        raise ValueError("triangles index vertices out of range")
    return t


def triangle_area_vectors(vertices, triangles) -> np.ndarray:
    """(T, 3) area vectors a_T = (x1 - x0) x (x2 - x0) / 2 of oriented triangles, m^2."""
    x = vector_rows(vertices, "vertices")
    t = _triangles(triangles, x.shape[0])
    return 0.5 * np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]])


def vertex_area_vectors(vertices, triangles) -> np.ndarray:
    """(n_v, 3) vertex area vectors B_k = (1/3) sum of a_T over the triangles at vertex k.

    For a piecewise-linear closed surface, sum_T int_T x (x) n dS = sum_k x_k (x) B_k exactly,
    so sum_k x_k (x) B_k = V I and (1/V) sum_k (F x_k) (x) B_k = F for any F.
    """
    x = vector_rows(vertices, "vertices")
    t = _triangles(triangles, x.shape[0])
    a = triangle_area_vectors(x, t) / 3.0
    B = np.zeros_like(x)
    for c in range(3):
        np.add.at(B, t[:, c], a)
    return B


def cube_surface_grid(n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Regular grid on the surface of the cube [-1, 1]^3 (the tessellated unit cube, Fig. 4.6a).

    n_cells squares along each edge, each square split into two triangles. Returns
    (vertices (6 n^2 + 2, 3), triangles (12 n^2, 3)) with every triangle oriented outward and
    vertices shared across cube edges, so the mesh is closed.
    """
    n = int(n_cells)
    if n < 1:
        raise ValueError(f"n_cells must be at least 1, got {n_cells}")
    index: dict[tuple[int, int, int], int] = {}
    verts: list[tuple[int, int, int]] = []
    tris = []
    # (normal axis, u axis, v axis) with e_u x e_v = +e_normal
    frames = ((0, 1, 2), (1, 2, 0), (2, 0, 1))
    for a, u, v in frames:
        for s in (1, -1):
            if s < 0:
                u, v = v, u  # flip orientation so the face stays outward
            ids = np.empty((n + 1, n + 1), dtype=np.int64)
            for i in range(n + 1):
                for j in range(n + 1):
                    p = [0, 0, 0]
                    p[a] = s * n
                    p[u] = -n + 2 * i
                    p[v] = -n + 2 * j
                    key = tuple(p)
                    if key not in index:
                        index[key] = len(verts)
                        verts.append(key)
                    ids[i, j] = index[key]
            for i in range(n):
                for j in range(n):
                    p00, p10, p11, p01 = ids[i, j], ids[i + 1, j], ids[i + 1, j + 1], ids[i, j + 1]
                    tris.append((p00, p10, p11))
                    tris.append((p00, p11, p01))
            if s < 0:
                u, v = v, u
    return np.asarray(verts, dtype=float) / n, np.asarray(tris, dtype=np.int64)


# ----------------------------------------------------------------------------- ancillary grid


@dataclass(frozen=True)
class AncillaryGrid:
    """Fixed regular surface grid that carries F across boundary updates (ch. 4, Figs 4.5-4.7).

    Design. The boundary grain set changes as grains move, so eq. 4.38 cannot pair current
    boundary points with reference area vectors directly. At the reference configuration:

    1. the reference boundary grain centres X_i are triangulated as a radial graph seen from
       their centre c: the convex hull of the unit directions (X_i - c)/|X_i - c| gives the
       connectivity, the triangles join the grain centres themselves (a closed surface for
       any boundary that surrounds c; a star-shaped boundary gives one without folds);
    2. a regular grid on the cube surface (`cube_surface_grid`, Fig. 4.6a) is projected
       radially from c onto that triangulated surface (Fig. 4.6b): each grid point k lies on
       a surface triangle (i1, i2, i3) with barycentric weights w_k (sum 1), so
       Y_k = sum_m w_km X_im;
    3. the grid's own triangles give fixed reference vertex area vectors B_k and volume
       V0 = (1/3) sum_k Y_k . B_k (a closed polyhedron, so sum_k Y_k (x) B_k = V0 I).

    At any later time the grid points follow the same grains as material points,
    y_k = sum_m w_km x_im(t), whether or not those grains are still on the boundary, and
    F = (1/V0) sum_k y_k (x) B_k. Because the weights reproduce affine maps exactly, F is exact
    for every homogeneous deformation x = F X + t. The rate follows the same way:
    F_dot = (1/V0) sum_k v_k (x) B_k and L = F_dot F^-1.

    The dissertation's second stage (stretching the grid radially onto the current
    Laguerre cap surface, Fig. 4.7) only moves the grid by about a grain radius normal to the
    surface; it is not applied here because it would break the exactness for homogeneous
    deformation and F does not need it.

    Attributes: grain_ids (M, 3) int indices into the full grain array; weights (M, 3);
    ref_points (M, 3) m; triangles (T, 3) int grid connectivity; ref_area (M, 3) m^2;
    ref_volume m^3; center (3,) m.
    """

    grain_ids: np.ndarray
    weights: np.ndarray
    ref_points: np.ndarray
    triangles: np.ndarray
    ref_area: np.ndarray
    ref_volume: float
    center: np.ndarray

    @classmethod
    def from_reference(cls, centers, boundary_ids, n_cells: int = 8, center=None) -> "AncillaryGrid":
        """Build the grid at the reference configuration.

        centers : (N, 3) reference centres of all grains, m.
        boundary_ids : (n_b,) indices into `centers` of the reference boundary grains
            (n_b >= 4, surrounding `center`).
        n_cells : grid squares per cube edge (6 n_cells^2 + 2 grid points).
        center : (3,) projection centre, m; default the mean of the boundary centres. The
            boundary grains must surround it, else ValueError.
        """
        X_all = vector_rows(centers, "centers")
        ids = np.asarray(boundary_ids)
        if ids.ndim != 1 or not np.issubdtype(ids.dtype, np.integer):
            raise ValueError("boundary_ids must be a 1-D integer array")
        ids = np.unique(ids)
        if ids.size < 4:
            raise ValueError(f"boundary_ids needs at least 4 distinct grains, got {ids.size}")
        if ids.min() < 0 or ids.max() >= X_all.shape[0]:
            raise ValueError("boundary_ids index grains out of range of centers")
        X = X_all[ids]
        c = X.mean(axis=0) if center is None else np.asarray(center, dtype=float).reshape(3)
        r = X - c
        rn = np.linalg.norm(r, axis=1)
        scale = rn.max()
        if np.any(rn <= 1e-9 * scale):
            raise ValueError("a boundary grain sits at the projection centre; choose another center")
        d = r / rn[:, None]
        try:
            hull = ConvexHull(d)
        except Exception as exc:  # qhull errors: flat or degenerate direction sets
            raise ValueError(f"boundary grains do not surround the centre in 3-D ({exc})") from None
        h = -hull.equations[:, 3]
        if np.any(h <= 1e-9):
            raise ValueError("boundary grains do not surround the projection centre")
        nrm = hull.equations[:, :3]
        simp = hull.simplices.copy()
        # orient every hull facet outward
        flip = np.einsum("fi,fi->f", np.cross(d[simp[:, 1]] - d[simp[:, 0]], d[simp[:, 2]] - d[simp[:, 0]]), nrm) < 0
        simp[flip] = simp[flip][:, [0, 2, 1]]
        # Planar triangles of grain centres over the hull facets. det = r1 r2 r3 det(d1, d2, d3)
        # is positive for any outward facet, so the surface is a closed radial graph through
        # the boundary grains even where the aggregate itself is not star-shaped; only
        # numerically flat facets (nearly coincident directions) are rejected.
        M = np.stack([r[simp[:, 0]], r[simp[:, 1]], r[simp[:, 2]]], axis=-1)  # (F, 3, 3) columns
        detM = np.linalg.det(M)
        if np.any(detM <= 1e-14 * scale**3):
            raise ValueError("boundary grain directions from the centre are degenerate (flat facets)")

        gdir, tris = cube_surface_grid(n_cells)
        gdir = gdir / np.linalg.norm(gdir, axis=1, keepdims=True)
        # The ray t*d leaves the hull of directions through the facet maximizing (n.d)/h.
        # Chunked so the (points x facets) score matrix stays near 1e7 entries.
        g_over_h = nrm / h[:, None]
        step = max(1, int(1e7 // max(1, g_over_h.shape[0])))
        f_of = np.concatenate([np.argmax(gdir[i:i + step] @ g_over_h.T, axis=1)
                               for i in range(0, gdir.shape[0], step)])
        mu = np.linalg.solve(M[f_of], gdir[..., None])[..., 0]
        w = mu / mu.sum(axis=1, keepdims=True)
        gid = ids[simp[f_of]]
        Y = np.einsum("km,kmi->ki", w, X_all[gid])
        B = vertex_area_vectors(Y, tris)
        V0 = float(np.einsum("ki,ki->", Y, B) / 3.0)
        if not V0 > 0.0:
            raise ValueError("the ancillary grid encloses no volume")
        return cls(gid, w, Y, tris, B, V0, c)

    def points(self, centers) -> np.ndarray:
        """(M, 3) current grid points y_k = sum_m w_km x_im from all grain centres (N, 3), m."""
        x = vector_rows(centers, "centers")
        if self.grain_ids.max() >= x.shape[0]:
            raise ValueError("centers has fewer grains than the reference configuration")
        return np.einsum("km,kmi->ki", self.weights, x[self.grain_ids])

    def deformation_gradient(self, centers) -> np.ndarray:
        """F = (1/V0) sum_k y_k (x) B_k from current grain centres (N, 3), m."""
        return self.points(centers).T @ self.ref_area / self.ref_volume

    def velocity_gradient(self, centers, velocities) -> np.ndarray:
        """L = F_dot F^-1 (1/s) from current centres (N, 3), m, and velocities (N, 3), m/s."""
        F, _ = _deformation(self.deformation_gradient(centers))
        v = vector_rows(velocities, "velocities", np.asarray(centers).shape[0])
        Fdot = np.einsum("km,kmi->ki", self.weights, v[self.grain_ids]).T @ self.ref_area / self.ref_volume
        return Fdot @ np.linalg.inv(F)

    def volume(self, centers) -> float:
        """Volume enclosed by the current grid, m^3 (equals det(F) V0 for homogeneous motion)."""
        y = self.points(centers)
        return float(np.einsum("ki,ki->", y, vertex_area_vectors(y, self.triangles)) / 3.0)


# ----------------------------------------------------------------------------- strain measures


def jacobian(F) -> np.ndarray | float:
    """J = det F (must be > 0)."""
    _, J = _deformation(F)
    return J


def polar_decomposition(F) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F = R U = V R (eq. 4.50): rotation R, right stretch U, left stretch V (via SVD)."""
    F, _ = _deformation(F)
    W, s, Zt = np.linalg.svd(F)
    R = W @ Zt  # det R = +1 because det F > 0 and s > 0
    U = _T(Zt) @ (s[..., :, None] * Zt)
    V = W @ (s[..., :, None] * _T(W))
    return R, U, V


def right_cauchy_green(F) -> np.ndarray:
    """C = F^T F."""
    F, _ = _deformation(F)
    return _T(F) @ F


def left_cauchy_green(F) -> np.ndarray:
    """B = F F^T."""
    F, _ = _deformation(F)
    return F @ _T(F)


def green_lagrange_strain(F) -> np.ndarray:
    """E = (F^T F - I)/2 (eq. 4.53, whose printed F^-T is read as F^T)."""
    return 0.5 * (right_cauchy_green(F) - np.eye(3))


def hencky_strain(F, frame: str = "material") -> np.ndarray:
    """Hencky (logarithmic) strain: material H = ln U = ln(C)/2 (eq. 4.49) or spatial h = ln(B)/2.

    Computed from the eigen-decomposition of C = F^T F (frame="material") or B = F F^T
    (frame="spatial").
    """
    if frame == "material":
        C = right_cauchy_green(F)
    elif frame == "spatial":
        C = left_cauchy_green(F)
    else:
        raise ValueError(f"frame must be 'material' or 'spatial', got {frame!r}")
    lam, N = np.linalg.eigh(C)
    return N @ (0.5 * np.log(lam)[..., :, None] * _T(N))


def biot_strain(F) -> np.ndarray:
    """Biot strain U - I."""
    return polar_decomposition(F)[1] - np.eye(3)


# ----------------------------------------------------------------------------- stress measures


def _stress_and_F(sigma, F):
    s = _tensors(sigma, "sigma")
    F, J = _deformation(F)
    return s, F, J


def first_piola_kirchhoff(sigma, F) -> np.ndarray:
    """P = J sigma F^-T (eq. 4.52), Pa; work-conjugate to F."""
    s, F, J = _stress_and_F(sigma, F)
    return np.asarray(J)[..., None, None] * s @ _T(np.linalg.inv(F))


def second_piola_kirchhoff(sigma, F) -> np.ndarray:
    """S = F^-1 P = J F^-1 sigma F^-T (eq. 4.54), Pa; work-conjugate to E."""
    s, F, J = _stress_and_F(sigma, F)
    Fi = np.linalg.inv(F)
    return np.asarray(J)[..., None, None] * Fi @ s @ _T(Fi)


def biot_stress(sigma, F, symmetric: bool = False) -> np.ndarray:
    """Biot stress T = J R^T sigma F^-T = R^T P (eq. 4.51), Pa.

    As printed, T is not symmetric in general; symmetric=True returns (T + T^T)/2, the part
    work-conjugate to the rate of U (P : F_dot = sym(T) : U_dot).
    """
    P = first_piola_kirchhoff(sigma, F)
    R = polar_decomposition(F)[0]
    T = _T(R) @ P
    return 0.5 * (T + _T(T)) if symmetric else T
