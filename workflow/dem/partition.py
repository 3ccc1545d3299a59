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

How a subdomain becomes a realization (:func:`probe_subdomain`): the cut removes the
contacts across the faces, so the cut state reads below the parent's sigma_c (0.19-1.09
sigma_c, mean 0.65, for 30-grain subdomains of an 800-grain parent at 1 MPa; 0.36-0.90
sigma_c for ~100 grains).  Compared as it is with periodic cells at sigma_c, the comparison
would mix size with stress; so each subdomain is first held under SUBC traction -sigma_c I
until its contact stress is sigma_c within the SUBC probe scene's stress tolerance, and both
probe sets, KUBC and SUBC, start from that state (dem.probes.run_probes), as the virgin
ensembles' do from their settled SUBC state.  Every row records the cut and the held stress.

Small subdomains under SUBC: the traction f_q = sigma . A_q acts at the grain centres of the
alpha-shape boundary, not at the surface points, so on a few tens of grains it has a net
moment (1.3 mean contact forces times the mean radius on a 43-grain subdomain, whose net
force vanished to 4e-15).  MicroRun removes the rigid rotation before every chunk, but the
angular acceleration that moment gives every grain stays in the unbalanced-force ratio
(0.010 of which 0.0006 was left once the rigid-body part of the grain forces was fitted out),
so such a subdomain can sit at constant volume and stress at sigma_c while its ratio stays
above the SUBC scenes' 1e-2.  Those subdomains are reported (row ``status``), never dropped.
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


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
    from dem.scene import Scene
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
                                           Scene.of(periodic_scene).numerics.mass_scaling_quantile)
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


STATUSES = ("settled", "hold_unsettled", "probe_unsettled")  # a row's ``status`` (probe_subdomain)
WALL_CLOCK_COLUMNS = ("hold_s",)  # wall time (s) of the hold; the probe rows add wall_s and probe_*_s


class HoldUnsettled(RuntimeError):
    """A subdomain's SUBC hold at sigma_c that did not settle within the scene's max_steps;
    ``row`` is the last history row (mean stress, unbalanced-force ratio, step)."""

    def __init__(self, message: str, row: dict):
        super().__init__(message)
        self.row = row


def hold_at_confinement(run, sigma_c: float, label: str) -> dict:
    """Hold a SUBC run (loaded at -sigma_c I) until (i) the unbalanced-force ratio is below the
    scene's equilibrium.unbalanced_force_tolerance, (ii) the contact mean stress p is sigma_c
    within equilibrium.stress_tolerance (relative) and (iii) p changes by at most
    equilibrium.hold_drift_tolerance (times p) over one further numerics.probe_hold_steps
    window; returns the last history row.  sigma_c: Pa.

    (ii) is the point of the hold: a cut subdomain starts below sigma_c (the contacts across
    its faces are gone) and compacts under the applied traction until its contact stress
    carries it.  (iii): the force tolerance alone is not enough for a cut state (a 102-grain
    subdomain met it while p still drifted by 2 % over the next 3000 steps, as large as a
    probe's stress increment, K probe_strain ~ 4 % of p).  Raises :class:`HoldUnsettled` when
    equilibrium.max_steps pass first (health failures, dem.health.HealthError, propagate).
    """
    from dem.health import HealthError

    eq, window = run.scene.equilibrium, int(run.scene.numerics.probe_hold_steps)
    tol_s, drift, max_steps = float(eq.stress_tolerance), float(eq.hold_drift_tolerance), int(eq.max_steps)

    def unsettled(why: str):
        row = run.history[-1] if run.history else {"mean_stress_Pa": float("nan"), "step": run.step,
                                                    "unbalanced_force_ratio": float("nan")}
        return HoldUnsettled(f"{label}: {why} after {run.step} steps (p = {row['mean_stress_Pa']:.4g} Pa, "
                             f"sigma_c {sigma_c:.4g} Pa, unbalanced {row.get('unbalanced_force_ratio', float('nan')):.3g}); "
                             f"raise equilibrium.max_steps in scene '{run.scene.name}'", row)
    try:
        row = run.equilibrate(max_steps=max_steps, label=label)
        while True:
            p0 = row["mean_stress_Pa"]
            run.advance(window)
            row = run.equilibrate(max_steps=max(1, max_steps - run.step), label=label)
            p = row["mean_stress_Pa"]
            if abs(p - p0) <= drift * abs(p0) and abs(p - sigma_c) <= tol_s * sigma_c:
                return row
            if run.step >= max_steps:
                raise unsettled("mean stress not held at sigma_c")
    except HealthError:
        raise
    except HoldUnsettled:
        raise
    except RuntimeError as err:  # Run.equilibrate's "no equilibrium after max_steps"
        raise unsettled(f"no equilibrium ({err})") from err


