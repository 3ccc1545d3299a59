"""Weighted alpha-shape boundary of a sphere packing and its Laguerre area vectors.

`alpha_caps(centers, radii)` finds the grains on the outer surface of a free particle
aggregate and gives each of them an outward area vector A_q, a surface point x_q and the
enclosed volume V (dissertation ch. 4, "LaGuerre-Voronoi diagrams on particle aggregate
boundaries").  These are what the micro-boundary conditions need: SUBC forces
f_q = sigma . A_q, KUBC velocities v_q = L . x_q, and the boundary measures
F = (1/V) sum x_q (x) A_q.

Construction
------------
1. Regular (weighted Delaunay) triangulation of the grain centres with weights w = r^2.
   For each tetrahedron the orthosphere (centre z, squared radius rho^2 = |z - c|^2 - w, the
   same for its four weighted vertices) is computed.
2. Weighted alpha shape, regularized: the solid is the union of tetrahedra with
   rho^2 <= alpha.  Out-tetrahedra not connected to the outside (through out-tetrahedra) are
   cavities and are counted as solid, so the boundary is the *outer* surface only.  Boundary
   facets are the triangles between a solid tetrahedron and an outside one, oriented
   outward; dangling edges and isolated grains are not part of the surface.
3. Laguerre caps.  Each boundary facet f = (i, j, k) is dual to an edge of the power diagram,
   the line y_f + t n_f through the facet's power centre y_f (the point in the facet plane of
   equal power to i, j, k) along the outward unit normal n_f.  Following the reference
   construction (fictitious exterior spheres resting on the boundary facets), the surface
   vertex of the facet is the point v_f = y_f + t_f n_f of that edge, t_f = kappa r_f
   outward (r_f: mean radius of the facet's grains), raised to the solid tetrahedron's
   orthocentre when that lies further out (so that v_f stays on the power edge shared by the
   cells of i, j and k), but never above 2 kappa r_f nor above the alpha-sphere centre.
   Grain q's cap is the polygon through the vertices v_f of its incident boundary facets,
   fanned from p_q, their mean weighted by the facets' angles at q (so that cospherical
   polygons give the same p_q however they are split).  Two neighbouring caps share the
   segment v_f v_g.  Where neither limit (2 kappa r_f above, obtuse facets below) acts, that
   segment lies in the radical plane of the two grains: the cap lies in the grain's own
   Laguerre cell with its rim on that cell's faces, the caps cut the boundary Laguerre cells
   into an inner part and the exterior, and V is the volume of the Laguerre cells so
   clipped.  Obtuse facets have their power centre outside the triangle (far
   outside for needles, which would fold the caps); for them y_f is replaced by the closest
   point of the triangle, a continuous choice that leaves the exact Laguerre cell only there.
   A_q is the vector area of the cap (it depends only on the rim, not on p_q); the caps form
   a closed, consistently oriented 2-chain, hence sum A_q = 0 to rounding.  Edges shared by
   more than two boundary facets are paired across their exterior wedges.
4. Surface points.  The area-weighted cap centroid xbar_q is shifted by G . A_q with one 3x3
   matrix G (least-norm correction) so that the discrete Gauss identity
   sum_q x_q (x) A_q = V I holds exactly; the caps are not planar, so the lumped centroids
   alone satisfy it only to O(cap size x cap curvature).  The identity is what makes
   sum sigma.A_q and sum x_q x sigma.A_q vanish for symmetric sigma (no net force or torque
   from a uniform SUBC traction) and F = I in the reference configuration.  The largest
   shift is reported as `AlphaCaps.centroid_shift`.

kappa = 1/sqrt(2) (`cap_offset`) puts the surface half a layer spacing outside the centres of
an FCC (100) face of touching spheres, so a box-shaped FCC block encloses the volume of its
Laguerre cells, which is its box.

Default alpha
-------------
alpha = (4 rbar)^2 with rbar the mean of the radii given (hidden grains included).  Interior pores of a dense packing have
orthoradii of order rbar (touching equal spheres: rho^2 = r^2 in octahedral holes and r^2/2
in tetrahedral ones; random dense packings reach about (1.5 r)^2), so alpha = (4 rbar)^2
fills every pore with a wide margin, while surface dimples narrower than about 4 rbar are
bridged, which is the outer surface a probe of a few grain sizes sees.  The mean radius
rather than the minimum (the dissertation's Yade examples use (22 r_min)^2) keeps the rule
stable when crushing adds tiny fragments.  Pass `alpha` explicitly for other choices.
The factor 4 is the default of the scene field ``boundary_settings.alpha_radius_factor``
(workflow/schemas/scene.schema.yaml), read from there; a micro-boundary run takes the scene's
value (dem.boundary.micro).  Yade's alpha (``TesselationWrapper.getAlphaCaps``) for the same
surface is about 4x this project's for probes large against the grains (Yade's (8 rbar)^2
gives the boundary of the default here) and about 3.1x for a Yade probe of (4 rbar)^2
(measured against Yade 2023.02a).

Library choice
--------------
CGAL `Regular_triangulation_3` through the PyPI `cgal` bindings: exact predicates with
symbolic perturbation, so perfect lattices (many cospherical points), coplanar subsets and
duplicate centres give a valid triangulation without zero-volume cells, and it is the
fastest of the three candidates timed for this project (FACTS.md: 0.10 s / 0.74 s / 7.5 s at
N = 1e4 / 1e5 / 1e6, against 0.2 s / 4 s / 63 s for a 4-D lifted qhull hull, which also
returns zero-volume tetrahedra on lattices, and 0.7 s / 10 s / 100 s for gudhi's weighted
AlphaComplex).  The bindings (cgal 6.0.1) have no bulk array or binary export: the
triangulation's `write_to_file(path, precision)` writes the same text (3x slower at 17
digits), and iterating cell handles from Python costs about 0.7 us per cell plus 0.6 us per
vertex lookup, against about 1.3 us per cell for the whole text export with neighbours.  So
the triangulation is read back through its text serialization (one string: the point lines
by pandas' C reader, the cell and neighbour indices by numpy; vertices are matched to the
input by their printed coordinates, with an exact 17-digit re-read when that is ambiguous);
all geometry afterwards is vectorized numpy over arrays of cells and facets.  The exterior is
grown outside-in from the infinite cells, one layer of neighbours at a time, so that only the
cells it reaches (the exterior and the solid cells on it: at N = 1e5, 31 % of the seeded
shell's cells, 25 % of the grid shell's, 7 % of the full triangulation's) get an
orthosphere.  Floating-point slivers of the exact triangulation (relative volume <
1e-10) take the orthosphere limit of co-circular points, or are outside otherwise.

Surface shell
-------------
For N > 5000 only a surface shell is triangulated: when the caller knows where the surface
was (``near``: the boundary of the previous update of a moving aggregate), the grains within
2 rbar + r_max of those grains (about 2 x the boundary count on a jittered lattice: 23 000 of
97 000 grains at N = 1e5); otherwise, or if that shell fails, the grains within 2 h + 2 r_max
of the outside of a coarse occupancy grid (h = 2.5 rbar; 60 to 90 % of a 1e4-grain block);
if that fails too, all grains.  Both selections are one pass over the N centres on a grid
plus a tree query of the few grains near the seed, so no step but the triangulation of the
shell grows faster than N.

A certificate then checks that no removed grain enters the orthosphere of any exterior
tetrahedron or of any solid tetrahedron on a boundary facet; such simplices belong to the
full regular triangulation, so the boundary is the same.  The check decides as the test of
every sphere against every removed grain, without a search structure over the removed grains
(most of a large aggregate): spheres are first cleared by a lower bound of their distance to
the grid cells holding removed grains (bounding box, then the nearest outer cell), the rest
exactly against the removed grains within two cells of the shell (nearest grain in power
distance, through a 4-D tree of lifted centres), and by the same cell bound against those
further in (exactly, for any sphere it does not clear).

Measured here (benchmarks/alpha_caps.py, jittered cubic packing, one process on a 2-core
Xeon shared with other jobs at load average 11 to 15, so the process's CPU time is the
number: wall time was 4 to 8 x that; the seeded update is the one a running coupling makes;
refresh: the approximate update `refresh_caps`, see below; medians of 5 / 3 / 1 calls):

=====  ==========  ============  ========  =========  ==========  =============  ======
N      n_boundary  seeded shell  first, s  seeded, s  refresh, s  peak RSS, GB   target
=====  ==========  ============  ========  =========  ==========  =============  ======
1e5    11 263      23 409        0.52      0.46       0.058       0.37           0.3 s
1e6    54 447      116 034       3.55      3.68       0.46        0.63           1.5 s
5e6    160 370     345 170       12.6      9.04       1.18        1.77           8 s
=====  ==========  ============  ========  =========  ==========  =============  ======

CPU of the seeded update by phase (s; 1e5 / 1e6 / 5e6): shell 0.03 / 0.25 / 0.66, CGAL
construction 0.13 / 1.04 / 2.17, text export 0.12 / 1.03 / 2.42, parse and vertex match
0.05 / 0.40 / 0.90, geometry 0.09 / 0.59 / 1.49, certificate 0.04 / 0.38 / 1.39.  The exact
update does not meet the targets: CGAL's construction and text export alone take 11 to 18
us of CPU per shell grain here (0.25 s at 1e5, 2.1 s at 1e6, 4.6 s at 5e6), and the seeded
shell is near its least, the boundary grains and the layer below them (2.1 x the boundary
count; at 1e5 a shell of 2.7 instead of 3.2 rbar holds 1 % fewer grains, and one of 2.5 rbar
fails the certificate).  Through these bindings, on this machine, an exact update stays above
the targets whatever the rest costs.

Nor does the triangulation of one update carry over to the next.  At 1e5 grains, every grain
moved by 0.05 r in a random direction (the benchmark's seeded update): of the 47 300 cells the
exterior front reaches (exterior cells and boundary solids) 12 900 (27 %) are no longer cells
of the regular triangulation (a grain enters their orthosphere), and of the 22 500 boundary
facets 3 460 (15 %) change (their solid tetrahedron is no longer a cell or no longer solid,
or the alpha sphere on their outer side is no longer empty); at 0.005 r still 5 % and 1.6 %
(measured once, by a script not kept).  The exterior cells' orthospheres are large, so a
small motion flips them; a triangulation repaired around the changed facets and their
neighbours would re-triangulate most of the surface at every update.

Approximate update
------------------
`refresh_caps` keeps the boundary facets of an earlier surface and computes their caps at
new positions: no shell, no triangulation, no certificate, only the caps (module doc, steps 3
and 4) of the n_f facets.  Sum A_q = 0 and sum x_q (x) A_q = V I hold exactly as above; what
is approximate is the boundary itself, that of the earlier positions.  benchmarks/alpha_caps.py
(mode ``refresh``, every grain moved 0.05 r since the earlier surface) gives its error
beside its time: the traction error ||f - f_exact|| / ||f_exact|| (f_q = sigma . A_q, all
grains) is 0.146 / 0.145 / 0.145 at 1e5 / 1e6 / 5e6 grains against 0.162 / 0.160 / 0.160 for
the earlier surface unchanged (what a coupling applies between updates); the volume error is
1.1e-4 / 5.4e-5 / 2.1e-5, and 2 % of the boundary grains differ from the exact set.  The
exact per-grain area vectors change mostly through facet flips (above), which a refresh does
not follow, so it buys little accuracy over keeping the earlier surface: the exact
boundary's per-grain tractions themselves jump that much over such a motion (their resultant
and moment stay exact), and only a coupled run's stress tells what either costs
(benchmarks/subc_coupling.py; not measured for the refresh).
Its CPU per update is in the table above (0.058 / 0.46 / 1.18 s at 1e5 / 1e6 / 5e6 grains,
within the targets; the exact update is not).

Hidden grains (empty power cell: inside a larger grain, exact duplicate centres, or small
fragments in a pore) are not vertices of the regular triangulation and never carry a cap.

Units: SI throughout (m, m^2, m^3); alpha in m^2.
"""

