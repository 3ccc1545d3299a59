"""Iterative domain partitioning of one large periodic realization (dissertation ch. 3):
the confined periodic cell is cut into k^3 subdomains, each of which becomes a realization of
its own (to be confined with micro-boundaries and probed like any other realization).

Assignment rule: every grain is wrapped into the primary periodic image of the box (its
centre moved by whole box lengths into [lo, hi) per axis), then assigned by its centre to the
one subdomain whose half-open cell [lo_a, hi_a) contains it.  The subdomain cells tile the box
exactly (their faces are the same floating-point numbers on both sides), so every grain lands
in exactly one subdomain and their union is the realization's grain set.

Grains are not cut: a grain whose centre is in a subdomain keeps its full radius, so a
subdomain's grains may reach past its cell by up to one radius.  Positions are shifted so that
each subdomain's cell starts at the origin.

Also :func:`compare_modulus_distributions`, the partition-versus-periodic table (Wasserstein
distance and two-sample Kolmogorov-Smirnov test per modulus).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd


@dataclass
class Subdomain:
    """One subdomain of a partitioned realization.

    index: (3,) integer cell index (i, j, k), each in [0, k); cell: (3,2) lo/hi of the cell in
    the shifted frame (lo = 0), m; origin: (3,) position of the cell's lower corner in the
    wrapped parent frame, m; grain_index: (M,) indices of its grains in the parent arrays;
    arrays: the parent's per-grain arrays restricted to the grains, with ``position`` shifted
    by -origin (m) and ``box`` the cell (3,2).
    """

    index: tuple
    cell: np.ndarray
    origin: np.ndarray
    grain_index: np.ndarray
    arrays: dict = field(default_factory=dict)

    @property
    def n_grains(self) -> int:
        return len(self.grain_index)

    def bounding_box(self) -> np.ndarray:
        """(3,2) lo/hi (m) that contains every grain of the subdomain entirely (cell grown by
        the grains that reach past it), the box a micro-boundary confinement starts from."""
        pos, rad = self.arrays["position"], self.arrays["radius"]
        if len(rad) == 0:
            return self.cell.copy()
        lo = np.minimum(self.cell[:, 0], (pos - rad[:, None]).min(axis=0))
        hi = np.maximum(self.cell[:, 1], (pos + rad[:, None]).max(axis=0))
        return np.column_stack([lo, hi])


def wrap_positions(positions: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Positions (N,3) m moved by whole periodic box lengths into [lo, hi) per axis.

    box: (3,2) lo/hi, m.  Works for grains any number of images away (unwrapped coordinates).
    """
    positions = np.asarray(positions, dtype=float)
    box = np.asarray(box, dtype=float)
    length = box[:, 1] - box[:, 0]
    wrapped = box[:, 0] + np.mod(positions - box[:, 0], length)
    # np.mod can return exactly `length` for tiny negative offsets (rounding): fold those onto lo
    wrapped = np.where(wrapped >= box[:, 1], box[:, 0], wrapped)
    return wrapped


def subdomain_faces(box: np.ndarray, k: int) -> np.ndarray:
    """Face coordinates of the k^3 tiling, (3, k+1) m; the first and last are the box faces."""
    box = np.asarray(box, dtype=float)
    faces = np.array([np.linspace(box[a, 0], box[a, 1], k + 1) for a in range(3)])
    faces[:, 0], faces[:, -1] = box[:, 0], box[:, 1]  # exact box faces despite linspace rounding
    return faces


def assign_cells(positions: np.ndarray, box: np.ndarray, k: int) -> np.ndarray:
    """Cell index (N,3) in [0, k) of every grain centre (wrapped into the box first)."""
    return _cells_of_wrapped(wrap_positions(positions, box), box, k)


def _cells_of_wrapped(wrapped: np.ndarray, box: np.ndarray, k: int) -> np.ndarray:
    faces = subdomain_faces(box, k)
    # searchsorted on the interior faces: a centre exactly on a face goes to the upper cell
    # (half-open cells [lo, hi)), matching the wrap to [lo, hi) at the box faces
    return np.column_stack([np.searchsorted(faces[a, 1:-1], wrapped[:, a], side="right")
                            for a in range(3)])