def probe_subdomain(subdomain_state_path, material, probe_scenes, log_path=None, base: dict | None = None,
                    progress=print) -> list[dict]:
    """One subdomain as a realization: brought to sigma_c under SUBC, then the KUBC and the SUBC
    probes from that state, at equal stress with the periodic cells.

    The cut state is the parent's (grains at their parent positions, no contact history: a
    data file carries none).  The cut removes the contacts across the faces, so the state
    reads below sigma_c (0.2-1.1 sigma_c, mean 0.65, for 30-grain subdomains of an 800-grain
    parent at 1 MPa).  It is therefore held under SUBC traction -sigma_c I
    (:func:`hold_at_confinement`, the SUBC probe scene's tolerances) until its contact stress
    is sigma_c, and that state (a LAMMPS restart) is the start of every probe:
    dem.probes.run_probes with settle=False, first the KUBC scene, whose secant moduli size the
    SUBC stress increments, then the SUBC scene.

    probe_scenes: [kubc scene, subc scene] (either order; one of them alone probes only that
    boundary, the hold then uses the given scene's numerics under SUBC).  material:
    dem.material.Material; log_path: LAMMPS log prefix or None; base: columns of every row.

    Returns one row per boundary x modulus kind (dem.probes format) with ``sigma_c_Pa``,
    ``cut_mean_stress_Pa`` (contact mean stress of the cut state as read, Pa),
    ``held_mean_stress_Pa`` (contact mean stress of the held state, Pa),
    ``held_stress_ratio`` (its ratio to sigma_c), ``hold_steps``, ``hold_s``,
    ``hold_unbalanced_ratio`` and ``status``: 'settled'; 'hold_unsettled' when the hold did not
    settle (every row of the subdomain then has nan moduli) or 'probe_unsettled' when a probe of
    that boundary did not reach equilibrium (nan moduli for that boundary), with the reason in
    ``status_detail``: such rows are reported, and the comparison counts and excludes them
    (analysis.partition).
    """
    import time

    from dem.engine import AtomTypes
    from dem.health import HealthError
    from dem.micro_run import MicroRun, isotropic
    from dem.probes import run_probes
    from dem.scene import Scene
    from dem.state import read_state

    scenes = [Scene.of(sc) for sc in ([probe_scenes] if isinstance(probe_scenes, (dict, Scene)) else probe_scenes)]
    by_boundary = {}
    for sc in scenes:
        if sc.boundary not in ("kubc", "subc") or sc.boundary in by_boundary:
            raise ValueError(f"scene '{sc.name}' field 'boundary': subdomain probes need one 'kubc' "
                             f"and/or one 'subc' scene, got {[s.boundary for s in scenes]}")
        by_boundary[sc.boundary] = sc
    hold_scene = by_boundary.get("subc") or Scene.of(dict(scenes[0].as_dict(), boundary="subc"))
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
    base = {**(base or {}), "sigma_c_Pa": sigma_c}
    with scratch_folder(log_path) as tmp:
        data = f"{tmp}/subdomain.data"
        bounds = write_subdomain_data_file(sub, data, arrays["density"], types.n_types)
        t0 = time.time()
        with MicroRun.from_data_file(data, bounds, types, hold_scene, material.density, sigma_c,
                                     float(attrs["time_step_s"]), stress=isotropic(sigma_c), progress=progress,
                                     log_path=f"{log_path}.hold" if log_path else None,
                                     # the file's radii (written %.17g: the same numbers) on every rank
                                     radii=sub.arrays["radius"]) as held:
            try:
                final, status, detail = hold_at_confinement(held, sigma_c, f"hold subdomain {index} at sigma_c"), \
                    "settled", ""
                settled = f"{tmp}/held.restart"
                virial = held.write_restart(settled)
            except HoldUnsettled as err:
                final, status, detail = err.row, "hold_unsettled", str(err)
            # the first record is the cut state as read, before any step (MicroRun.equilibrate)
            p_cut = float(held.history[0]["mean_stress_Pa"]) if held.history else float("nan")
        p_held = float(final["mean_stress_Pa"])
        base.update(cut_mean_stress_Pa=p_cut, held_mean_stress_Pa=p_held, held_stress_ratio=p_held / sigma_c, hold_steps=int(final["step"]),
                    hold_s=time.time() - t0, hold_unbalanced_ratio=float(final["unbalanced_force_ratio"]))
        if status != "settled":
            progress(detail)
            return [_unsettled_row(base, boundary, kind, n, status, detail)
                    for boundary in by_boundary for kind in ("secant", "tangent")]
        rows, moduli = [], None
        for boundary in ("kubc", "subc"):
            if boundary not in by_boundary:
                continue
            try:
                got, _ = run_probes(settled, by_boundary[boundary], sigma_c, material.density, log_path=log_path,
                                    progress=progress, moduli=moduli, base={**base, "status": "settled",
                                                                            "status_detail": ""},
                                    settle=False, types=types, restart_virial=virial,
                                    written_by="the partition hold (dem.partition.probe_subdomain)")
            except HealthError:
                raise
            except RuntimeError as err:  # a probe's "no equilibrium after max_steps"
                progress(f"subdomain {index} {boundary.upper()} probes: {err}")
                rows += [_unsettled_row(base, boundary, kind, n, "probe_unsettled", str(err))
                         for kind in ("secant", "tangent")]
                continue
            rows += got
            if boundary == "kubc":  # the KUBC secant moduli size the SUBC stress increments (dem.probes)
                secant = next(r for r in got if r["modulus_kind"] == "secant")
                moduli = {key: secant[f"{key}_Pa"] for key in ("E", "G", "K")}
    return rows