from __future__ import annotations

import io
import os
import tempfile
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from dem.config import schema_defaults
from dem.state import atomic_path

__all__ = ["AlphaCaps", "PHASES", "alpha_caps", "alpha_from_radius_factor", "default_alpha",
           "refresh_caps", "write_surface_vtk"]

#: multiple of the mean radius giving the default probe radius sqrt(alpha) (see module doc):
#: the default of the scene field boundary_settings.alpha_radius_factor, its one home
DEFAULT_ALPHA_RADIUS_FACTOR = float(schema_defaults({}, "scene", "boundary_settings")["alpha_radius_factor"])
#: default cap offset as a multiple of the facet's mean radius (see module doc)
DEFAULT_CAP_OFFSET = 1.0 / np.sqrt(2.0)

# Relative size below which a tetrahedron's volume (|det| / product of edge lengths) or a
# facet's area (|m|^2 / product of squared edge lengths) is treated as degenerate in floating
# point: the triangulation is exact, the float geometry of such slivers is not.
_FLAT_TOL = 1e-10


@dataclass(frozen=True)
class AlphaCaps:
    """Boundary of a sphere aggregate: grains, Laguerre area vectors, surface points.

    Attributes
    ----------
    ids : (n_b,) int64
        Indices (into the input arrays) of the boundary grains, sorted ascending.
    area : (n_b, 3) float
        Outward area vector A_q of each boundary grain's cap, m^2.  sum(area) = 0.
    centroid : (n_b, 3) float
        Surface point x_q of each cap, m (see module doc, step 4).
    volume : float
        Enclosed volume V = (1/3) sum x_q . A_q, m^3.
    alpha : float
        Squared probe radius used, m^2.
    vertices : (m, 3) float
        Surface mesh vertices, m.
    faces : (k, 3) int64
        Surface triangles (indices into `vertices`), counter-clockwise seen from outside.
    face_owner : (k,) int64
        Grain index (into the input arrays) that owns each triangle.
    facets : (n_f, 3) int64
        Boundary facets of the alpha shape (grain indices), outward-oriented.
    centroid_shift : float
        Largest |x_q - xbar_q| of the closure correction, m (diagnostic).
    facet_apex : (n_f,) int64 or None
        Fourth grain of each boundary facet's solid tetrahedron (grain index), what
        `refresh_caps` needs besides `facets`; None for a surface read back without it.
    """

    ids: np.ndarray
    area: np.ndarray
    centroid: np.ndarray
    volume: float
    alpha: float
    vertices: np.ndarray
    faces: np.ndarray
    face_owner: np.ndarray
    facets: np.ndarray
    centroid_shift: float
    facet_apex: np.ndarray | None = None

    @property
    def triangles(self):
        """(vertices (m,3) m, faces (k,3), face_owner (k,)) of the surface mesh."""
        return self.vertices, self.faces, self.face_owner

    @property
    def n_boundary(self) -> int:
        """Number of boundary grains."""
        return int(self.ids.size)


def alpha_from_radius_factor(radii, radius_factor: float) -> float:
    """Squared probe radius alpha = (radius_factor rbar)^2, m^2 (radii (N,) m, rbar their mean)."""
    r = np.asarray(radii, dtype=float)
    return float((float(radius_factor) * r.mean()) ** 2)


def default_alpha(radii) -> float:
    """Default squared probe radius alpha = (4 rbar)^2, m^2 (rbar = mean radius, m)."""
    return alpha_from_radius_factor(radii, DEFAULT_ALPHA_RADIUS_FACTOR)


# ----------------------------------------------------------------------------------------
# input checks


