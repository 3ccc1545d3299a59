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

Rule entry points (workflow/rules/partition.smk): :func:`run_partition_rule` cuts the confined
parent into subdomain states for every k of the study; :func:`run_subdomain_probes_rule`
makes each subdomain of a batch a realization of its own (:func:`probe_subdomain`).  Their
moduli are compared with those of periodic cells of the same grain count
(dem.periodic_probe) in analysis.partition.

How a subdomain becomes a realization: its cut state is held under KUBC and then probed; it
is *not* re-confined under SUBC.  The cut state is already at the parent's sigma_c, so the
KUBC boundary grains (the alpha-shape surface, about two thirds of a 100-grain subdomain)
are held where the parent put them while the interior relaxes to equilibrium, and the KUBC
probes start from there.  SUBC re-confinement did not work below ~100 grains (a 49-grain
free aggregate stayed at an unbalanced-force ratio of 0.013 after 2e5 steps), and k = 3 of a
1000-grain parent gives ~37 grains; one protocol for every k keeps the k's comparable.  The
price: the cut removes the contacts across the faces, so the held contact stress (over the
alpha-shape volume) reads below sigma_c (0.19-1.09 sigma_c, mean 0.65, for 30-grain
subdomains of an 800-grain parent at 1 MPa; 0.36-0.90 sigma_c for ~100 grains); every row
records it as ``held_mean_stress_Pa``.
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
# Rule entry points
# --------------------------------------------------------------------------------------

def run_partition_rule(parent_state, study: dict, material_path, periodic_scene: dict, ks, outputs, tables,
                       log_path) -> dict:
    """Cut a confined periodic state (dem.confine.run_confinement_rule's HDF5) into k^3
    subdomain states for every k of ``ks``.

    outputs: for each k in turn, k^3 HDF5 paths in C order of the subdomain index (i, j, k);
    tables: one CSV per k with one row per subdomain (index, grains, origin and cell size in m).
    Every subdomain state holds the parent's per-grain arrays, ``parent_index``, the per-grain
    ``density`` the parent ran with (kg/m^3: mass scaling of periodic_scene's
    numerics.mass_scaling_quantile, recomputed from the parent's radii by
    dem.engine.mass_scaling) and the type tables; its attributes the parent's time step
    (``time_step_s``), confinement (``sigma_c_Pa``) and ``k``.  Returns {k: subdomains}.
    """
    import json

    from dem.engine import mass_scaling
    from dem.material import Material
    from dem.provenance import logging_to, provenance
    from dem.tables import write_table
    from dem.state import read_state, write_state

    ks, outputs, tables = [int(k) for k in ks], list(outputs), list(tables)
    if len(outputs) != sum(k ** 3 for k in ks) or len(tables) != len(ks):
        raise ValueError(f"run_partition_rule: {len(outputs)} state and {len(tables)} table paths for k = {ks} "
                         f"({sum(k ** 3 for k in ks)} subdomains)")
    out = {}
    with logging_to(log_path):
        state, attrs = read_state(parent_state)
        summary = json.loads(attrs["summary"])
        material = Material.from_yaml(material_path)
        state = dict(state)
        state["density"], _ = mass_scaling(state["radius"], material.density,
                                           periodic_scene["numerics"]["mass_scaling_quantile"])
        start = 0
        for k, table in zip(ks, tables):
            subs = partition_state(state, k)
            rows = []
            for sub, path in zip(subs, outputs[start:start + k ** 3]):
                arrays, meta = subdomain_state(sub, provenance(study, periodic_scene, parent=str(parent_state),
                                                              parent_realization=int(attrs.get("realization", -1)),
                                                              parent_n_grains=len(state["radius"]), k=k,
                                                              sigma_c_Pa=float(summary["sigma_c_Pa"]),
                                                              time_step_s=float(summary["time_step_s"])))
                write_state(path, arrays, meta)
                size = sub.cell[:, 1] - sub.cell[:, 0]
                rows.append({"subdomain": int(np.ravel_multi_index(sub.index, (k, k, k))), "i": sub.index[0],
                             "j": sub.index[1], "k": sub.index[2], "n_grains": sub.n_grains,
                             **{f"origin_{a}_m": float(sub.origin[n]) for n, a in enumerate("xyz")},
                             **{f"size_{a}_m": float(size[n]) for n, a in enumerate("xyz")}})
            write_table(table, rows)
            start += k ** 3
            counts = [s.n_grains for s in subs]
            print(f"partitioned {len(state['radius'])} grains into {k}^3 subdomains: {min(counts)}-{max(counts)} grains")
            out[k] = subs
    return out


