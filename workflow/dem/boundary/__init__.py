"""Boundaries of a granular model: one type per boundary, one file each, one protocol.

* :mod:`dem.boundary.base` — the protocol (:class:`Boundary`: name, LAMMPS boundary flags,
  the effects it refuses, the commands it installs);
* :mod:`dem.boundary.walls` — six plane walls of a box confinement (:class:`Walls`, and
  :class:`dem.boundary.walls.WallBox`, the walls on a running model);
* :mod:`dem.boundary.periodic` — the periodic cell (:class:`Periodic`);
* :mod:`dem.boundary.micro` — micro-boundaries SUBC / KUBC / MUBC on the alpha-shape surface
  of a free aggregate (:class:`MicroBoundary`, and
  :class:`dem.boundary.micro.BoundaryCoupling`, the live coupling); the surface itself is
  :mod:`dem.boundary.alpha`.

:func:`for_scene` is the one place that maps a scene's ``boundary`` string to its type; every
other module passes the object; a driver that runs only under some boundaries checks the
scene with :func:`check_boundary`.  The LAMMPS layer (:mod:`dem.engine`) knows no boundary: it
asks the object it is handed for its flags, refused effects and commands.
"""
from __future__ import annotations

from dem.boundary.base import Boundary
from dem.boundary.micro import MicroBoundary
from dem.boundary.periodic import Periodic
from dem.boundary.walls import Walls
from dem.scene import Scene

#: every boundary type; a scene's ``boundary`` names one of their ``names`` (the schema enum
#: of workflow/schemas/scene.schema.yaml lists the same)
BOUNDARY_TYPES: tuple[type[Boundary], ...] = (Walls, Periodic, MicroBoundary)

#: every scene ``boundary`` value, in the order of BOUNDARY_TYPES
BOUNDARY_NAMES: tuple[str, ...] = tuple(name for kind in BOUNDARY_TYPES for name in kind.names)


def for_scene(scene: Scene | dict) -> Boundary:
    """The boundary of ``scene`` (a :class:`dem.scene.Scene`, or a scene mapping, validated or
    built in code: its ``boundary`` and that boundary's own fields, e.g. ``wall_friction``,
    ``boundary_settings``).

    Raises ValueError naming the scene and the field ``boundary`` for an unknown boundary.
    """
    scene = Scene.of(scene)
    name = scene.boundary
    for kind in BOUNDARY_TYPES:
        if name in kind.names:
            return kind.from_scene(scene)
    raise ValueError(f"scene '{scene.name}' field 'boundary': one of {list(BOUNDARY_NAMES)}, got '{name}'")


def check_boundary(scene: Scene | dict, names, what: str) -> None:
    """ValueError unless the boundary of ``scene`` is one of ``names`` (boundary names, e.g.
    ``Periodic.names``): a driver that runs only under some boundaries says so, naming the
    scene, the field, ``what`` needs it (e.g. "a KUBC probe needs") and what it got."""
    scene = Scene.of(scene)
    if scene.boundary not in names:
        wanted = " or ".join(f"'{n}'" for n in names)
        raise ValueError(f"scene '{scene.name}' field 'boundary': {what} {wanted}, got '{scene.boundary}'")


__all__ = ["BOUNDARY_NAMES", "BOUNDARY_TYPES", "Boundary", "MicroBoundary", "Periodic", "Walls", "check_boundary",
           "for_scene"]