def _check_inputs(centers, radii, alpha, cap_offset):
    c = np.asarray(centers, dtype=float)
    r = np.asarray(radii, dtype=float)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"centers must have shape (N, 3); got {c.shape}")
    if r.shape != (c.shape[0],):
        raise ValueError(f"radii must have shape ({c.shape[0]},) to match centers; got {r.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("centers must be finite (no NaN or inf)")
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError("radii must be finite and > 0")
    if c.shape[0] < 4:
        raise ValueError(
            f"centers: at least 4 non-coplanar grains are needed for a closed 3-D boundary; got {c.shape[0]}"
        )
    if alpha is None:
        alpha = default_alpha(r)
    else:
        alpha = float(alpha)
        if not np.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"alpha must be a finite squared length > 0 (m^2) or None; got {alpha}")
    if cap_offset is None:
        cap_offset = DEFAULT_CAP_OFFSET
    else:
        cap_offset = float(cap_offset)
        if not np.isfinite(cap_offset) or cap_offset < 0:
            raise ValueError(f"cap_offset must be finite and >= 0 (multiple of the radius); got {cap_offset}")
    return c, r, alpha, cap_offset


# ----------------------------------------------------------------------------------------
# regular triangulation (CGAL) read back into arrays


def _dedupe(x, r):
    """Representative index per distinct centre: the largest radius, then the lowest index.

    Returns (keep,) sorted indices.  Exact duplicate centres are otherwise merged by CGAL in
    an order-dependent way; the smaller ones are hidden anyway.  Fast path: one sort on the
    first coordinate; the full lexicographic sort only over runs of equal first coordinates.
    """
    o = np.argsort(x[:, 0], kind="stable")
    x0 = x[o, 0]
    tie = np.zeros(len(o), dtype=bool)
    tie[1:] = x0[1:] == x0[:-1]
    if not tie.any():
        return np.arange(len(r))
    tie[:-1] |= tie[1:]
    cand = o[tie]
    order = cand[np.lexsort((cand, -r[cand], x[cand, 2], x[cand, 1], x[cand, 0]))]
    xs = x[order]
    dup = np.zeros(len(order), dtype=bool)
    dup[1:] = np.all(xs[1:] == xs[:-1], axis=1)
    drop = order[dup]
    keep = np.ones(len(r), dtype=bool)
    keep[drop] = False
    return np.nonzero(keep)[0]


def _parse_triangulation_text(s, exact=False):
    """Parse CGAL's Triangulation_3 text format -> (dim, points (n,4), cells (m,4), nbrs (m,4)).

    Vertex indices in `cells` are 1-based file indices, 0 being the infinite vertex.  The
    point lines are read by pandas' C reader (about 3x faster than numpy's for floats), or by
    numpy when `exact` (17-digit text: numpy's parse is correctly rounded, so the doubles
    round-trip); the (much longer) index part by numpy as integers, about 4x faster than as
    floats.
    """
    i1 = s.index("\n")
    dim = int(s[:i1])
    if dim < 3:
        return dim, None, None, None
    n = int(s[i1 + 1 : s.index("\n", i1 + 1)])  # without a split: it would copy the whole text
    parts = s.split("\n", n + 2)
    pts = None
    if not exact:
        pts = pd.read_csv(io.StringIO("\n".join(parts[2 : n + 2])), sep=" ", header=None,
                          dtype=float, engine="c").to_numpy()
    if pts is None or pts.shape != (n, 4):  # exact, or lines not as expected: numpy decides
        pts = np.fromstring(" ".join(parts[2 : n + 2]), sep=" ").reshape(n, 4)
    ints = np.fromstring(parts[n + 2], sep=" ", dtype=np.int64)
    m = int(ints[0])
    cells = ints[1 : 1 + 4 * m].reshape(m, 4)
    nbrs = ints[1 + 4 * m : 1 + 8 * m].reshape(m, 4)
    return dim, pts, cells, nbrs


def _triangulate(xs, w, clock=None, ids=None):
    """Regular triangulation of weighted points.

    Parameters
    ----------
    xs : (n,3) float, distinct points (m);  w : (n,) weights r^2 (m^2).
    clock : `_PhaseClock` or None;  ids : (n,) int, optional labels of the points.

    Returns
    -------
    cells : (m,4) int64 indices into xs (or their `ids`), -1 for the infinite vertex
    nbrs : (m,4) int64, neighbour opposite each vertex
    """
    from CGAL import _CGAL_Kernel
    from CGAL.CGAL_Triangulation_3 import Regular_triangulation_3

    # the raw SWIG constructors skip the Python proxy layer (3x faster for many points)
    new_wp = _CGAL_Kernel.new_Weighted_point_3
    new_p = _CGAL_Kernel.new_Point_3
    # map over coordinate columns: no Python-level loop body, 2x faster than a comprehension
    pts = list(map(new_wp, map(new_p, *xs.T.tolist()), w.tolist()))
    tri = Regular_triangulation_3(pts)
    if clock is not None:
        clock.lap("cgal_build")
    if tri.dimension() < 3:
        raise ValueError(
            "centers: the grains are coplanar or collinear (the triangulation has dimension "
            f"{tri.dimension()}), so they enclose no volume"
        )
    text = str(tri)
    if clock is not None:
        clock.lap("cgal_export")
    dim, fpts, cells, nbrs = _parse_triangulation_text(text)
    del text
    # Map file vertices back to input rows.  The text has 6 significant digits, so match by
    # nearest neighbour and accept only unambiguous matches; otherwise re-read with full
    # precision (17 digits round-trips doubles exactly).
    vmap = _match_vertices(fpts[:, :3], xs)
    if vmap is None:
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "tri.txt")
            tri.write_to_file(path, 17)
            with open(path) as fh:
                dim, fpts, cells, nbrs = _parse_triangulation_text(fh.read(), exact=True)
        vmap = _match_vertices_exact(fpts[:, :3], xs)
    lut = np.concatenate([[-1], vmap if ids is None else ids[vmap]])
    if clock is not None:
        clock.lap("parse")
    return lut[cells], nbrs


def _match_vertices(p, xs):
    scale = np.abs(xs).max()
    tol = 1e-5 * max(scale, np.finfo(float).tiny)
    # an unbalanced tree builds 2x faster and queries as fast on these well-spread points; the
    # second neighbour only matters within 3 tol (ambiguity), so the search stops there
    tree = cKDTree(xs, balanced_tree=False, compact_nodes=False)
    k = min(2, len(xs))
    d, idx = tree.query(p, k=k, distance_upper_bound=3 * tol)
    if k == 1:
        d = d[:, None]
        idx = idx[:, None]
    if np.any(d[:, 0] > tol):
        return None
    if k == 2 and np.any(d[:, 1] <= 3 * tol):
        return None
    first = idx[:, 0]
    if np.bincount(first, minlength=len(xs)).max() > 1:  # two file vertices on one centre
        return None
    return first


def _match_vertices_exact(p, xs):
    lookup = {tuple(row): i for i, row in enumerate(xs.tolist())}
    try:
        return np.array([lookup[tuple(row)] for row in p.tolist()], dtype=np.int64)
    except KeyError as exc:  # would mean the serialization lost precision
        raise RuntimeError("triangulation vertices could not be matched to the input centres") from exc


# ----------------------------------------------------------------------------------------
# geometry helpers (vectorized)


