"""The periodic cell: a fully periodic box (LAMMPS ``boundary p p p``), no boundary fixes.

Its stress is the contact virial of the cell over the box volume, deformed by the drivers'
``fix deform`` (confinement servo, probes, loading paths); nothing to install, nothing to keep
in a checkpoint beyond the LAMMPS restart.  Crushing runs only here (fragments are inserted
into the cell).
"""
from __future__ import annotations

from dem.boundary.base import Boundary


class Periodic(Boundary):
    """The periodic cell (scene ``boundary: periodic``)."""

    names = ("periodic",)
    flags = "p p p"