MIN_SUBDOMAIN_GRAINS = 20  # below this an alpha-shape surface is mostly corners: no SVE


def subdomain_batches(n_subdomains: int, per_job: int | None) -> list[list[int]]:
    """Flat subdomain indices of each probe job: consecutive runs of ``per_job`` (None: one
    job for all), so that the job count ceil(n / per_job) is known when the DAG is built."""
    if n_subdomains < 1:
        raise ValueError(f"subdomain_batches: n_subdomains must be >= 1, got {n_subdomains}")
    per_job = n_subdomains if per_job is None else int(per_job)
    if per_job < 1:
        raise ValueError(f"partition.subdomains_per_job must be >= 1, got {per_job}")
    return [list(range(a, min(a + per_job, n_subdomains))) for a in range(0, n_subdomains, per_job)]


def probe_subdomain(subdomain_state_path, material, probe_scene: dict, log_path=None, base: dict | None = None,
                    progress=print) -> list[dict]:
    """One subdomain as a realization: its cut state held under KUBC, then the KUBC probes.

    The cut state is the parent's, at the parent's sigma_c: the grains at their parent
    positions (no contact history: a data file carries none, and the cut removed the contacts
    across the faces).  The KUBC boundary grains (those on the alpha-shape surface) are held
    where the parent put them while the interior, which lost nothing but the tangential
    springs, relaxes until the probe scene's equilibrium tolerance holds; the probe set of
    ``probe_scene`` (dem.probes.run_probes) then starts from that held state.  No SUBC
    re-confinement: the state is confined already, and SUBC of free aggregates below ~100
    grains did not reach the probes' tolerance (0.013 after 2e5 steps on 49 grains), while
    the held cut converges for any size this stage makes.

    material: dem.material.Material; log_path: LAMMPS log prefix or None.  The probes' ramp
    rate and restart check use the held mean stress p_held (Pa, within a few per cent of
    sigma_c); rows (dem.probes format) carry ``sigma_c_Pa`` (the parent's), ``held_mean_stress_Pa``,
    ``hold_steps``, ``hold_s``, ``hold_unbalanced_ratio`` and ``base``.
    """
    import tempfile
    import time

    from dem.engine import AtomTypes
    from dem.micro_run import MicroRun
    from dem.probes import run_probes
    from dem.state import read_state

    if probe_scene.get("boundary") != "kubc":
        raise ValueError(f"scene '{probe_scene.get('name')}' field 'boundary': subdomain probes are KUBC strain "
                         f"probes, compared with the periodic cells' strain probes; got '{probe_scene.get('boundary')}'")
    arrays, attrs = read_state(subdomain_state_path)
    index = [int(v) for v in np.atleast_1d(_json_attr(attrs["subdomain_index"]))]
    n = len(arrays["radius"])
    if n < MIN_SUBDOMAIN_GRAINS:
        raise ValueError(f"{subdomain_state_path}: subdomain {index} holds {n} grains, fewer than "
                         f"{MIN_SUBDOMAIN_GRAINS}; lower partition.k or raise partition.n_grains in the study")
    types = AtomTypes.from_state(arrays, material.poisson_ratio, material.restitution)
    sigma_c = float(attrs["sigma_c_Pa"])
    sub = Subdomain(tuple(index), np.asarray(arrays["box"], dtype=float),
                    np.asarray(_json_attr(attrs["subdomain_origin_m"])), np.asarray(arrays["parent_index"]),
                    {name: arrays[name] for name in ("position", "radius", "type")})
    with tempfile.TemporaryDirectory(prefix="subdomain_") as tmp:
        data = f"{tmp}/subdomain.data"
        bounds = write_subdomain_data_file(sub, data, arrays["density"], types.n_types)
        t0 = time.time()
        with MicroRun.from_data_file(data, bounds, types, probe_scene, material.density, sigma_c,
                                     float(attrs["time_step_s"]), progress=progress,
                                     log_path=f"{log_path}.hold" if log_path else None) as held:
            final = _hold_until_stationary(held, f"hold cut subdomain {index} under KUBC")
            settled = f"{tmp}/held.restart"
            held.write_restart(settled)
        p_held = float(final["mean_stress_Pa"])
        base = dict(base or {})
        base.update(held_mean_stress_Pa=p_held, hold_steps=int(final["step"]), hold_s=time.time() - t0,
                    hold_unbalanced_ratio=float(final["unbalanced_force_ratio"]))
        rows, _ = run_probes(settled, probe_scene, p_held, material.density, log_path=log_path, progress=progress,
                             types=types, base=base, settle=False)
    for row in rows:
        row["sigma_c_Pa"] = sigma_c  # the parent's confinement; the held stress has its own column
    return rows