def _orthospheres(x, w, cells):
    """Orthocentres z (m,3) and squared orthoradii rho2 (m,) of finite tetrahedra; flat -> nan.

    Written on coordinate columns (1-D arrays): about 3x faster than (m,3) cross products.
    """
    X, Y, Z = (np.ascontiguousarray(x[:, k]) for k in range(3))
    i0, i1, i2, i3 = cells[:, 0], cells[:, 1], cells[:, 2], cells[:, 3]
    x0, y0, z0 = X[i0], Y[i0], Z[i0]
    ax, ay, az = X[i1] - x0, Y[i1] - y0, Z[i1] - z0
    bx, by, bz = X[i2] - x0, Y[i2] - y0, Z[i2] - z0
    cx, cy, cz = X[i3] - x0, Y[i3] - y0, Z[i3] - z0
    w0 = w[i0]
    aa = ax * ax + ay * ay + az * az
    bb = bx * bx + by * by + bz * bz
    cc = cx * cx + cy * cy + cz * cz
    b1 = aa - w[i1] + w0
    b2 = bb - w[i2] + w0
    b3 = cc - w[i3] + w0
    # b x c, c x a, a x b
    bcx, bcy, bcz = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx
    cax, cay, caz = cy * az - cz * ay, cz * ax - cx * az, cx * ay - cy * ax
    abx, aby, abz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    det = ax * bcx + ay * bcy + az * bcz
    ok = np.abs(det) > _FLAT_TOL * np.sqrt(aa * bb * cc)
    inv = 0.5 / np.where(ok, det, 1.0)
    ux = (b1 * bcx + b2 * cax + b3 * abx) * inv
    uy = (b1 * bcy + b2 * cay + b3 * aby) * inv
    uz = (b1 * bcz + b2 * caz + b3 * abz) * inv
    rho2 = ux * ux + uy * uy + uz * uz - w0
    z = np.stack([x0 + ux, y0 + uy, z0 + uz], axis=1)
    z[~ok] = np.nan
    rho2[~ok] = np.nan
    return z, rho2


def _cell_orthospheres(x, w, fc):
    """Orthocentres z (k,3) m and squared orthoradii rho2 (k,) m^2 of finite cells fc (k,4).

    Flat slivers (exact triangulation, inexact float geometry) get z = nan and, if the four
    weighted points are co-circular (the fourth has the facet's orthocircle power), the
    orthosphere limit rho2 = the largest facet orthocircle; otherwise rho2 = inf (outside).
    """
    z, rho2 = _orthospheres(x, w, fc)
    bad = np.isnan(rho2)
    if np.any(bad):
        bc = fc[bad]
        fr = []
        cocirc = np.ones(len(bc), dtype=bool)
        for i in range(4):
            yy, rr, _, ok = _facet_power_centres(x, w, bc[:, _FACET_OUT[i]])
            fr.append(np.where(ok, rr, -np.inf))
            d = _rows(x, bc[:, i]) - yy
            pw = (d * d).sum(1) - w[bc[:, i]]
            ref = (d * d).sum(1) + np.abs(rr) + w[bc[:, i]]
            cocirc &= ~ok | (np.abs(pw - rr) <= 1e-8 * ref)
        best = np.max(fr, axis=0)
        rho2[bad] = np.where(cocirc & np.isfinite(best), best, np.inf)
    return z, rho2


def _facet_power_centres(x, w, tri):
    """Power centre y (in the facet plane), squared orthoradius, unit normal, flat mask.

    tri : (k,3) vertex indices; the normal follows the right-hand rule of the given order.
    """
    pa = _rows(x, tri[:, 0])
    d1 = _rows(x, tri[:, 1]) - pa
    d2 = _rows(x, tri[:, 2]) - pa
    wa = w[tri[:, 0]]
    b1 = (d1 * d1).sum(1) - w[tri[:, 1]] + wa
    b2 = (d2 * d2).sum(1) - w[tri[:, 2]] + wa
    m = np.cross(d1, d2)
    m2 = (m * m).sum(1)
    ok = m2 > _FLAT_TOL * (d1 * d1).sum(1) * (d2 * d2).sum(1)
    safe = np.where(ok, m2, 1.0)
    u = (b1[:, None] * np.cross(d2, m) + b2[:, None] * np.cross(m, d1)) / (2.0 * safe[:, None])
    y = pa + u
    rho2 = (u * u).sum(1) - wa
    n = m / np.sqrt(safe)[:, None]
    return y, rho2, n, ok


# facet opposite vertex i of a positively oriented tetrahedron, ordered so that its
# right-hand normal points away from vertex i (out of the tetrahedron)
_FACET_OUT = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])


# ----------------------------------------------------------------------------------------
# main entry


def alpha_caps(centers, radii, alpha=None, *, cap_offset=None, shell=None, near=None,
               timings=None) -> AlphaCaps:
    """Weighted alpha-shape boundary grains with Laguerre cap area vectors.

    Parameters
    ----------
    centers : (N, 3) array_like
        Grain centres, m.
    radii : (N,) array_like
        Grain radii, m (> 0).  The triangulation weights are r^2.
    alpha : float, optional
        Squared probe radius of the alpha shape, m^2.  None: (4 rbar)^2 (see module doc).
    cap_offset : float, optional
        Outward distance of the surface vertices from the boundary facets' power centres, as
        a multiple of the facet's mean radius.  None: 1/sqrt(2) (see module doc).
    shell : bool, optional
        Triangulate only a surface shell of the aggregate (verified against the full
        triangulation by a certificate).  None: automatically for N > 5000.
    near : (k,) array_like of int, optional
        Indices of grains expected on the boundary, e.g. the boundary of the previous update of
        a moving aggregate.  The shell is then the grains within 2 rbar + r_max of these
        (finer than the occupancy grid, so fewer grains are triangulated), certified as any
        shell; if the certificate fails, the occupancy-grid shell and then the full
        triangulation decide.  Same result as without it.
    timings : dict, optional
        Filled with the wall time in s of each phase (keys in `PHASES`, summed over the shell
        attempts), the CPU time of this process in each (keys ``<phase>_cpu``) and, under
        ``"path"``, the computation that gave the result (``"near"``, ``"grid"`` or ``"full"``),
        and under ``"n_triangulated"`` the number of grains its triangulation held.

    Returns
    -------
    AlphaCaps

    Raises
    ------
    ValueError
        Bad shapes or values, fewer than 4 grains, coplanar grains, or an alpha for which no
        closed boundary with positive volume exists.
    """
    clock = _PhaseClock(timings)
    x_in, r, alpha, kappa = _check_inputs(centers, radii, alpha, cap_offset)
    # work relative to the centroid: smaller coordinates, less cancellation
    origin = _column_reduce(np.add, x_in) / len(x_in)
    x = x_in - origin
    w = r * r
    n = len(r)
    if shell is None:
        shell = n > 5_000
    if shell:
        attempts = []
        if near is not None:
            xb = _rows(x, _check_near(near, n))
            attempts.append(("near", lambda: _shell_near(x, r, xb)))
        attempts.append(("grid", lambda: _shell_candidates(x, r, alpha)))
        everyone = np.arange(n)
        for path, make_shell in attempts:
            cand = make_shell()
            if cand is None:
                clock.lap("shell")
                continue
            # duplicate centres share their shell membership (it depends on the centre only)
            sub = cand[_dedupe(x[cand], r[cand])]
            clock.lap("shell")
            try:
                res = _caps_from_subset(x, r, w, sub, alpha, kappa, want_check=True, clock=clock)
            except (ValueError, RuntimeError):  # a bad shell: the next attempt decides
                res = None
            if res is not None:
                ok = _shell_certified(x, w, everyone, sub, res)
                clock.lap("certificate")
                if ok:
                    clock.done(path, sub.size)
                    return _finish(res, origin, alpha)
    keep = _dedupe(x, r)
    clock.lap("shell")
    res = _caps_from_subset(x, r, w, keep, alpha, kappa, clock=clock)
    clock.done("full", keep.size)
    return _finish(res, origin, alpha)


