"""The protocol every boundary of a granular model follows (one type per boundary, one file each).

A boundary type is the boundary a scene asks for (scene field ``boundary``, its schema enum
value is the type's name), built by :func:`dem.boundary.for_scene` and passed as an object to
everything else: the LAMMPS layer (:mod:`dem.engine`) asks it for

* :attr:`Boundary.flags` — the LAMMPS ``boundary`` command's flags (``p p p`` or ``m m m``);
* :meth:`Boundary.check_effects` — the effects of the scene it refuses (ValueError naming the
  scene field ``effects``);
* :meth:`Boundary.commands` — the commands it installs, placed after the integrator and before
  the damping fix (Cundall damping must see the forces a boundary applies), for a fresh model
  and again for a model read from a restart (a restart keeps no fixes).

What a boundary does while the model runs follows a second protocol, :class:`BoundaryMeasures`,
one live object per boundary type, built by the driver that runs it on its :class:`dem.run.Run`:

* :meth:`BoundaryMeasures.update` — the per-chunk update (the micro-boundary's surface when its
  grains moved past the skin; nothing for walls and cells);
* :meth:`BoundaryMeasures.stress`, :meth:`~BoundaryMeasures.volume`,
  :meth:`~BoundaryMeasures.deformation_gradient` — the Cauchy stress (3,3) Pa, tension positive
  (:mod:`dem.measure`), the volume (m^3) and F (3,3) against the boundary's reference, as that
  boundary measures them;
* :meth:`BoundaryMeasures.books` / :meth:`~BoundaryMeasures.restore` — what a checkpoint keeps
  of it beyond the LAMMPS restart (JSON-ready).

The types: the walls' :class:`dem.boundary.walls.WallBox` (the walls' normal stress over the
box of the walls, the box itself, its stretch), the periodic cell's
:class:`dem.boundary.periodic.CellMeasures` (contact virial of the cell, h h_ref^-1) and the
micro-boundary's :class:`dem.micro_run.AggregateMeasures` over its
:class:`dem.boundary.micro.BoundaryCoupling` (the contact stress of the aggregate over the
alpha-shape volume, F through the ancillary grid; the surface is its checkpoint).  Each
type's class names its live class in :attr:`Boundary.measures` (a dotted path: the live
classes import the LAMMPS layer, the boundary types do not).
"""
from __future__ import annotations

import numpy as np


class Boundary:
    """One boundary kind; subclasses set :attr:`names` and override what differs.

    names: the scene ``boundary`` values (schema enum) the type stands for; name: the one of
    this instance.  flags: LAMMPS ``boundary`` flags.  Non-periodic models are shrink-wrapped
    with a minimum (``m``): granular walls allow it, and a restart of a walled box can then
    continue under a micro-boundary (LAMMPS cannot change the boundary flags of a model read
    from a restart, so a restart continues only under a boundary of the same flags).
    """

    names: tuple[str, ...] = ()
    flags: str = "m m m"
    #: dotted path of the type's :class:`BoundaryMeasures` (its live object on a running model)
    measures: str = ""

    @property
    def name(self) -> str:
        return self.names[0]

    @classmethod
    def from_scene(cls, scene) -> "Boundary":
        """The boundary of a scene (a :class:`dem.scene.Scene`) whose ``boundary`` is one of
        :attr:`names`."""
        return cls()

    def check_effects(self, effects: tuple[str, ...]) -> None:
        """Raise ValueError naming the scene field ``effects`` for an effect this boundary
        cannot carry; the default carries them all."""

    def commands(self, bounds: np.ndarray | None, contact) -> list[str]:
        """LAMMPS commands that install the boundary (after the integrator, before the damping).

        bounds: (3,2) lo/hi in m of the box the boundary acts on (None where it needs none);
        contact: the scene's dem.contact.ContactModel (walls take their contact law from it).
        """
        return []


class BoundaryMeasures:
    """The live side of a boundary on a running model (module docstring): its per-chunk update,
    what it measures and what a checkpoint keeps of it.  A subclass overrides
    :meth:`stress`, :meth:`volume` and :meth:`deformation_gradient`; the update and the books
    default to none (walls and cells change only as the driver moves them)."""

    def update(self, step: int) -> bool:
        """The per-chunk update at time step ``step``; True when it changed what LAMMPS applies
        (the next run must set up again)."""
        return False

    def stress(self) -> np.ndarray:
        """Cauchy stress (3,3) Pa, tension positive, as this boundary measures it."""
        raise NotImplementedError

    def volume(self) -> float:
        """The volume (m^3) the stress is averaged over."""
        raise NotImplementedError

    def deformation_gradient(self) -> np.ndarray:
        """F (3,3), dimensionless, against this boundary's reference state."""
        raise NotImplementedError

    def books(self) -> dict:
        """What a checkpoint keeps of the boundary beyond the LAMMPS restart (JSON-ready)."""
        return {}

    def restore(self, books: dict) -> None:
        """Continue from :meth:`books` of a checkpoint."""