def _hold_until_stationary(run, label: str) -> dict:
    """Hold a run (its boundary fixed) until the unbalanced-force tolerance holds *and* the mean
    stress p changes by at most the scene's equilibrium.hold_drift_tolerance (times p) over one
    further probe_hold_steps window; returns the last history row.  The force tolerance alone is not enough for a cut state: a 102-grain
    subdomain met it after 1000 steps while p still fell from 0.44 to 0.43 MPa over the next
    3000 steps, a drift as large as a probe's increment (K probe_strain, ~4 % of p), which gave
    a negative secant K.  1e-3 p is ~2 % of that increment and above the 1e-3-level wander of
    rattlers in a settled subdomain."""
    window = int(run.scene["numerics"]["probe_hold_steps"])
    drift = float(run.scene["equilibrium"]["hold_drift_tolerance"])
    max_steps = int(run.scene["equilibrium"]["max_steps"])
    row = run.equilibrate(label=label)
    while True:
        p0 = row["mean_stress_Pa"]
        run.advance(window)
        row = run.equilibrate(label=label)
        if abs(row["mean_stress_Pa"] - p0) <= drift * abs(p0):
            return row
        if run.step >= max_steps:
            raise RuntimeError(f"{label}: mean stress still drifting after {run.step} steps "
                               f"({p0:.4g} -> {row['mean_stress_Pa']:.4g} Pa over {window} steps); raise "
                               f"equilibrium.max_steps in scene '{run.scene['name']}'")


def run_subdomain_probes_rule(subdomain_state_paths, study: dict, material_path, probe_scene: dict, output,
                              log_path) -> list[dict]:
    """Rule entry point: the subdomains of one partition (one k of one parent) probed in one
    job, one after the other (:func:`probe_subdomain`), with a progress line per subdomain in
    the log; the process start-up (~2.3 s) is paid once, not per subdomain.

    output: CSV of the probe rows with columns ``study``, ``k``, ``sve`` 'partition',
    ``subdomain`` and ``realization`` (both the flat subdomain index).  LAMMPS logs go to
    ``<log>.s<flat>.*``.
    """
    import time

    from dem.material import Material
    from dem.provenance import logging_to
    from dem.tables import write_table
    from dem.state import read_state

    paths = list(subdomain_state_paths)
    if not paths:
        raise ValueError("run_subdomain_probes_rule: no subdomain state given")
    with logging_to(log_path):
        material = Material.from_yaml(material_path)
        rows, t0 = [], time.time()
        for count, path in enumerate(paths, start=1):
            _, attrs = read_state(path)
            k = int(attrs["k"])
            index = [int(v) for v in np.atleast_1d(_json_attr(attrs["subdomain_index"]))]
            flat = int(np.ravel_multi_index(index, (k, k, k)))
            t1 = time.time()
            sub_rows = probe_subdomain(path, material, probe_scene, f"{log_path}.s{flat}",
                                       {"study": study["study"], "k": k, "realization": flat, "sve": "partition",
                                        "subdomain": flat})
            rows += sub_rows
            secant = next(r for r in sub_rows if r["modulus_kind"] == "secant")
            print(f"[{count}/{len(paths)}] k = {k} subdomain {flat} {index}: {secant['n_grains']} grains, "
                  f"held at {secant['held_mean_stress_Pa'] / 1e6:.3f} MPa (sigma_c {secant['sigma_c_Pa'] / 1e6:g}) "
                  f"after {secant['hold_steps']} steps; secant K = {secant['K_Pa'] / 1e6:.1f} MPa "
                  f"G = {secant['G_Pa'] / 1e6:.1f} MPa; {time.time() - t1:.1f} s (total {time.time() - t0:.1f} s)",
                  flush=True)
        write_table(output, rows)
    return rows


def _json_attr(value):
    """An HDF5 attribute written by dem.state.write_state (lists are stored as JSON text)."""
    import json
    return json.loads(value) if isinstance(value, str) else value