def refresh_caps(previous: AlphaCaps, centers, radii, alpha=None, *, cap_offset=None,
                 timings=None) -> AlphaCaps:
    """The caps of a previous boundary's facets at new grain positions (no triangulation).

    An approximate update for a slowly moving aggregate: the boundary facets of `previous`
    (its `facets` and `facet_apex`, grain indices) are kept, and the surface vertices, caps,
    area vectors, surface points and volume are computed again from `centers` and `radii` as
    `alpha_caps` computes them from its facets (module doc, steps 3 and 4).  The facets form
    the same closed, oriented surface, so sum A_q = 0 and sum x_q (x) A_q = V I hold exactly
    as in `alpha_caps`; what is approximate is the boundary itself: facets that the weighted
    alpha shape of the new positions would flip, add or drop are not updated.  At the
    positions of `previous` the result is that of `alpha_caps` bit for bit.

    Parameters
    ----------
    previous : AlphaCaps
        A surface of `alpha_caps` (or of this function) on the same grains (same indexing).
    centers : (N, 3) array_like, m;  radii : (N,) array_like, m.
    alpha : float, optional
        Squared probe radius, m^2 (caps the vertex offset, as in `alpha_caps`).  None: the
        default (4 rbar)^2 of these radii.
    cap_offset : float, optional
        As in `alpha_caps`.
    timings : dict, optional
        As in `alpha_caps`; the time is under ``"geometry"``, the path is ``"refresh"`` and
        ``"n_triangulated"`` is 0.

    Raises
    ------
    ValueError
        Bad shapes or values, a `previous` without `facet_apex` (a surface read back from an
        older record), grain indices beyond N, or a surface that encloses no volume.
    """
    clock = _PhaseClock(timings)
    x_in, r, alpha, kappa = _check_inputs(centers, radii, alpha, cap_offset)
    if previous.facet_apex is None:
        raise ValueError("previous: the surface has no facet_apex (read back without it); "
                         "recompute it with alpha_caps")
    tri = np.asarray(previous.facets, dtype=np.int64)
    apex = np.asarray(previous.facet_apex, dtype=np.int64)
    n = len(r)
    if tri.size == 0 or max(tri.max(), apex.max()) >= n or min(tri.min(), apex.min()) < 0:
        raise ValueError(f"previous: its facets name grains outside [0, {n}) (another aggregate?)")
    # the frame of alpha_caps (relative to the centroid of all grains), on the facets' grains
    # only: no full-size temporary, and the same doubles as alpha_caps' rows
    origin = _column_reduce(np.add, x_in) / n
    used = np.unique(np.concatenate([tri.ravel(), apex]))
    clock.lap("shell")
    res = _caps_of_facets(_rows(x_in, used) - origin, r[used], r[used] * r[used],
                          np.searchsorted(used, tri), np.searchsorted(used, apex), alpha, kappa)
    for key in ("ids", "facets", "face_owner", "facet_apex"):
        res[key] = used[res[key]]
    clock.lap("geometry")
    clock.done("refresh", 0)
    return _finish(res, origin, alpha)


#: phases reported by `alpha_caps(..., timings=)`: shell selection (and duplicate removal),
#: CGAL construction (point objects and triangulation), CGAL's text export, its parse and
#: vertex matching, the numpy geometry (orthospheres to caps), the shell certificate
PHASES = ("shell", "cgal_build", "cgal_export", "parse", "geometry", "certificate")


class _PhaseClock:
    """Accumulates wall and CPU time per phase into a caller's dict (no-op when it is None)."""

    def __init__(self, out):
        self.out = out
        if out is not None:
            out.clear()
            out.update({k: 0.0 for k in PHASES})
            out.update({k + "_cpu": 0.0 for k in PHASES})
        self.t = time.perf_counter()
        self.c = time.process_time()

    def lap(self, phase):
        if self.out is not None:
            t, c = time.perf_counter(), time.process_time()
            self.out[phase] += t - self.t
            self.out[phase + "_cpu"] += c - self.c
            self.t, self.c = t, c

    def done(self, path, n_triangulated):
        if self.out is not None:
            self.out["path"] = path
            self.out["n_triangulated"] = int(n_triangulated)


def _caps_from_subset(x, r, w, sub, alpha, kappa, want_check=False, clock=None):
    """Boundary of the grains `sub` (indices into x).  Geometry in the shifted frame."""
    if clock is None:
        clock = _PhaseClock(None)
    if sub.size < 4:
        raise ValueError(
            f"centers: at least 4 distinct non-coplanar grains are needed; got {sub.size} distinct centres"
        )
    if np.any(np.diff(sub) < 0):
        sub = np.sort(sub)
    res = _caps_of_points(_rows(x, sub), r[sub], w[sub], alpha, kappa, want_check, clock)
    # shell indices -> grain indices (sub ascending keeps the ids ascending)
    for key in ("ids", "facets", "face_owner", "facet_apex"):
        res[key] = sub[res[key]]
    return res


def _rows(a, idx):
    """a[idx] for an (N, k) array a and integer indices idx (any shape): np.take along axis 0,
    about 3x faster than fancy indexing of a 2-D array."""
    return np.take(a, idx, axis=0)


def _caps_of_points(x, r, w, alpha, kappa, want_check, clock):
    """Boundary of all the grains given (x (n,3) m, r, w (n,)), in their own indices.

    Run on the shell's own (small, contiguous) arrays, so that the many gathers of the geometry
    stay in cache.
    """
    cells, nbrs = _triangulate(x, w, clock)  # indices into x, -1 infinite
    m = len(cells)
    finite = np.minimum(np.minimum(cells[:, 0], cells[:, 1]), np.minimum(cells[:, 2], cells[:, 3])) >= 0
    exterior, seen, z_all, rho2 = _exterior_cells(x, w, cells, nbrs, finite, alpha)

    # boundary facets: solid cell, exterior neighbour
    touching = np.nonzero(seen & ~exterior)[0]  # solid cells with an exterior neighbour
    ci, face_i = np.nonzero(exterior[nbrs[touching]])
    cell_i = touching[ci]
    if cell_i.size == 0:
        raise ValueError(
            f"alpha = {alpha:.6g} m^2 gives an empty alpha complex (no tetrahedron with squared "
            "orthoradius <= alpha): increase alpha"
        )
    tri = cells[cell_i[:, None], _FACET_OUT[face_i]]  # (nf,3) outward
    opp = cells[cell_i, face_i]  # the solid cell's fourth vertex
    res = _caps_of_facets(x, r, w, tri, opp, alpha, kappa)
    if not want_check:
        clock.lap("geometry")
        return res
    # orthospheres to certify a shell computation: exterior finite cells and boundary solids
    chk = np.zeros(m, dtype=bool)
    chk[exterior & finite] = True
    chk[cell_i] = True
    z_f = z_all[chk]
    r2_f = rho2[chk]
    flat = np.isnan(z_f[:, 0])
    r2_f[flat] = np.inf  # flat slivers: no cheap certificate
    z_f[flat] = 0.0
    res["check_spheres"] = (z_f, r2_f)
    clock.lap("geometry")
    return res



def _caps_of_facets(x, r, w, tri, opp, alpha, kappa):
    """Caps of the boundary facets `tri` (nf,3) (outward) whose solid tetrahedra have the
    fourth vertices `opp` (nf,): surface vertices v_f (module doc, step 3), then the caps.

    x (n,3) m, r, w (n,) m, m^2, indices into them; alpha m^2; kappa the cap offset.
    """
    y, rho2_fac, n, ok = _facet_power_centres(x, w, tri)

    # outward normal for needle facets (float area ~ 0): from the fourth vertex
    if not np.all(ok):
        cen = _rows(x, tri).mean(axis=1)
        dv = cen[~ok] - _rows(x, opp[~ok])
        nn = np.linalg.norm(dv, axis=1, keepdims=True)
        n[~ok] = dv / np.where(nn > 0, nn, 1.0)
        y[~ok] = cen[~ok]
        rho2_fac[~ok] = ((cen[~ok] - _rows(x, tri[~ok, 0])) ** 2).sum(1) - w[tri[~ok, 0]]

    # Obtuse facets have their power centre outside the triangle (far outside for needles),
    # which would fold the caps; there the vertex is taken above the closest point of the
    # triangle instead (continuous; such caps leave the exact Laguerre cell slightly).
    moved = _clamp_to_triangle(x, tri, y)
    y0 = y.copy()

    # position of the solid cell's orthocentre on the dual line y + t n (lower clamp), from
    # equal power to the fourth vertex d: t = (|y-d|^2 - w_d - rho_f^2) / (2 n.(d - y))
    dy = _rows(x, opp) - y0
    hgt = (n * dy).sum(1)  # < 0: d lies inside
    num = (dy * dy).sum(1) - w[opp] - rho2_fac
    scale_len = np.sqrt(np.maximum((dy * dy).sum(1), 0.0))
    well = np.abs(hgt) > _FLAT_TOL * scale_len
    t_in = np.where(well & ok, num / (2.0 * np.where(well, hgt, 1.0)), -np.inf)
    t_top = np.sqrt(np.maximum(alpha - rho2_fac, 0.0))  # alpha sphere centre
    r_f = r[tri].mean(axis=1)
    # stay on the power edge (t >= t_in) unless that would push the vertex more than twice
    # the nominal offset out (flat solid tetrahedra at the surface whose orthocentre lies far
    # outside): there the cap leaves the owner's Laguerre cell slightly rather than spiking
    t_f = np.minimum(np.maximum(kappa * r_f, t_in), 2.0 * kappa * r_f)
    t_f = np.minimum(t_f, np.maximum(t_top, kappa * r_f))
    t_f = np.where(np.isfinite(t_f) & ~moved, t_f, kappa * r_f)
    v_f = y + t_f[:, None] * n

    res = _assemble_caps(x, tri, v_f)
    res["facet_apex"] = opp
    return res