def partition(positions, radii, box, k: int, properties: dict | None = None) -> list[Subdomain]:
    """Cut a periodic realization into k^3 subdomains.

    positions: (N,3) grain centres, m (wrapped or unwrapped); radii: (N,) m; box: (3,2) lo/hi of
    the periodic cell, m; k: subdomains per axis (>= 1); properties: further per-grain arrays
    (first axis N: ids, types, moduli, strength draws, ...) carried into every subdomain.
    Returns the subdomains in C order of (i, j, k); empty subdomains are kept (their
    ``n_grains`` is 0) so that the list always has k^3 entries.
    """
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise ValueError(f"k (subdomains per axis) must be a positive integer, got {k!r}")
    positions = np.asarray(positions, dtype=float)
    radii = np.asarray(radii, dtype=float)
    box = np.asarray(box, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {positions.shape}")
    if radii.shape != (len(positions),):
        raise ValueError(f"radii must have shape ({len(positions)},), got {radii.shape}")
    if box.shape != (3, 2) or not np.all(box[:, 1] > box[:, 0]):
        raise ValueError(f"box must be (3,2) lo/hi with hi > lo, got {box.tolist()}")
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(radii)) and np.all(radii > 0)):
        raise ValueError("positions must be finite and radii finite and positive")
    properties = dict(properties or {})
    for name, values in properties.items():
        if len(values) != len(radii):
            raise ValueError(f"properties['{name}'] has {len(values)} entries, expected one per grain ({len(radii)})")
    wrapped = wrap_positions(positions, box)
    cells = _cells_of_wrapped(wrapped, box, k)
    faces = subdomain_faces(box, k)
    flat = np.ravel_multi_index(cells.T, (k, k, k))
    out = []
    for c in range(k ** 3):
        idx = np.unravel_index(c, (k, k, k))
        members = np.flatnonzero(flat == c)
        lo = np.array([faces[a, idx[a]] for a in range(3)])
        hi = np.array([faces[a, idx[a] + 1] for a in range(3)])
        arrays = {name: np.asarray(values)[members] for name, values in properties.items()}
        arrays["position"] = wrapped[members] - lo
        arrays["radius"] = radii[members]
        cell = np.column_stack([np.zeros(3), hi - lo])
        arrays["box"] = cell
        out.append(Subdomain(tuple(int(i) for i in idx), cell, lo, members, arrays))
    return out


def subdomain_state(sub: Subdomain, attrs: dict | None = None) -> tuple[dict, dict]:
    """(arrays, attributes) of a subdomain ready for ``dem.state.write_state``: the carried
    arrays plus ``parent_index`` (indices in the parent) and the cell; attributes record the
    subdomain index and origin (m)."""
    arrays = dict(sub.arrays)
    arrays["parent_index"] = sub.grain_index
    meta = dict(attrs or {})
    meta.update({"subdomain_index": list(sub.index), "subdomain_origin_m": sub.origin.tolist(),
                 "n_grains": sub.n_grains})
    return arrays, meta


def partition_state(state: dict, k: int, per_grain=None) -> list[Subdomain]:
    """Partition a confined periodic state (``dem.confine`` arrays or their HDF5): ``position``
    (N,3) m, ``radius`` (N,) m and ``box`` (3,2) m are required; ``per_grain``: the names of the
    other per-grain arrays to carry (default: every array whose first axis has N entries,
    except ``box``).  Arrays that are not per grain (``type_youngs_modulus``, ...) are copied
    into every subdomain unchanged.  The ``image`` flags are dropped: the subdomain positions
    are wrapped and shifted, so the parent's images no longer apply."""
    for key in ("position", "radius", "box"):
        if key not in state:
            raise ValueError(f"state must hold '{key}'")
    n = len(state["radius"])
    if per_grain is None:
        per_grain = [name for name, v in state.items()
                     if name not in ("position", "radius", "box", "image") and np.ndim(v) >= 1 and len(v) == n]
    shared = {name: v for name, v in state.items()
              if name not in per_grain and name not in ("position", "radius", "box", "image")}
    subs = partition(state["position"], state["radius"], state["box"], k,
                     {name: state[name] for name in per_grain})
    for sub in subs:
        for name, v in shared.items():
            sub.arrays[name] = np.array(v, copy=True)
    return subs