def _unsettled_row(base: dict, boundary: str, kind: str, n_grains: int, status: str, detail: str) -> dict:
    nan = float("nan")
    return {**base, "boundary": boundary, "modulus_kind": kind, "n_grains": n_grains, "status": status,
            "status_detail": detail, "E_Pa": nan, "G_Pa": nan, "K_Pa": nan, "nu": nan}


def subdomain_key(subdomain_state_paths, study: dict, material_path, probe_scenes) -> str:
    """Fingerprint of a probe job's inputs (the ledger key, dem.run.Ledger): the SHA-256 of the
    subdomain state files, the material card, the probe scenes and the study keys it reads."""
    import hashlib
    import json
    from pathlib import Path

    from dem.config import config_hash
    from dem.scene import Scene, scene_dict

    h = hashlib.sha256()
    for path in [*subdomain_state_paths, material_path]:
        h.update(Path(path).read_bytes())
    scenes = [scene_dict(sc) for sc in ([probe_scenes] if isinstance(probe_scenes, (dict, Scene)) else probe_scenes)]
    h.update(json.dumps([config_hash(sc) for sc in scenes] + [config_hash(dict(study))]).encode())
    return h.hexdigest()


def run_subdomain_probes_rule(subdomain_state_paths, study: dict, material_path, probe_scenes, output,
                              log_path) -> list[dict]:
    """Rule entry point: the subdomains of one partition (one k of one parent) probed in one
    job, one after the other (:func:`probe_subdomain`), with a progress line per subdomain in
    the log; the process start-up (~2.3 s) is paid once, not per subdomain.

    Resumable: each finished subdomain's rows are committed to a dem.run.Ledger in
    ``<output>.work`` (``Path(output).with_suffix(".work")``), keyed by :func:`subdomain_key`; a
    job killed and run again takes the finished subdomains from the ledger and probes only
    the rest (each subdomain starts from its own state file, so the rows are those of an
    uninterrupted job bit for bit, wall-clock columns aside).  The folder is removed once the
    output is written.

    probe_scenes: [kubc scene, subc scene].  output: CSV of the probe rows with columns
    ``study``, ``k``, ``sve`` 'partition', ``subdomain`` and ``realization`` (both the flat
    subdomain index).  LAMMPS logs go to ``<log>.s<flat>.*``.
    """
    import time
    from pathlib import Path

    from dem.material import Material
    from dem.provenance import logging_to
    from dem.run import Ledger, clear_workdir
    from dem.tables import write_table
    from dem.state import read_state

    paths = list(subdomain_state_paths)
    if not paths:
        raise ValueError("run_subdomain_probes_rule: no subdomain state given")
    workdir = Path(output).with_suffix(".work")
    with logging_to(log_path):
        material = Material.from_yaml(material_path)
        ledger = Ledger(workdir, subdomain_key(paths, study, material_path, probe_scenes))
        rows, t0 = [], time.time()
        for count, path in enumerate(paths, start=1):
            _, attrs = read_state(path)
            k = int(attrs["k"])
            index = [int(v) for v in np.atleast_1d(_json_attr(attrs["subdomain_index"]))]
            flat = int(np.ravel_multi_index(index, (k, k, k)))
            piece = f"subdomain {flat}"
            if piece in ledger:
                rows += ledger.get(piece)
                print(f"[{count}/{len(paths)}] k = {k} subdomain {flat} {index}: from the ledger {ledger.path}",
                      flush=True)
                continue
            t1 = time.time()
            sub_rows = probe_subdomain(path, material, probe_scenes, f"{log_path}.s{flat}",
                                       {"study": study["study"], "k": k, "realization": flat, "sve": "partition",
                                        "subdomain": flat})
            ledger.put(piece, sub_rows)
            # the rows as committed (JSON numbers), so that a resumed job writes the same bytes
            rows += ledger.get(piece)
            first = sub_rows[0]
            moduli = "; ".join(f"{r['boundary'].upper()} secant K = {r['K_Pa'] / 1e6:.1f} MPa G = "
                               f"{r['G_Pa'] / 1e6:.1f} MPa" for r in sub_rows if r["modulus_kind"] == "secant")
            print(f"[{count}/{len(paths)}] k = {k} subdomain {flat} {index}: {first['n_grains']} grains, "
                  f"held at {first['held_mean_stress_Pa'] / 1e6:.4f} MPa ({first['held_stress_ratio']:.4f} sigma_c) "
                  f"after {first['hold_steps']} steps, {first['status']}; {moduli}; {time.time() - t1:.1f} s "
                  f"(total {time.time() - t0:.1f} s)", flush=True)
        write_table(output, rows)
        clear_workdir(workdir)
    return rows


@contextmanager
def scratch_folder(log_path):
    """The folder of a subdomain's data file and held restart, removed at the end: beside the
    log (``<log>.scratch``) when there is one, so that every MPI rank names the same files
    (LAMMPS' read_data checks on every rank that its file can be read; rank 0 writes it before
    the LAMMPS instance, whose creation all ranks pass together, exists); else a temporary one."""
    import shutil
    import tempfile

    from dem.state import mpi_rank
    if not log_path:
        with tempfile.TemporaryDirectory(prefix="subdomain_") as tmp:
            yield tmp
        return
    folder = Path(f"{log_path}.scratch")
    folder.mkdir(parents=True, exist_ok=True)
    try:
        yield str(folder)
    finally:
        if mpi_rank() == 0:
            shutil.rmtree(folder, ignore_errors=True)


def _json_attr(value):
    """An HDF5 attribute written by dem.state.write_state (lists are stored as JSON text)."""
    import json
    return json.loads(value) if isinstance(value, str) else value