def _exterior_cells(x, w, cells, nbrs, finite, alpha):
    """Exterior of the alpha shape: out-cells connected through out-out facets to the outside.

    x (n,3) m, w (n,) m^2; cells, nbrs (m,4) of the triangulation (-1: infinite vertex);
    finite (m,) mask; alpha m^2.  A cell is out if rho^2 > alpha (infinite cells are out).

    Grown outside-in from the infinite cells, one layer of neighbours at a time: only the cells
    the front reaches (the exterior and the solid cells touching it, a fraction of a shell's
    cells) get an orthosphere, and a shell's inner cavity (out, not connected) is never
    visited.

    Returns
    -------
    exterior : (m,) bool
    seen : (m,) bool, cells whose orthosphere was computed (exterior and the solid cells
        sharing a facet with it) and the infinite cells
    z : (m,3) m, orthocentres (valid where seen and finite; nan for flat slivers)
    rho2 : (m,) m^2, squared orthoradii (valid where seen; inf for infinite cells)
    """
    m = len(cells)
    z = np.empty((m, 3))
    rho2 = np.full(m, np.inf)
    seen = ~finite
    exterior = ~finite
    front = np.nonzero(exterior)[0]
    while front.size:
        nb = nbrs[front].ravel()
        cand = np.unique(nb[~seen[nb]])  # fronts are small against m: no (m,) pass per layer
        seen[cand] = True
        z[cand], rho2[cand] = _cell_orthospheres(x, w, cells[cand])
        front = cand[rho2[cand] > alpha]
        exterior[front] = True
    return exterior, seen, z, rho2