def write_subdomain_data_file(sub: Subdomain, path, density, n_types: int) -> np.ndarray:
    """LAMMPS data file of a subdomain (``dem.engine.write_data_file``) whose box is the
    subdomain's :meth:`Subdomain.bounding_box`, for a micro-boundary run
    (``dem.micro_run.MicroRun.from_data_file``).  Needs the per-grain ``type`` array;
    density: scalar or (M,) kg/m^3 (e.g. the parent's per-grain density with mass scaling).
    Returns the box written ((3,2) m)."""
    from dem.engine import write_data_file

    if "type" not in sub.arrays:
        raise ValueError("the subdomain carries no per-grain 'type' array (partition with properties={'type': ...})")
    if sub.n_grains == 0:
        raise ValueError(f"subdomain {sub.index} holds no grain")
    bounds = sub.bounding_box()
    write_data_file(path, sub.arrays["position"], sub.arrays["radius"], np.asarray(sub.arrays["type"], dtype=int),
                    density, bounds, int(n_types))
    return bounds


# --------------------------------------------------------------------------------------
# Partition versus periodic cells
# --------------------------------------------------------------------------------------

def compare_modulus_distributions(partition_moduli: pd.DataFrame, periodic_moduli: pd.DataFrame,
                                  columns=None) -> pd.DataFrame:
    """Compare modulus distributions of partition realizations with periodic cells.

    Each DataFrame has one row per realization and one column per modulus (Pa), e.g.
    ``bulk_modulus_Pa``, ``shear_modulus_Pa``.  columns: the moduli to compare (default: the
    numeric columns both frames share, except ``realization``/``n_grains``).
    Returns one row per modulus: ``modulus``, ``n_partition``, ``n_periodic``, the two means
    and standard deviations (Pa), ``wasserstein_Pa`` (first Wasserstein distance of the two
    empirical distributions, Pa), ``wasserstein_relative`` (divided by the pooled mean),
    ``ks_statistic`` and ``ks_pvalue`` (two-sample Kolmogorov-Smirnov test).
    """
    from scipy.stats import ks_2samp, wasserstein_distance

    if columns is None:
        skip = {"realization", "n_grains", "seed"}
        columns = [c for c in partition_moduli.columns
                   if c in periodic_moduli.columns and c not in skip
                   and pd.api.types.is_numeric_dtype(partition_moduli[c])
                   and pd.api.types.is_numeric_dtype(periodic_moduli[c])]
    columns = list(columns)
    if not columns:
        raise ValueError("compare_modulus_distributions: no modulus column shared by both tables")
    rows = []
    for name in columns:
        for label, frame in (("partition_moduli", partition_moduli), ("periodic_moduli", periodic_moduli)):
            if name not in frame:
                raise ValueError(f"{label} has no column '{name}'")
        a = partition_moduli[name].to_numpy(float)
        b = periodic_moduli[name].to_numpy(float)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError(f"column '{name}' holds non-finite moduli")
        if len(a) < 2 or len(b) < 2:
            raise ValueError(f"column '{name}': each table needs at least two realizations "
                             f"(got {len(a)} and {len(b)})")
        w = float(wasserstein_distance(a, b))
        ks = ks_2samp(a, b)
        pooled = float(np.mean(np.concatenate([a, b])))
        rows.append({"modulus": name, "n_partition": len(a), "n_periodic": len(b),
                     "mean_partition_Pa": float(a.mean()), "mean_periodic_Pa": float(b.mean()),
                     "std_partition_Pa": float(a.std(ddof=1)), "std_periodic_Pa": float(b.std(ddof=1)),
                     "wasserstein_Pa": w,
                     "wasserstein_relative": w / abs(pooled) if pooled != 0 else float("inf"),
                     "ks_statistic": float(ks.statistic), "ks_pvalue": float(ks.pvalue)})
    return pd.DataFrame(rows)
