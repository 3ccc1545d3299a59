"""Three-dimensional Apollonian sphere packings: the fragments of a crushed grain.

A broken grain of radius R is replaced by the Apollonian packing of its sphere
(dissertation ch. 3, "Weibull Survival Probabilities", Fig. 3.2): four equal,
mutually tangent spheres of radius R / (1 + sqrt(3/2)) inside the parent, then every
interstice is filled recursively with the sphere tangent to its four bounding
spheres, down to a smallest radius.

Geometry (Soddy–Gossett, the 3D Descartes theorem). Five mutually tangent spheres
with signed curvatures k_i = 1/r_i (the enclosing parent negative) satisfy
(sum k_i)^2 = 3 sum k_i^2. For four mutually tangent spheres the two spheres tangent
to all four have curvatures k, k' with k + k' = k_1 + k_2 + k_3 + k_4, and the same
linear relation holds for the curvature-weighted centres k x (this is the vector form
of the theorem). So, knowing one of the two (the "opposite" sphere o), the other is

    k_new = k_1 + k_2 + k_3 + k_4 - k_o,      k_new x_new = sum k_i x_i - k_o x_o.

Why the bookkeeping is by gaps and not by the reflection tree. In 2D each new circle
of the Apollonian group appears once along the reduced words. In 3D it does not:
the spheres tangent to three mutually tangent spheres form a closed chain of six
(Soddy's hexlet), so walking the chain both ways round reaches the sixth sphere
twice. A plain reflection orbit therefore creates copies of spheres which, with
rounding, are not bit-identical and appear as overlapping fragments. Here a gap is
an (unordered) quadruple of mutually tangent spheres; each quadruple is filled once
(a set of seen quadruples), and every new sphere is looked up in a spatial hash
before it is given an id, so a sphere reached along two paths is the same fragment.

All functions are pure numpy. Lengths are in metres (any consistent unit works:
everything scales with the parent radius).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from dem.crushing import positive_finite

__all__ = [
    "first_generation_radius",
    "apollonian_packing",
    "overlap_report",
    "FRACTURE_AXIS",
    "rotate_packing",
    "FragmentBudget",
    "comminution_limit",
]

# Fracture ("blowout") axis of the packing in its own frame. The four first-generation
# spheres sit at the vertices of a regular tetrahedron placed so that z is the axis
# through the parent centre and the midpoints of two opposite edges (the tetrahedron's
# two-fold / rotoreflection axis): spheres 0, 1 form the upper edge (along x), spheres
# 2, 3 the lower edge (along y). Compressing along z drives the upper pair down
# between the lower pair, so the pairs are wedged apart sideways (upper pair along x,
# lower pair along y), which is the blowout of the Brazilian test in Fig. 3.3: the
# load is diametral (through the grain centre) and the fragments split off the load
# axis. The dissertation does not state which axis it used; this choice is the only
# diametral axis of the tetrahedron whose two poles are equivalent (a symmetry maps
# one pole onto the other) and for which no first-generation sphere lies on the axis.
FRACTURE_AXIS = np.array([0.0, 0.0, 1.0])


def first_generation_radius(radius: float) -> float:
    """Radius of the four equal first-generation spheres, R / (1 + sqrt(3/2)).

    Four mutually tangent spheres of radius r have centres on a regular tetrahedron
    of edge 2r, whose circumradius is r sqrt(3/2); internal tangency with the parent
    gives R = r + r sqrt(3/2).
    """
    radius = positive_finite(radius, "radius")
    return radius / (1.0 + math.sqrt(1.5))


# Duplicate lookup. A sphere of curvature k (unit-parent frame) lives at level
# L = floor(log2 k) in a cubic cell of edge 2^-L >= its radius. Two distinct fragments
# are at least r1 + r2 apart, so a cell holds few of them, while a copy reached along
# another path differs from the stored sphere only by rounding (~1e-15 of the cell).
# A lookup checks the sphere's own cell, and the neighbouring cell or level only when
# the point lies within _HASH_TOL (cell units) of a cell face or level boundary.
_HASH_TOL = 1e-7


def _neighbour_floors(v: float) -> tuple[int, ...]:
    f = math.floor(v)
    frac = v - f
    if frac < _HASH_TOL:
        return (f, f - 1)
    if frac > 1.0 - _HASH_TOL:
        return (f, f + 1)
    return (f,)


def apollonian_packing(radius: float, min_radius: float, *, order: str = "bfs",
                       seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Apollonian packing of a sphere, every fragment with radius >= ``min_radius``.

    Parameters
    ----------
    radius : float
        Parent (grain) radius R, m.
    min_radius : float
        Smallest fragment radius kept, m (> 0). Every gap that has room for a sphere
        of at least this radius is filled, so the fragments above any radius x are the
        same for every ``min_radius <= x`` (the packing is complete down to it).
    order : {"bfs", "dfs", "shuffled"}
        Order in which gaps are filled (breadth first, depth first, random). The set of
        fragments does not depend on it; the argument exists so that this can be checked.
    seed : int, optional
        Seed of the random gap order for ``order="shuffled"``.

    Returns
    -------
    centres : (n, 3) float ndarray
        Fragment centres relative to the parent centre, m, in the packing frame
        (fracture axis ``FRACTURE_AXIS`` = z; see ``rotate_packing``).
    radii : (n,) float ndarray
        Fragment radii, m. Sorted by decreasing radius; the first four rows are the
        first generation. n = 0 when ``min_radius`` exceeds the first-generation radius.

    Cost: about 2e5 fragments per ten seconds on one core (pure Python recursion);
    the count grows as (radius / min_radius)^2.47.
    """
    radius = positive_finite(radius, "radius")
    min_radius = positive_finite(min_radius, "min_radius")
    if order not in ("bfs", "dfs", "shuffled"):
        raise ValueError(f"order must be 'bfs', 'dfs' or 'shuffled', got {order!r}")
    # Work in the unit-parent frame (curvature 1 = parent size) and scale at the end,
    # so that rounding does not depend on the physical size.
    k_max = radius / min_radius  # largest curvature kept, unit frame
    r1 = 1.0 / (1.0 + math.sqrt(1.5))
    # Rounding slack on the cut so that a fragment exactly at min_radius is kept
    # whatever path reached it.
    k_cut = k_max * (1.0 + 1e-12)
    if 1.0 / r1 > k_cut:
        return np.zeros((0, 3)), np.zeros(0)

    # Sphere store: curvature k, curvature-weighted centre b = k x, centre x (unit frame).
    curv: list[float] = []
    bx: list[float] = []
    by: list[float] = []
    bz: list[float] = []
    cx: list[float] = []
    cy: list[float] = []
    cz: list[float] = []
    cells: dict[tuple[int, int, int, int], list[int]] = {}
    floor = math.floor
    log2 = math.log2

    def add(k, b0, b1, b2):
        sid = len(curv)
        x, y, z = b0 / k, b1 / k, b2 / k
        curv.append(k)
        bx.append(b0)
        by.append(b1)
        bz.append(b2)
        cx.append(x)
        cy.append(y)
        cz.append(z)
        if k > 0.0:
            level = floor(log2(k))
            inv = 2.0 ** level
            key = (level, floor(x * inv), floor(y * inv), floor(z * inv))
            bucket = cells.get(key)
            if bucket is None:
                cells[key] = [sid]
            else:
                bucket.append(sid)
        return sid

    def find(k, x, y, z):
        """Id of a stored sphere equal to (k, x, y, z) up to rounding, or -1."""
        tol2 = (0.25 / k) ** 2
        for level in _neighbour_floors(log2(k)):
            inv = 2.0 ** level
            for ix in _neighbour_floors(x * inv):
                for iy in _neighbour_floors(y * inv):
                    for iz in _neighbour_floors(z * inv):
                        for sid in cells.get((level, ix, iy, iz), ()):
                            # Distinct fragments: centres >= r1 + r2 apart; copies agree
                            # to rounding. A quarter radius separates the two cases.
                            if (abs(curv[sid] - k) < 0.25 * k
                                    and (cx[sid] - x) ** 2 + (cy[sid] - y) ** 2
                                    + (cz[sid] - z) ** 2 < tol2):
                                return sid
        return -1

    # Parent: curvature -1 (it encloses the others), centre at the origin.
    add(-1.0, 0.0, 0.0, 0.0)
    a, h = r1, r1 / math.sqrt(2.0)  # tetrahedron with edges along x (top) and y (bottom)
    for x, y, z in ((a, 0.0, h), (-a, 0.0, h), (0.0, a, -h), (0.0, -a, -h)):
        k = 1.0 / r1
        add(k, k * x, k * y, k * z)

    # A gap is a sorted quadruple of mutually tangent sphere ids plus one of its two
    # tangent spheres; each quadruple is entered once.
    seen: set[tuple[int, int, int, int]] = set()
    gaps: deque | list = deque() if order != "shuffled" else []
    rng = np.random.default_rng(seed) if order == "shuffled" else None
    root = (0, 1, 2, 3, 4)
    for o in root:
        key = tuple(s for s in root if s != o)
        seen.add(key)
        gaps.append((key, o))

    while gaps:
        if order == "bfs":
            quad, o = gaps.popleft()
        elif order == "dfs":
            quad, o = gaps.pop()
        else:
            pick = int(rng.integers(len(gaps)))
            gaps[pick], gaps[-1] = gaps[-1], gaps[pick]
            quad, o = gaps.pop()
        p, q, r, s = quad
        k = curv[p] + curv[q] + curv[r] + curv[s] - curv[o]
        if k > k_cut:
            # Below the cut. Nothing above the cut is lost by not entering this gap:
            # every fragment is also the filling of a gap of four larger spheres (breadth
            # first order creates each fragment that way), which the tests check by
            # comparing cuts and traversal orders.
            continue
        b0 = bx[p] + bx[q] + bx[r] + bx[s] - bx[o]
        b1 = by[p] + by[q] + by[r] + by[s] - by[o]
        b2 = bz[p] + bz[q] + bz[r] + bz[s] - bz[o]
        if k < 1.0:
            # Every fragment has curvature >= 1/r1 > 2; the only other sphere is the
            # parent (k = -1), reached when a gap touching it is entered from inside.
            if abs(k + 1.0) > 1e-6 or b0 * b0 + b1 * b1 + b2 * b2 > 1e-12:
                raise RuntimeError(f"inconsistent gap {quad}: curvature {k}")
            new = 0
            fresh = False
        else:
            new = find(k, b0 / k, b1 / k, b2 / k)
            fresh = new < 0
            if fresh:
                new = add(k, b0, b1, b2)
        # The new sphere and any three of the gap's spheres bound a new gap whose other
        # tangent sphere is the fourth one. A fresh sphere has the largest id, so its
        # quadruples are sorted by appending it; they cannot have been seen yet.
        if fresh:
            children = (((q, r, s, new), p), ((p, r, s, new), q),
                        ((p, q, s, new), r), ((p, q, r, new), s))
            for key, opp in children:
                seen.add(key)
                gaps.append((key, opp))
        else:
            for key, opp in (((new, q, r, s), p), ((p, new, r, s), q),
                             ((p, q, new, s), r), ((p, q, r, new), s)):
                key = tuple(sorted(key))
                if key not in seen:
                    seen.add(key)
                    gaps.append((key, opp))

    k_arr = np.asarray(curv[1:])
    centres = np.column_stack([cx[1:], cy[1:], cz[1:]])
    radii_unit = 1.0 / k_arr
    # Decreasing radius; ties (symmetric copies) broken by creation order, which keeps
    # the first generation in rows 0..3 in its construction order.
    perm = np.argsort(-radii_unit, kind="stable")
    return centres[perm] * radius, radii_unit[perm] * radius


