"""The six plane walls of a box confinement (scene ``boundary: walls``).

Six fixed granular plane walls, one ``fix wall/gran`` per axis, of the stiffest grain material
(:meth:`dem.contact.ContactModel.wall_arguments`) with the scene's ``wall_friction`` (0, the
default, gives frictionless walls, the usual choice for compaction).  Each fix carries the
``contacts`` per-atom array, from which :class:`WallBox` sums the wall stresses.  The box is
non-periodic (``m m m``), so that its restart can continue under a micro-boundary.

Box confinement compacts by internal compaction, which rescales the radii: crushing (fragments
of fixed size) is refused here, naming the scene field.

Sign convention (:mod:`dem.measure`): the wall stress is a tension-positive tensor (negative
normal components: walls push on the grains).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dem.boundary.base import Boundary, BoundaryMeasures
from dem.contact import AtomTypes, ContactModel, HertzMindlin


def wall_commands(bounds: np.ndarray, contact: ContactModel, wall_friction: float) -> list[str]:
    """Six granular plane walls at ``bounds`` ((3,2) lo/hi in m), one fix per axis, of the
    contact law ``contact`` with friction coefficient ``wall_friction``."""
    args = contact.wall_arguments(wall_friction)
    cmds = []
    for axis, name in enumerate("xyz"):
        lo, hi = bounds[axis]
        cmds.append(f"fix wall_{name} all wall/gran granular {args} {name}plane {lo:.12g} {hi:.12g} contacts")
    return cmds


@dataclass(frozen=True)
class Walls(Boundary):
    """The plane walls a scene asks for; wall_friction: wall friction coefficient (scene field
    ``wall_friction``)."""

    wall_friction: float = 0.0
    names = ("walls",)
    measures = "dem.boundary.walls.WallBox"

    @classmethod
    def from_scene(cls, scene) -> "Walls":
        return cls(scene.wall_friction)

    def check_effects(self, effects) -> None:
        if "crushing" in effects:
            raise ValueError("scene field 'effects': 'crushing' is not supported with boundary 'walls' "
                             "(box confinement uses internal compaction, which rescales radii); use 'periodic'")

    def commands(self, bounds, contact) -> list[str]:
        """The wall fixes at ``bounds`` ((3,2) lo/hi, m) in the law of ``contact``."""
        if bounds is None:
            raise ValueError("boundary 'walls': the wall fixes need the box bounds")
        return wall_commands(bounds, contact, self.wall_friction)


class WallBox(BoundaryMeasures):
    """The six fixed plane walls of a box confinement on a :class:`dem.run.Run`: their fixes
    (:class:`Walls`), their re-issue, and the walls' live measures
    (:class:`dem.boundary.base.BoundaryMeasures`): the stress they carry, the volume of the box
    of the walls and its stretch F = diag(L / L_ref).

    types: the model's AtomTypes; contact: the scene's dem.contact.ContactModel (None:
    Hertz–Mindlin over ``types`` and the run's effects); wall_friction: as :class:`Walls`.
    bounds: (3,2) lo/hi in m of the walls, set by :meth:`place` (the walls a model was started
    or read with) and :meth:`move_to`; reference_bounds: the first bounds placed (F's reference).
    """

    def __init__(self, run, types: AtomTypes, contact, wall_friction: float):
        self.run, self.types, self.contact, self.wall_friction = run, types, contact, wall_friction
        self.bounds = self.reference_bounds = None

    def place(self, bounds: np.ndarray) -> None:
        """The walls stand at ``bounds`` ((3,2) m): those the model was built or read with."""
        self.bounds = np.array(bounds, dtype=float)
        if self.reference_bounds is None:
            self.reference_bounds = self.bounds.copy()

    def commands(self, bounds: np.ndarray) -> list[str]:
        """The wall fixes at ``bounds`` ((3,2) lo/hi, m)."""
        contact = self.contact if self.contact is not None else HertzMindlin(self.types, self.run.effects)
        return Walls(self.wall_friction).commands(bounds, contact)

    def define_measures(self) -> None:
        """Per-axis sums of the wall normal forces (``wall_sum_x`` ...), read by :meth:`stress`."""
        cmds = []
        for name in "xyz":
            axis = "xyz".index(name) + 2
            cmds += [f"variable wall_f{name} atom abs(f_wall_{name}[{axis}])",
                     f"compute wall_sum_{name} all reduce sum v_wall_f{name}"]
        self.run.engine.run_commands(cmds)

    def stress(self) -> np.ndarray:
        """(3,3) Pa, tension positive: the mean normal stress on each pair of walls at their
        bounds, negative since walls only push; no shear (the walls are frictionless)."""
        lengths = self.bounds[:, 1] - self.bounds[:, 0]
        areas = np.array([lengths[1] * lengths[2], lengths[0] * lengths[2], lengths[0] * lengths[1]])
        sums = np.array([self.run.engine.compute_scalar(f"wall_sum_{a}") for a in "xyz"])
        # the sums are of |f|: a wall's force on the grains is compressive by construction
        return np.diag(-sums / (2.0 * areas))

    def volume(self) -> float:
        """The volume of the box of the walls (m^3)."""
        return float(np.prod(self.bounds[:, 1] - self.bounds[:, 0]))

    def deformation_gradient(self) -> np.ndarray:
        """F = diag(L / L_ref) (3,3): the stretch of the box of the walls since they were first
        placed (the grains' internal compaction is not a deformation of the walls)."""
        return np.diag((self.bounds[:, 1] - self.bounds[:, 0])
                       / (self.reference_bounds[:, 1] - self.reference_bounds[:, 0]))

    def books(self) -> dict:
        return {"bounds": self.bounds.tolist(), "reference_bounds": self.reference_bounds.tolist()}

    def restore(self, books: dict) -> None:
        self.bounds = np.asarray(books["bounds"], dtype=float)
        self.reference_bounds = np.asarray(books["reference_bounds"], dtype=float)

    def move_to(self, bounds: np.ndarray) -> None:
        """Re-issue the walls at ``bounds`` ((3,2) m), and the Cundall damping after them (it
        must see their forces)."""
        for name in "xyz":
            self.run.engine.command(f"unfix wall_{name}")
        self.run.engine.run_commands(self.commands(bounds))
        self.place(bounds)
        if "cundall_damping" in self.run.effects:
            self.run.set_damping(self.run.numerics.damping)
