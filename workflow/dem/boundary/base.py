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

What a boundary does while the model runs lives with its live object, built by the driver
that runs it: the plane walls' :class:`dem.boundary.walls.WallBox` (the stress they carry,
their re-issue at new bounds; the bounds are the confinement's checkpoint state) and the
micro-boundary's :class:`dem.boundary.micro.BoundaryCoupling` (the per-chunk surface update,
the boundary reactions, the enclosed volume, and what a checkpoint keeps of it: ``books`` and
``restore``).  A periodic cell has no live object: its stress is the contact virial of the
cell, its volume the box.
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