def overlap_report(centres: np.ndarray, radii: np.ndarray, parent_radius: float) -> dict:
    """Worst overlap between fragments and worst protrusion out of the parent.

    Parameters
    ----------
    centres : (n, 3) array, m, relative to the parent centre.
    radii : (n,) array, m.
    parent_radius : float, m.

    Returns
    -------
    dict with ``max_pair_overlap`` (max over pairs of r_i + r_j - |c_i - c_j|, as a
    fraction of ``parent_radius``; <= 0 means disjoint, 0 is tangency),
    ``max_protrusion`` (max of |c_i| + r_i - R, same unit), ``worst_pair`` (indices of
    the worst pair, or None) and ``n_pairs_checked``.
    """
    centres = np.asarray(centres, dtype=float)
    radii = np.asarray(radii, dtype=float)
    parent_radius = positive_finite(parent_radius, "parent_radius")
    if centres.ndim != 2 or centres.shape[1] != 3 or radii.shape != (centres.shape[0],):
        raise ValueError("centres must be (n, 3) and radii (n,)")
    from scipy.spatial import cKDTree

    n = radii.size
    protrusion = float(np.max(np.linalg.norm(centres, axis=1) + radii) - parent_radius) \
        if n else -np.inf
    if n < 2:
        return {"max_pair_overlap": -np.inf, "max_protrusion": protrusion / parent_radius,
                "worst_pair": None, "n_pairs_checked": 0}
    tree = cKDTree(centres)
    # An overlapping pair (i, j) with r_j <= r_i has |c_i - c_j| < 2 r_i, so a ball of
    # radius 2 r_i (plus slack) around every centre finds every overlapping pair.
    neigh = tree.query_ball_point(centres, 2.0 * radii * (1 + 1e-9))
    ii = np.repeat(np.arange(n), [len(x) for x in neigh])
    jj = np.fromiter((j for x in neigh for j in x), dtype=np.int64, count=ii.size)
    keep = ii < jj
    ii, jj = ii[keep], jj[keep]
    gap = np.linalg.norm(centres[ii] - centres[jj], axis=1) - radii[ii] - radii[jj]
    worst = int(np.argmin(gap)) if gap.size else None
    return {
        "max_pair_overlap": float(-gap[worst] / parent_radius) if gap.size else -np.inf,
        "max_protrusion": protrusion / parent_radius,
        "worst_pair": (int(ii[worst]), int(jj[worst])) if gap.size else None,
        "n_pairs_checked": int(ii.size),
    }