def _clamp_to_triangle(x, tri, y):
    """Move in-plane points y (k,3) outside their triangles to the closest triangle point.

    Modifies y in place; returns the mask of moved points.
    """
    p0, p1, p2 = _rows(x, tri[:, 0]), _rows(x, tri[:, 1]), _rows(x, tri[:, 2])
    m = np.cross(p1 - p0, p2 - p0)
    m2 = (m * m).sum(1)
    # barycentric coordinates from signed sub-areas
    l0 = (np.cross(p2 - p1, y - p1) * m).sum(1)
    l1 = (np.cross(p0 - p2, y - p2) * m).sum(1)
    l2 = (np.cross(p1 - p0, y - p0) * m).sum(1)
    moved = (l0 < 0) | (l1 < 0) | (l2 < 0) | ~(m2 > 0)
    if np.any(moved):
        q = y[moved]
        best = None
        bestd = None
        for a_, b_ in ((p0, p1), (p1, p2), (p2, p0)):
            a_m, b_m = a_[moved], b_[moved]
            e = b_m - a_m
            ee = (e * e).sum(1)
            s = np.clip(((q - a_m) * e).sum(1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
            c = a_m + s[:, None] * e
            d = ((q - c) ** 2).sum(1)
            if best is None:
                best, bestd = c, d
            else:
                take = d < bestd
                best[take] = c[take]
                bestd[take] = d[take]
        y[moved] = best
    return moved


def _assemble_caps(x, tri, v_f):
    """Closed cap surface from outward boundary facets `tri` (nf,3) and their vertices v_f."""
    nf = len(tri)
    # half-edges a->b of every facet; twin = facet holding b->a
    a = tri.ravel()  # tail of half-edge (facet f, corner c): tri[f,c] -> tri[f,(c+1)%3]
    b = tri[:, [1, 2, 0]].ravel()
    hf = np.repeat(np.arange(nf), 3)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    fwd = a < b
    order = np.lexsort((~fwd, hi, lo))  # groups by edge, forward half-edges first
    lo_s, hi_s, fwd_s = lo[order], hi[order], fwd[order]
    start = np.ones(order.size, dtype=bool)
    start[1:] = (lo_s[1:] != lo_s[:-1]) | (hi_s[1:] != hi_s[:-1])
    grp = np.cumsum(start) - 1
    gsize = np.bincount(grp)
    nfwd = np.bincount(grp, weights=fwd_s.astype(float)).astype(np.int64)
    if np.any(2 * nfwd != gsize):
        raise RuntimeError("boundary facets do not form a closed surface (unpaired edge)")
    twin = np.empty(order.size, dtype=np.int64)
    simple = gsize[grp] == 2
    # manifold edges: the two half-edges are adjacent in `order`
    pos = np.nonzero(simple & start)[0]
    twin[order[pos]] = order[pos + 1]
    twin[order[pos + 1]] = order[pos]
    if not np.all(simple):
        _pair_nonmanifold(x, tri, a, b, order, grp, start, gsize, twin)

    # triangle per half-edge h = (a->b in facet f), twin in facet g: (p_a, v_g, v_f)
    g_of = hf[twin]
    ids, inv = np.unique(a, return_inverse=True)
    # p_q: mean of the vertices of the facets incident to q, weighted by the facet's angle
    # at q.  On cospherical input (lattices) coplanar facets that split a polygon share one
    # vertex v_f, and angle weights make p_q independent of how the polygon was split.
    xa = _rows(x, a)
    e_next = _rows(x, b) - xa
    e_prev = _rows(x, tri[:, [2, 0, 1]].ravel()) - xa
    cosang = (e_next * e_prev).sum(1) / np.maximum(
        np.linalg.norm(e_next, axis=1) * np.linalg.norm(e_prev, axis=1), np.finfo(float).tiny
    )
    ang = np.arccos(np.clip(cosang, -1.0, 1.0))
    wsum = np.bincount(inv, weights=ang)
    # needle facets only (all angles ~0 at q): fall back to plain counts
    wt = np.where(wsum[inv] > 0, ang, 1.0)
    wsum = np.bincount(inv, weights=wt)
    vf = _rows(v_f, hf)
    p = np.stack([np.bincount(inv, weights=wt * vf[:, k]) for k in range(3)], axis=1) / wsum[:, None]
    pa = _rows(p, inv)
    vg = _rows(v_f, g_of)
    at = 0.5 * np.cross(vg - pa, vf - pa)
    ct = (pa + vg + vf) / 3.0
    area = np.stack([np.bincount(inv, weights=at[:, k], minlength=ids.size) for k in range(3)], axis=1)
    amag = np.linalg.norm(at, axis=1)
    amag_q = np.bincount(inv, weights=amag, minlength=ids.size)
    xbar = np.stack([np.bincount(inv, weights=amag * ct[:, k], minlength=ids.size) for k in range(3)], axis=1)
    has = amag_q > 0
    xbar[has] /= amag_q[has, None]
    xbar[~has] = p[~has]
    m_t = ct.T @ at  # sum_t c_t (x) A_t, exactly V I for a closed polyhedral surface
    volume = float(np.trace(m_t) / 3.0)
    if not np.isfinite(volume) or volume <= 0:
        raise ValueError("the boundary encloses no positive volume (degenerate or flat aggregate)")
    xhat = xbar
    # one 3x3 G (least-norm shifts G A_q): sum x_q (x) A_q = V I exactly
    e = volume * np.eye(3) - xhat.T @ area
    s = area.T @ area
    gmat = np.linalg.solve(s, e.T).T  # G S = E  (S symmetric)
    cen = xhat + area @ gmat.T
    shift = cen - xbar
    verts = np.concatenate([v_f, p], axis=0)
    faces = np.stack([nf + inv, g_of, hf], axis=1)
    return dict(
        ids=ids,
        area=area,
        centroid=cen,
        volume=volume,
        vertices=verts,
        faces=faces,
        face_owner=a.copy(),
        facets=tri,
        centroid_shift=float(np.sqrt((shift * shift).sum(1)).max()),
    )


def _pair_nonmanifold(x, tri, a, b, order, grp, start, gsize, twin):
    """Pair half-edges around edges shared by more than two boundary facets.

    Around the edge axis u = c_hi - c_lo, a facet holding lo->hi has the exterior on its
    counter-clockwise side; it is paired with the next facet counter-clockwise, which holds
    hi->lo (the exterior wedge between them).
    """
    starts = np.nonzero(start)[0]
    for s0 in starts[gsize[grp[starts]] > 2]:
        hs = order[s0 : s0 + gsize[grp[s0]]]
        lo = min(a[hs[0]], b[hs[0]])
        hi = max(a[hs[0]], b[hs[0]])
        u = x[hi] - x[lo]
        u = u / np.linalg.norm(u)
        ref = None
        ang = []
        for h in hs:
            f = h // 3
            third = [v for v in tri[f] if v != lo and v != hi][0]
            d = x[third] - x[lo]
            d = d - (d @ u) * u
            if ref is None:
                ref = d / np.linalg.norm(d)
                ref2 = np.cross(u, ref)
            ang.append(np.arctan2(d @ ref2, d @ ref) % (2 * np.pi))
        ang = np.array(ang)
        srt = hs[np.argsort(ang, kind="stable")]
        isf = a[srt] < b[srt]
        # rotate so the sequence starts with a forward half-edge, then pair consecutive
        k0 = int(np.nonzero(isf)[0][0])
        srt = np.roll(srt, -k0)
        isf = np.roll(isf, -k0)
        if not np.all(isf[0::2]) or np.any(isf[1::2]):
            raise RuntimeError("boundary facets around a non-manifold edge do not alternate")
        twin[srt[0::2]] = srt[1::2]
        twin[srt[1::2]] = srt[0::2]


def _finish(res, origin, alpha):
    return AlphaCaps(
        ids=res["ids"].astype(np.int64),
        area=res["area"],
        centroid=res["centroid"] + origin,
        volume=res["volume"],
        alpha=float(alpha),
        vertices=res["vertices"] + origin,
        faces=res["faces"].astype(np.int64),
        face_owner=res["face_owner"].astype(np.int64),
        facets=res["facets"].astype(np.int64),
        centroid_shift=res["centroid_shift"],
        facet_apex=res["facet_apex"].astype(np.int64),
    )


# ----------------------------------------------------------------------------------------
# surface shell prefilter for large aggregates


def _shell_candidates(x, r, alpha):
    """Indices (into x) of grains near the outer surface, or None if that saves little.

    A coarse occupancy grid (cell h = 2.5 rbar, so that a dense packing leaves no empty cell
    inside) is flood-filled from outside through empty cells; grains whose cell lies within
    2 h + 2 r_max of that exterior are kept.  The result is checked afterwards
    (`_shell_certified`), so the depth only has to be right in the common case.
    """
    from scipy import ndimage

    rbar = r.mean()
    h = 2.5 * rbar
    lo = _column_reduce(np.minimum, x) - 2 * h
    idx = np.floor((x - lo) / h).astype(np.int64)
    shape = _column_reduce(np.maximum, idx) + 3
    if np.prod(shape.astype(float)) > 5e7:  # very elongated or sparse input: not worth it
        return None
    occ = np.zeros(shape, dtype=bool)
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    lab, _ = ndimage.label(~occ)
    outside = lab == lab[0, 0, 0]
    dist = ndimage.distance_transform_edt(~outside) * h
    depth = 2 * h + 2 * r.max()
    keep = dist.ravel()[_flat_cells(idx, shape)] <= depth
    if keep.sum() > 0.8 * len(r):
        return None
    return np.nonzero(keep)[0]


#: largest fraction of certificate spheres checked exactly after the quick test; beyond it the
#: shell is taken as too thin (the exact test would cost more than the full triangulation)
_EXACT_CHECK_FRACTION = 0.05


def _check_near(near, n):
    idx = np.asarray(near)
    if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"near must be a non-empty 1-D array of grain indices; got shape {idx.shape}, "
                         f"dtype {idx.dtype}")
    if idx.min() < 0 or idx.max() >= n:
        raise ValueError(f"near: grain indices must lie in [0, {n}); got {idx.min()} .. {idx.max()}")
    return idx


def _column_reduce(op, a):
    """op.reduce of an (N, k) array over its rows -> (k,), e.g. op = np.minimum.

    Same result as op.reduce(a, axis=0) (up to the order of a sum), about 10x faster for
    large N: numpy reduces a C-ordered (N, 3) array along axis 0 a few elements at a time,
    so the rows are first reduced in blocks of 128.
    """
    n, k = a.shape
    m = n - n % 128
    if m == 0:
        return op.reduce(a, axis=0)
    part = op.reduce(a[:m].reshape(-1, 128 * k), axis=0).reshape(128, k)
    return op.reduce(np.concatenate([part, a[m:]]), axis=0)


def _flat_cells(ic, shape):
    """Linear (C-order) index (N,) of integer cell coordinates ic (N,3) in a grid of `shape`."""
    return (ic[:, 0] * shape[1] + ic[:, 1]) * shape[2] + ic[:, 2]


def _grid_cells(x, lo, s):
    """Integer cell coordinates (N,3) of points x (m) on a grid of spacing s (m) from lo."""
    q = np.subtract(x, lo)  # one temporary, worked in place: this runs over all N grains
    np.divide(q, s, out=q)
    np.floor(q, out=q)
    return q.astype(np.int64)


def _shell_near(x, r, xb):
    """Indices (into x) of grains within 2 rbar + r_max of the points xb (m), or None.

    xb: (k,3) centres of the grains expected on the boundary.  Depth: the boundary grains'
    solid tetrahedra reach about one grain below the surface, and their orthospheres about as
    far again; 2 rbar + r_max passed the certificate on dense packings with r_max / rbar from
    1.2 to 3 (benchmarks/subc_coupling.py), where the occupancy grid keeps 60 to 90 %.
    Only the grains in grid cells (size = depth) next to a cell holding a point of xb are
    measured, so the cost is one pass over the N centres plus a tree query of the few nearby.
    """
    depth = 2.0 * r.mean() + r.max()
    lo = np.minimum(_column_reduce(np.minimum, x), _column_reduce(np.minimum, xb)) - depth
    ic = _grid_cells(x, lo, depth)
    ib = _grid_cells(xb, lo, depth)
    shape = np.maximum(_column_reduce(np.maximum, ic), _column_reduce(np.maximum, ib)) + 2
    if np.prod(shape.astype(float)) > 5e7:  # very elongated or sparse input: plain tree query
        cand = np.arange(len(x))
    else:
        from scipy import ndimage

        occ = np.zeros(shape, dtype=bool)
        occ[ib[:, 0], ib[:, 1], ib[:, 2]] = True
        # a grain within `depth` of a seed lies in the seed's cell or in one of its 26 neighbours
        occ = ndimage.binary_dilation(occ, structure=np.ones((3, 3, 3), dtype=bool))
        cand = np.nonzero(occ.ravel()[_flat_cells(ic, shape)])[0]
    d, _ = cKDTree(xb).query(_rows(x, cand), k=1, distance_upper_bound=depth)
    keep = cand[np.isfinite(d)]
    if keep.size > 0.8 * len(r):
        return None
    return keep


#: grid cells (of 2.5 rbar) around the shell whose removed grains the certificate checks
#: one by one; removed grains further in are bounded together through their grid cells
_BAND_CELLS = 2


def _shell_certified(x, w, keep, sub, res):
    """True if the shell triangulation's exterior and boundary cells are those of the full one.

    Every exterior cell and every solid cell on a boundary facet must have an orthosphere that
    no removed grain enters (power |z - c_d|^2 - w_d >= rho^2); a simplex with such an empty
    orthosphere is a simplex of the full regular triangulation, so the boundary facets, their
    classification and the exterior's connectivity are unchanged.

    The answer is that of the check of every sphere against every removed grain (in `keep`,
    not in `sub`), reached in three steps on a grid of cell 2.5 rbar, so that no search
    structure over all removed grains is built:

    1. spheres cleared by a lower bound of their distance to any removed grain (through the
       grid cells holding removed grains, `_clear_of_cells`) are done;
    2. the others are checked exactly against the removed grains within `_BAND_CELLS` cells of
       a shell grain's cell (the band), through the nearest grain in power distance
       (`_spheres_empty_of`), and by the same lower bound against the removed grains further
       in;
    3. the few that this bound does not clear are checked exactly against those too.
    """
    z, rho2 = res["check_spheres"]
    removed = np.zeros(len(x), dtype=bool)
    removed[keep] = True
    removed[sub] = False
    if not removed.any():
        return True
    if not np.all(np.isfinite(rho2)):
        return False  # flat slivers: no certificate
    rem = np.nonzero(removed)[0]
    s = 2.5 * np.sqrt(w[sub]).mean()
    lo = _column_reduce(np.minimum, x) - s
    ic = _grid_cells(x, lo, s)
    shape = _column_reduce(np.maximum, ic) + 2
    if np.prod(shape.astype(float)) > 5e7:  # very elongated or sparse input: exact check only
        return _spheres_empty_of(x, w, rem, z, rho2)
    from scipy import ndimage

    flat = _flat_cells(ic, shape)  # (N,) linear cell index: 1-D gathers are fast

    def cleared(grains, zz, rr):
        occ = np.zeros(int(np.prod(shape)), dtype=bool)
        occ[flat[grains]] = True
        return _clear_of_cells(occ.reshape(shape), lo, s, zz, rr + w[grains].max())

    ok = cleared(rem, z, rho2)
    if ok.all():
        return True
    z, rho2 = z[~ok], rho2[~ok]
    occ = np.zeros(int(np.prod(shape)), dtype=bool)
    occ[flat[sub]] = True
    band_cells = ndimage.binary_dilation(occ.reshape(shape), structure=np.ones((3, 3, 3), dtype=bool),
                                         iterations=_BAND_CELLS)
    in_band = band_cells.ravel()[flat[rem]]
    far, band = rem[~in_band], rem[in_band]
    if not _spheres_empty_of(x, w, band, z, rho2):
        return False
    if far.size == 0:
        return True
    ok = cleared(far, z, rho2)
    return ok.all() or _spheres_empty_of(x, w, far, z[~ok], rho2[~ok])


def _clear_of_cells(occ, lo, s, z, reach2):
    """Mask (k,): no point of the cells `occ` lies within sqrt(reach2) of z (k,3) m.

    occ: boolean grid, cells of size s (m) from lo (m); reach2 (k,) m^2.  Two lower bounds of
    the distance from z to the cells: that to their bounding box, then (for the points it does
    not clear) that to the centre of the nearest outer cell (one with an empty neighbour of its
    26) less half a cell diagonal: a segment from z to an occupied cell enters the occupied
    cells through an outer one unless z lies in an occupied cell itself (bound 0 there).
    """
    from scipy import ndimage

    cells = np.argwhere(occ)
    box_lo = lo + _column_reduce(np.minimum, cells) * s
    box_hi = lo + (_column_reduce(np.maximum, cells) + 1) * s
    gap = np.maximum(np.maximum(box_lo - z, z - box_hi), 0.0)
    ok = (gap * gap).sum(1) >= reach2
    if ok.all():
        return ok
    todo = np.nonzero(~ok)[0]
    inner = ndimage.binary_erosion(occ, structure=np.ones((3, 3, 3), dtype=bool), border_value=0)
    outer = np.argwhere(occ & ~inner)
    zt = z[todo]
    d, _ = cKDTree(lo + (outer + 0.5) * s).query(zt, k=1)
    lower = np.maximum(d - 0.5 * np.sqrt(3.0) * s, 0.0)
    iz = _grid_cells(zt, lo, s)
    shape = np.array(occ.shape)
    inside = np.all((iz >= 0) & (iz < shape), axis=1)
    izc = np.clip(iz, 0, shape - 1)
    lower[inside & occ[izc[:, 0], izc[:, 1], izc[:, 2]]] = 0.0
    ok[todo] = lower * lower >= reach2[todo]
    return ok


def _spheres_empty_of(x, w, grains, z, rho2):
    """True if no grain of `grains` has power < rho2 to any orthosphere (z (k,3) m, rho2 m^2).

    The nearest grain in power distance |z - c|^2 - w is the nearest in Euclidean distance
    after lifting c to (c, sqrt(w_max - w)) and z to (z, 0); the two nearest are taken and
    their power evaluated directly.
    """
    if grains.size == 0 or len(z) == 0:
        return True
    wg = w[grains]
    lift = np.sqrt(wg.max() - wg)
    tree = cKDTree(np.column_stack([_rows(x, grains), lift]))
    k = min(2, grains.size)
    _, j = tree.query(np.column_stack([z, np.zeros(len(z))]), k=k)
    j = j.reshape(len(z), k)
    dz = _rows(x, grains[j]) - z[:, None, :]
    power = (dz * dz).sum(2) - wg[j]
    return bool(np.all(power.min(axis=1) >= rho2))


# ----------------------------------------------------------------------------------------
# export


def write_surface_vtk(caps: AlphaCaps, path, timestep: int | None = None) -> None:
    """Write the cap surface as legacy ASCII VTK POLYDATA (ParaView opens it).

    Cell data: `grain_id` (owning grain index) and `area` (triangle area, m^2).
    Coordinates in m.  timestep: the LAMMPS step of the surface, written as field data
    `TIMESTEP` (a file of a dump series, dem.dump_series); None: no field data.
    """
    verts, faces, owner = caps.triangles
    e1 = verts[faces[:, 1]] - verts[faces[:, 0]]
    e2 = verts[faces[:, 2]] - verts[faces[:, 0]]
    tarea = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    with atomic_path(path) as tmp, open(tmp, "w") as fh:  # the one atomic writer (dem.state)
        fh.write("# vtk DataFile Version 3.0\n")
        fh.write("alpha-shape Laguerre cap surface (m)\n")
        fh.write("ASCII\nDATASET POLYDATA\n")
        if timestep is not None:
            fh.write(f"FIELD FieldData 1\nTIMESTEP 1 1 int\n{int(timestep)}\n")
        fh.write(f"POINTS {len(verts)} double\n")
        np.savetxt(fh, verts, fmt="%.17g")
        fh.write(f"POLYGONS {len(faces)} {4 * len(faces)}\n")
        np.savetxt(fh, np.column_stack([np.full(len(faces), 3), faces]), fmt="%d")
        fh.write(f"CELL_DATA {len(faces)}\n")
        fh.write("SCALARS grain_id int 1\nLOOKUP_TABLE default\n")
        np.savetxt(fh, owner, fmt="%d")
        fh.write("SCALARS area double 1\nLOOKUP_TABLE default\n")
        np.savetxt(fh, tarea, fmt="%.17g")
