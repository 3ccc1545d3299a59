"""Loose, non-overlapping placement of grains in a cubic box (random sequential addition)."""
from __future__ import annotations

import numpy as np


def cube_edge_for_solid_fraction(radii: np.ndarray, solid_fraction: float) -> float:
    """Edge (m) of the cube in which spheres of ``radii`` (m, (N,)) fill ``solid_fraction``."""
    solid = (4.0 / 3.0) * np.pi * np.sum(radii ** 3)
    return float(np.cbrt(solid / solid_fraction))


def random_sequential_placement(radii: np.ndarray, edge: float, rng: np.random.Generator,
                                periodic: bool, max_tries: int = 2000) -> np.ndarray:
    """Centres (N,3) (m) of non-overlapping spheres in the cube [0, edge)^3.

    Grains are inserted largest first (the hard ones while the box is empty) at uniform random
    positions, each tried until it overlaps nothing; a uniform cell grid of the largest
    diameter makes each test local.  With ``periodic`` the minimum-image distance is used and
    centres fill the whole cell; otherwise spheres stay inside the walls.  Raises RuntimeError
    when a grain cannot be placed in ``max_tries`` (the solid fraction is too high for
    sequential addition; about 0.35 is reachable for sand-like size spreads).
    """
    radii = np.asarray(radii, dtype=float)
    n = len(radii)
    order = np.argsort(-radii, kind="stable")
    r_max = radii.max()
    n_cells = max(1, int(edge // (2.0 * r_max)))
    cell = edge / n_cells
    grid: dict[tuple, list[int]] = {}
    centres = np.zeros((n, 3))
    placed_r = np.zeros(n)
    for count, i in enumerate(order):
        r = radii[i]
        lo, hi = (0.0, edge) if periodic else (r, edge - r)
        if hi <= lo:
            raise RuntimeError(f"grain of radius {r:.3g} m does not fit in a box of edge {edge:.3g} m")
        for _ in range(max_tries):
            x = rng.uniform(lo, hi, 3)
            c = tuple((x // cell).astype(int) % n_cells)
            neighbours = []
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        key = (c[0] + dx, c[1] + dy, c[2] + dz)
                        if periodic:
                            key = tuple(k % n_cells for k in key)
                        neighbours.extend(grid.get(key, ()))
            if neighbours:
                idx = np.fromiter(set(neighbours), dtype=int)
                d = centres[idx] - x
                if periodic:
                    d -= edge * np.round(d / edge)
                if np.any(np.einsum("ij,ij->i", d, d) < (placed_r[idx] + r) ** 2):
                    continue
            centres[i] = x
            placed_r[i] = r
            grid.setdefault(c, []).append(i)
            break
        else:
            raise RuntimeError(
                f"random sequential placement failed after {count} of {n} grains: "
                "lower numerics.initial_solid_fraction")
    return centres