def _rotation_taking(axis_from: np.ndarray, axis_to: np.ndarray) -> np.ndarray:
    """Proper rotation matrix R with R @ axis_from = axis_to (both unit vectors)."""
    v = np.cross(axis_from, axis_to)
    c = float(np.dot(axis_from, axis_to))
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Antiparallel: half turn about any axis perpendicular to axis_from.
        trial = np.array([1.0, 0.0, 0.0]) if abs(axis_from[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(axis_from, trial)
        u /= np.linalg.norm(u)
        return 2.0 * np.outer(u, u) - np.eye(3)
    u = v / s
    return _axis_angle(u, math.atan2(s, c))


def _axis_angle(u: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix about unit vector u by ``angle`` (rad)."""
    kx = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def rotate_packing(centres: np.ndarray, direction, *, spin: float = 0.0) -> np.ndarray:
    """Rotate a packing so that its fracture axis lies along ``direction``.

    Parameters
    ----------
    centres : (n, 3) array
        Fragment centres in the packing frame (as returned by ``apollonian_packing``),
        relative to the parent centre, m.
    direction : (3,) array-like
        Target direction of the fracture axis, e.g. the grain's major principal stress
        direction. The sign does not matter: a half turn about the tetrahedron's
        two-fold axis (1, 1, 0)/sqrt(2), perpendicular to the fracture axis, maps the
        packing onto itself, so -direction gives the same packing up to ``spin``. Need
        not be normalized; must be non-zero.
    spin : float
        Extra rotation about the target axis, rad (applied after aligning), so that
        successive replacements need not share one azimuth; 0 keeps the canonical one.

    Returns
    -------
    (n, 3) ndarray of rotated centres, m. Radii are unchanged.
    """
    centres = np.asarray(centres, dtype=float)
    if centres.ndim != 2 or centres.shape[1] != 3:
        raise ValueError(f"centres must have shape (n, 3), got {centres.shape}")
    d = np.asarray(direction, dtype=float).reshape(-1)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0.0:
        raise ValueError(f"direction must be a finite non-zero 3-vector, got {direction!r}")
    if not math.isfinite(spin):
        raise ValueError(f"spin must be finite, got {spin!r}")
    d = d / np.linalg.norm(d)
    rot = _axis_angle(d, float(spin)) @ _rotation_taking(FRACTURE_AXIS, d)
    return centres @ rot.T


@dataclass(frozen=True)
class FragmentBudget:
    """Fragments kept after the comminution limit, with the mass books.

    Attributes
    ----------
    keep : (n,) bool ndarray — which input fragments are kept (diameter >= d_min).
    densities : (k,) ndarray — density given to each kept fragment, kg/m^3.
    masses : (k,) ndarray — mass of each kept fragment, kg.
    parent_mass : float — mass of the broken grain, kg.
    unresolved_mass : float — parent mass not carried by any kept fragment, kg (0 under
        ``scale_density``; the fines + interstice mass under ``keep_density``).
    solid_fraction : float — volume of kept fragments / parent volume.
    rule : str — the rule applied.
    Invariant: masses.sum() + unresolved_mass == parent_mass (to rounding).
    """

    keep: np.ndarray
    densities: np.ndarray
    masses: np.ndarray
    parent_mass: float
    unresolved_mass: float
    solid_fraction: float
    rule: str


def comminution_limit(radii: np.ndarray, parent_radius: float, parent_density: float,
                      d_min: float, *, rule: str = "scale_density") -> FragmentBudget:
    """Apply the comminution limit d_min to a packing and balance the mass books.

    Fragments with diameter 2 r < ``d_min`` are not inserted. The parent's mass
    rho 4/3 pi R^3 is then distributed by ``rule``:

    - ``"scale_density"`` (default): the mass of the dropped fines and of the unfilled
      interstices is given to the kept fragments in proportion to their volume, i.e.
      every kept fragment gets density rho / phi, with phi = sum r^3 / R^3 the solid
      fraction of the kept fragments. Total mass is conserved in the simulation;
      ``unresolved_mass`` is 0.
    - ``"keep_density"``: kept fragments keep the parent density; the missing mass is
      returned as ``unresolved_mass`` (an internal porosity 1 - phi, for a
      double-porosity treatment that keeps the fines off the DEM).

    Parameters
    ----------
    radii : (n,) array — fragment radii, m (e.g. from ``apollonian_packing``).
    parent_radius : float — radius of the broken grain, m.
    parent_density : float — its density, kg/m^3.
    d_min : float — comminution limit (smallest fragment diameter simulated), m, >= 0.
    rule : {"scale_density", "keep_density"}.

    Raises
    ------
    ValueError if no fragment reaches d_min (a grain smaller than
    d_min (1 + sqrt(3/2)) is at the comminution limit and should not be broken), or on
    bad arguments.
    """
    radii = np.asarray(radii, dtype=float)
    if radii.ndim != 1 or not np.all(np.isfinite(radii)) or np.any(radii <= 0):
        raise ValueError("radii must be a 1-D array of positive finite values")
    parent_radius = positive_finite(parent_radius, "parent_radius")
    parent_density = positive_finite(parent_density, "parent_density")
    try:
        d_min = float(d_min)
    except (TypeError, ValueError):
        raise ValueError(f"d_min must be a finite number >= 0, got {d_min!r}") from None
    if not math.isfinite(d_min) or d_min < 0:
        raise ValueError(f"d_min must be a finite number >= 0, got {d_min!r}")
    if rule not in ("scale_density", "keep_density"):
        raise ValueError(f"rule must be 'scale_density' or 'keep_density', got {rule!r}")
    if np.any(radii > parent_radius * (1 + 1e-12)):
        raise ValueError("radii must not exceed parent_radius")
    keep = 2.0 * radii >= d_min
    if not np.any(keep):
        raise ValueError(
            f"d_min={d_min!r} m leaves no fragment (largest fragment diameter "
            f"{2 * radii.max() if radii.size else 0.0!r} m): the grain is at the comminution limit")
    kept = radii[keep]
    parent_volume = 4.0 / 3.0 * math.pi * parent_radius ** 3
    parent_mass = parent_density * parent_volume
    volumes = 4.0 / 3.0 * math.pi * kept ** 3
    # Ratio of cubes, not of volumes, so that 4/3 pi cancels exactly.
    solid_fraction = float(np.sum((kept / parent_radius) ** 3))
    if rule == "scale_density":
        density = parent_mass / float(np.sum(volumes))
        densities = np.full(kept.size, density)
        masses = densities * volumes
        unresolved = parent_mass - float(np.sum(masses))  # rounding only
    else:
        densities = np.full(kept.size, parent_density)
        masses = densities * volumes
        unresolved = parent_mass - float(np.sum(masses))
    return FragmentBudget(keep=keep, densities=densities, masses=masses,
                          parent_mass=parent_mass, unresolved_mass=unresolved,
                          solid_fraction=solid_fraction, rule=rule)
