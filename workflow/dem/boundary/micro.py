"""Coupling of micro-boundary conditions (SUBC, KUBC, MUBC) to a running LAMMPS model.

The boundary of the free aggregate is found by :func:`dem.boundary.alpha.alpha_caps` (area
vector A_q and surface point x_q of every boundary grain q, enclosed volume V).  The coupling
keeps per-grain boundary data in LAMMPS per-atom properties, so that the data follow the
grains through re-neighbouring, sorting and migration between MPI ranks:

* ``fix boundary_traction external pf/array 1`` — the boundary force f_q = sigma . A_q (N)
  of every grain in the fix's per-atom array, which LAMMPS adds every step and carries with
  the atoms (SUBC, and the traction directions of MUBC).  Between boundary updates the force
  is held constant, as in the reference implementation that re-applies it every few steps.
  The same values are kept in the per-atom properties ``d_bfx d_bfy d_bfz`` (a record that
  can be gathered by id; they are not evaluated during the run);
* ``i_on_boundary`` — 1 on boundary grains; the group ``boundary_grains`` is rebuilt from it
  at every update.  KUBC: ``fix freeze`` on that group zeroes force and torque, the grains
  move with the prescribed velocity v_q = L . (x_q - c) (c: centroid of the aggregate at the
  start), set at every chunk, and spin zero.  MUBC: ``fix setforce`` zeroes the force
  components of the kinematic directions only, and the velocity components of those
  directions are prescribed; the other directions carry the traction.
  ``fix store/force`` (defined before the freeze) keeps the contact force on each boundary
  grain, whose negative is the force the boundary applies (Love–Weber stress under KUBC).

The boundary type (dem.boundary.base protocol) is :class:`MicroBoundary`, built from the
scene by :func:`boundary_settings` (through :func:`dem.boundary.for_scene`): non-periodic
flags ``m m m``, every effect carried, and the coupling's fixes (:func:`coupling_commands`) as
the commands it installs.  The live coupling of a running model is :class:`BoundaryCoupling`:
its per-chunk update (:meth:`BoundaryCoupling.maybe_update`), the boundary reactions and the
enclosed volume it measures, and what a checkpoint keeps of it (:meth:`BoundaryCoupling.books`,
:meth:`BoundaryCoupling.restore`).

Scene fields (workflow/schemas/scene.schema.yaml, read by :func:`boundary_settings`):
``boundary`` (subc | kubc | mubc) and ``boundary_settings`` with ``kinematic_axes`` (MUBC
only: one or two of x, y, z; e.g. [x, y] with L = 0 is the oedometric test of
dem.oedometric) and ``alpha_radius_factor`` (alpha = (factor rbar)^2 at every update, default
4; Yade's alpha for the same surface is about 4x this project's for large probes, about
3.1x at (4 rbar)^2).

Every MPI rank gathers all positions; rank 0 alone computes the boundary and broadcasts it
(dem.engine.broadcast: the fields of SENT_CAPS_FIELDS in one buffer, 4 MB at 1e5 and
about 20 MB at 1e6 grains), so that an update costs one computation and one copy of its
memory per job, not one per rank, and the other ranks wait for it no longer than it takes;
every rank then writes the values of its own local grains.

Update rule: the surface is recomputed when any grain has moved more than ``skin`` times its
radius since the last update, or every ``every`` steps when that is > 0, whichever first.
Radii below the mean radius rbar count as rbar (``skin_mean_floor``): a fine grain changes
the caps of its larger neighbours by its displacement relative to *their* size, so its own
radius would make loose fines at the surface (rattlers, a few tenths of rbar, which keep
moving after the skeleton is in equilibrium) trigger an update at every check.  On an
equilibrated 1e4-grain block at skin 0.1 the floor cuts the updates from 10 to 4.5 per 1000
steps, and the contact stress after 2000 steps differs from that of an update at every
check by 1.5e-4 sigma_c (benchmarks/subc_coupling.py).
Each update passes the previous boundary to alpha_caps as the seed of its surface shell.

A SUBC update changes only the traction array and the boundary group, which no other fix
uses, so the run continues without LAMMPS' set-up; the change of the traction is added to
the current forces at once so that the first step of the next run already feels it (a
set-up would recompute them, at the cost of about ten steps on 1e4 grains).

Stress sign convention in this module: Cauchy stress tensors are tension positive
(continuum convention); a confinement sigma_c is the tensor -sigma_c I.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dem.boundary.alpha import DEFAULT_ALPHA_RADIUS_FACTOR, AlphaCaps, alpha_caps, alpha_from_radius_factor
from dem.boundary.base import Boundary
from dem.engine import broadcast
from dem.scene import Scene

KINDS = ("subc", "kubc", "mubc")
AXES = ("x", "y", "z")
# the fields of a dem.boundary.alpha.AlphaCaps a checkpoint keeps: (type, columns); columns
# None: a scalar, 0: a (n,) array, k: a (n, k) array (an empty one keeps its columns)
CAPS_FIELDS = {"ids": (np.int64, 0), "area": (float, 3), "centroid": (float, 3), "volume": (float, None),
               "alpha": (float, None), "vertices": (float, 3), "faces": (np.int64, 3),
               "face_owner": (np.int64, 0), "facets": (np.int64, 3), "centroid_shift": (float, None)}
# the fields rank 0 sends the other ranks at a surface update: the checkpoint's and the facets'
# apex grains (a surface read back from a checkpoint has none; a live one has them)
SENT_CAPS_FIELDS = {**CAPS_FIELDS, "facet_apex": (np.int64, 0)}


def caps_to_floats(caps: AlphaCaps) -> np.ndarray:
    """One float64 buffer (k,) of the fields SENT_CAPS_FIELDS of a surface: their lengths,
    then their values in that order (grain indices below 2^53 are exact as doubles)."""
    parts = [np.ravel(getattr(caps, name)).astype(np.float64) for name in SENT_CAPS_FIELDS]
    return np.concatenate([np.array([p.size for p in parts], dtype=np.float64), *parts])


def caps_from_floats(buf: np.ndarray) -> AlphaCaps:
    """The surface of :func:`caps_to_floats` from its buffer (k,)."""
    sizes = buf[: len(SENT_CAPS_FIELDS)].astype(np.int64)
    ends = len(SENT_CAPS_FIELDS) + np.cumsum(sizes)
    fields = {}
    for (name, (kind, width)), end, size in zip(SENT_CAPS_FIELDS.items(), ends, sizes):
        values = buf[end - size: end]
        fields[name] = kind(values[0]) if width is None else \
            values.astype(kind).reshape((-1, width) if width else (-1,))
    return AlphaCaps(**fields)


@dataclass(frozen=True)
class MicroBoundary(Boundary):
    """The micro-boundary a scene asks for (scene fields ``boundary`` and ``boundary_settings``;
    built by :func:`boundary_settings`): a free aggregate (non-periodic box) whose boundary
    grains carry the coupling of :func:`coupling_commands`, run by :class:`BoundaryCoupling`.

    kind: 'subc' | 'kubc' | 'mubc' (the boundary's name).  kinematic_axes: (3,) bools,
    directions x, y, z whose velocity the boundary prescribes (SUBC none, KUBC all, MUBC one or
    two).  alpha_radius_factor: sqrt(alpha) / rbar of the alpha-shape probe (dimensionless).
    """

    kind: str
    kinematic_axes: tuple
    alpha_radius_factor: float
    names = KINDS
    measures = "dem.micro_run.AggregateMeasures"

    @property
    def name(self) -> str:
        return self.kind

    @classmethod
    def from_scene(cls, scene) -> "MicroBoundary":
        return boundary_settings(scene)

    def commands(self, bounds, contact) -> list[str]:
        """The coupling's fixes (:func:`coupling_commands`); bounds and contact are not used."""
        return coupling_commands(self.kind, self.kinematic_axes)


def boundary_settings(scene: dict) -> MicroBoundary:
    """The micro-boundary of ``scene`` (a validated scene, or one built in code: the schema's
    defaults fill a missing ``boundary_settings``).  ValueError naming the scene and the field
    for a boundary that is not a micro-boundary or kinematic axes that do not fit the kind (the
    scene schema refuses the same when a scene file is loaded)."""
    scene = Scene.of(scene)
    name, kind = scene.name, scene.boundary
    if kind not in KINDS:
        raise ValueError(f"scene '{name}' field 'boundary': a micro-boundary run needs one of {KINDS}, got '{kind}'")
    settings = scene.boundary_settings
    named = list(settings.kinematic_axes)
    unknown = [a for a in named if a not in AXES]
    if unknown or len(set(named)) != len(named):
        raise ValueError(f"scene '{name}' field 'boundary_settings.kinematic_axes': distinct names out of {AXES}, "
                         f"got {named}")
    if kind != "mubc" and named:
        raise ValueError(f"scene '{name}' field 'boundary_settings.kinematic_axes': kinematic directions are a field "
                         f"of boundary 'mubc' only (boundary '{kind}' has {'none' if kind == 'subc' else 'all'})")
    axes = (True, True, True) if kind == "kubc" else tuple(a in named for a in AXES)
    if kind == "mubc":
        check_mubc_axes(axes, f"scene '{name}' field 'boundary_settings.kinematic_axes'")
    factor = float(settings.alpha_radius_factor)
    if not (np.isfinite(factor) and factor > 0):
        raise ValueError(f"scene '{name}' field 'boundary_settings.alpha_radius_factor': a positive number, got {factor}")
    return MicroBoundary(kind, axes, factor)


def check_mubc_axes(kinematic_axes, where: str = "MUBC") -> None:
    """ValueError unless a mixed boundary has one or two kinematic directions ((3,) bools)."""
    if not any(kinematic_axes):
        raise ValueError(f"{where}: MUBC needs at least one kinematic direction; use boundary 'subc' for pure traction")
    if all(kinematic_axes):
        raise ValueError(f"{where}: MUBC with every direction kinematic is KUBC; use boundary 'kubc'")


def coupling_commands(kind: str, kinematic_axes=(False, False, False)) -> list[str]:
    """LAMMPS commands that install the coupling of boundary ``kind`` (after the integrator,
    before any damping fix: :meth:`MicroBoundary.commands`).

    kinematic_axes: MUBC only, (3,) bools — directions x, y, z with prescribed velocity.
    """
    if kind not in KINDS:
        raise ValueError(f"scene field 'boundary': micro-boundary must be one of {KINDS}, got '{kind}'")
    cmds = [
        "fix boundary_data all property/atom d_bfx d_bfy d_bfz i_on_boundary ghost no",
        "variable on_boundary atom i_on_boundary",
        # a restart keeps its groups: 'empty' leaves the boundary grains of the run that wrote
        # it in the group (KUBC would freeze them from the first force evaluation on), 'clear'
        # empties it
        "group boundary_grains empty",
        "group boundary_grains clear",
    ]
    traction = kind in ("subc", "mubc")
    kinematic = kind in ("kubc", "mubc")
    if kind == "mubc":
        check_mubc_axes(kinematic_axes, "scene field 'boundary_settings.kinematic_axes'")
    if kinematic:
        cmds.append("fix boundary_reaction boundary_grains store/force")
    if traction:
        # a per-atom force array that LAMMPS adds every step and carries with the atoms
        # (sorting, migration); an atom-style variable in fix addforce would be re-evaluated
        # for every grain at every step, which tripled the cost of a step on 1e4 grains.
        # No energy and no virial: the boundary is outside the aggregate's contact virial.
        cmds += ["fix boundary_traction all external pf/array 1",
                 "fix_modify boundary_traction energy no virial no"]
    if kind == "kubc":
        cmds.append("fix boundary_kinematic boundary_grains freeze")
    elif kind == "mubc":
        comps = " ".join("0.0" if k else "NULL" for k in kinematic_axes)
        cmds.append(f"fix boundary_kinematic boundary_grains setforce {comps}")
    return cmds


@dataclass
class BoundaryCoupling:
    """Live micro-boundary of one engine: geometry, loads, and the update rule.

    engine: dem.engine.Engine with the coupling commands installed.
    kind: 'subc' | 'kubc' | 'mubc'.  stress: (3,3) Pa applied Cauchy stress (tension positive;
    SUBC and MUBC traction directions).  velocity_gradient: (3,3) 1/s (KUBC, MUBC kinematic
    directions).  skin: displacement fraction of the radius that triggers a surface update;
    every: forced update interval in steps (0: skin only).  skin_mean_floor: radii below the
    mean count as the mean in the skin rule (see the module docstring); False: each grain's
    own radius.  alpha_radius_factor: probe radius of the alpha shape in mean radii, alpha =
    (factor rbar)^2 m^2 with rbar the mean radius at each update (scene field
    ``boundary_settings.alpha_radius_factor``).  closure: one dict per surface update (step,
    closure = |sum A_q| / sum |A_q|, n_boundary, volume_m3).
    """

    engine: object
    kind: str
    stress: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    velocity_gradient: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    kinematic_axes: tuple = (False, False, False)
    skin: float = 0.1
    every: int = 0
    skin_mean_floor: bool = True
    alpha_radius_factor: float = DEFAULT_ALPHA_RADIUS_FACTOR
    centre: np.ndarray | None = None
    caps: object = None
    n_updates: int = 0
    closure: list = field(default_factory=list)
    _x_last: np.ndarray | None = None
    _step_last: int = 0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"micro-boundary kind must be one of {KINDS}, got '{self.kind}'")
        self.stress = np.asarray(self.stress, dtype=float)
        self.velocity_gradient = np.asarray(self.velocity_gradient, dtype=float)
        if self.kind == "kubc":
            self.kinematic_axes = (True, True, True)
        elif self.kind == "subc":
            self.kinematic_axes = (False, False, False)
        else:
            check_mubc_axes(self.kinematic_axes)
        self._kin = np.asarray(self.kinematic_axes, dtype=bool)

    @property
    def alpha(self) -> float | None:
        """The alpha (m^2) of the last surface update (None before the first)."""
        return None if self.caps is None else float(self.caps.alpha)

    # -- geometry ----------------------------------------------------------------------
    def positions(self) -> tuple[np.ndarray, np.ndarray]:
        """All grain centres (N,3) m and radii (N,) m, ordered by id (same on every rank)."""
        return self.engine.gather("x", 3), self.engine.gather("radius", 1)

    def needs_update(self, x: np.ndarray, radii: np.ndarray, step: int) -> bool:
        if self.caps is None or self._x_last is None or len(x) != len(self._x_last):
            return True
        if self.every and step - self._step_last >= self.every:
            return True
        moved = x - self._x_last
        moved = np.einsum("ij,ij->i", moved, moved)
        length = np.maximum(radii, radii.mean()) if self.skin_mean_floor else radii
        return bool(np.any(moved > (self.skin * length) ** 2))

    @property
    def positions_at_update(self) -> np.ndarray | None:
        """Grain centres (N,3) m at the last surface update (None before the first)."""
        return self._x_last

    @property
    def needs_setup_after_update(self) -> bool:
        """Whether a surface update needs LAMMPS' set-up before the next run (KUBC and MUBC:
        the kinematic fixes act on the rebuilt group and on freshly set velocities)."""
        return self.kind != "subc"

    def update(self, step: int, x=None, radii=None) -> None:
        """Recompute the surface and write the boundary data of every local grain."""
        if x is None:
            x, radii = self.positions()
        # the previous boundary seeds the surface shell (same result, fewer grains triangulated)
        near = self.caps.ids if self.caps is not None and self._x_last is not None \
            and len(self._x_last) == len(x) else None
        caps = self._surface(x, radii, near)
        if self.centre is None:
            self.centre = x.mean(axis=0)
        self.caps, self._x_last, self._step_last = caps, x.copy(), step
        self.n_updates += 1
        # closure of the surface at this update: |sum A_q| / sum |A_q| (0 for a closed
        # surface), boundary count and enclosed volume, kept for the run's checks
        total = float(np.linalg.norm(caps.area, axis=1).sum())
        self.closure.append({"step": int(step), "closure": float(np.linalg.norm(caps.area.sum(axis=0))) / total
                             if total > 0 else float("inf"), "n_boundary": int(len(caps.ids)),
                             "volume_m3": float(caps.volume)})
        self._write_boundary_data(len(x))
        self.apply_kinematics(x)

    def _surface(self, x: np.ndarray, radii: np.ndarray, near) -> AlphaCaps:
        """The alpha-shape surface of the positions (N,3) m, radii (N,) m: computed on rank 0,
        broadcast to the others (the same object on one rank)."""
        alpha = alpha_from_radius_factor(radii, self.alpha_radius_factor)
        if self.engine.world_size == 1:
            return alpha_caps(x, radii, alpha=alpha, near=near)
        if self.engine.world_rank != 0:
            buf = broadcast(self.engine, None)
            if buf is None:
                raise RuntimeError("the boundary update failed on rank 0 (its error is in rank 0's output)")
            return caps_from_floats(buf)
        try:
            caps = alpha_caps(x, radii, alpha=alpha, near=near)
        except Exception:
            broadcast(self.engine, None)  # the other ranks wait in the broadcast: release them
            raise
        broadcast(self.engine, caps_to_floats(caps))
        return caps

    # -- checkpoints --------------------------------------------------------------------
    def books(self) -> dict:
        """What a checkpoint keeps of the coupling (numpy arrays in it; dem.run.json_ready
        makes it JSON-ready): the loads, the centre, the surface of the last update (every
        field of its AlphaCaps), the grain centres (N,3) m and step of that update, the update
        count and the closure records.  :meth:`restore` takes it up on a new engine."""
        caps = None if self.caps is None else {name: getattr(self.caps, name) for name in CAPS_FIELDS}
        return {"stress": self.stress, "velocity_gradient": self.velocity_gradient, "centre": self.centre,
                "caps": caps, "positions_at_update": self._x_last, "step_at_update": int(self._step_last),
                "n_updates": int(self.n_updates), "closure": list(self.closure)}

    def restore(self, books: dict) -> None:
        """Take up the coupling of a checkpoint (:meth:`books`, as read back from JSON) on this
        coupling's engine, whose coupling fixes are installed and set up (a ``run 0``): the
        surface is not recomputed, the boundary data (traction array, boundary group) are
        written from the saved surface and the kinematic velocities set again."""
        self.stress = np.asarray(books["stress"], dtype=float).reshape(3, 3)
        self.velocity_gradient = np.asarray(books["velocity_gradient"], dtype=float).reshape(3, 3)
        self.centre = None if books["centre"] is None else np.asarray(books["centre"], dtype=float)
        self._step_last, self.n_updates = int(books["step_at_update"]), int(books["n_updates"])
        self.closure = [dict(row) for row in books["closure"]]
        self._x_last = None if books["positions_at_update"] is None else \
            np.asarray(books["positions_at_update"], dtype=float).reshape(-1, 3)
        if books["caps"] is None:
            self.caps = None
            return
        saved = books["caps"]
        fields = {}
        for name in CAPS_FIELDS:
            kind, width = CAPS_FIELDS[name]
            fields[name] = kind(saved[name]) if width is None else \
                np.asarray(saved[name], dtype=kind).reshape((-1, width) if width else (-1,))
        self.caps = AlphaCaps(**fields)
        self._write_boundary_data(len(self._x_last))
        self.apply_kinematics()

    def _local_index(self) -> tuple[int, np.ndarray]:
        lmp = self.engine.lmp
        nlocal = lmp.extract_global("nlocal")
        ids = lmp.numpy.extract_atom("id")[:nlocal]
        return nlocal, np.asarray(ids, dtype=np.int64) - 1

    def boundary_forces(self) -> np.ndarray:
        """Applied traction forces f_q = sigma . A_q (n_b,3) N, kinematic components zeroed."""
        f = self.caps.area @ self.stress.T
        f[:, self._kin] = 0.0
        return f

    def _write_boundary_data(self, n: int) -> None:
        force = np.zeros((n, 3))
        flag = np.zeros(n, dtype=np.int32)
        force[self.caps.ids] = self.boundary_forces()
        flag[self.caps.ids] = 1
        nlocal, index = self._local_index()
        lmp = self.engine.lmp
        local_force = force[index]
        for k, name in enumerate(("d_bfx", "d_bfy", "d_bfz")):
            lmp.numpy.extract_atom(name)[:nlocal] = local_force[:, k]
        if self.kind in ("subc", "mubc"):
            applied = lmp.numpy.fix_external_get_force("boundary_traction")
            if not self.needs_setup_after_update:
                # the next run starts without set-up, from the forces of the last step: they
                # take the change of the traction now (the array holds the previous one)
                lmp.numpy.extract_atom("f")[:nlocal] += local_force - applied[:nlocal]
            applied[:nlocal] = local_force
        lmp.numpy.extract_atom("i_on_boundary")[:nlocal] = flag[index]
        self.engine.command("group boundary_grains clear")
        self.engine.command("group boundary_grains variable on_boundary")

    def apply_kinematics(self, x: np.ndarray | None = None) -> None:
        """Set v = L . (x - c) on the kinematic components of boundary grains (KUBC: spin 0)."""
        if not self._kin.any() or self.caps is None:
            return
        lmp = self.engine.lmp
        nlocal, index = self._local_index()
        on = np.asarray(lmp.numpy.extract_atom("i_on_boundary")[:nlocal], dtype=bool)
        xl = lmp.numpy.extract_atom("x")[:nlocal][on]
        v = lmp.numpy.extract_atom("v")
        target = (xl - self.centre) @ self.velocity_gradient.T
        local_rows = np.flatnonzero(on)
        for k in np.flatnonzero(self._kin):
            v[local_rows, k] = target[:, k]
        if self.kind == "kubc":
            lmp.numpy.extract_atom("omega")[local_rows] = 0.0

    def maybe_update(self, step: int) -> bool:
        """Update the surface if the rule says so; always refresh KUBC velocities. True if updated."""
        x, radii = self.positions()
        if self.needs_update(x, radii, step):
            self.update(step, x, radii)
            return True
        self.apply_kinematics(x)
        return False

    # -- measures ----------------------------------------------------------------------
    def boundary_reaction(self) -> np.ndarray:
        """Force the boundary applies on each boundary grain (n_b,3) N.

        Traction components: the applied f_q; kinematic components: minus the contact force
        stored before the freeze/setforce (the boundary holds the grain in equilibrium).
        """
        f = self.boundary_forces()
        if self._kin.any():
            stored = self.engine.gather_fix_peratom("boundary_reaction", 3)
            f[:, self._kin] = -stored[self.caps.ids][:, self._kin]
        return f
