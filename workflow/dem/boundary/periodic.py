"""The periodic cell: a fully periodic box (LAMMPS ``boundary p p p``), no boundary fixes.

Its stress is the contact virial of the cell over the cell volume (:class:`CellMeasures`),
deformed by the drivers' ``fix deform`` (confinement servo, probes, loading paths); nothing to
install, nothing to keep in a checkpoint beyond the LAMMPS restart.  Crushing runs only here
(fragments are inserted into the cell).
"""
from __future__ import annotations

import numpy as np

from dem.boundary.base import Boundary, BoundaryMeasures
from dem.measure import stress_tensor


def cell_matrix(box_lo, box_hi, xy: float, yz: float, xz: float) -> np.ndarray:
    """Cell matrix h (3,3) m of a LAMMPS box: columns a = (lx,0,0), b = (xy,ly,0), c = (xz,yz,lz)."""
    lx, ly, lz = (np.asarray(box_hi, dtype=float) - np.asarray(box_lo, dtype=float))
    return np.array([[lx, xy, xz], [0.0, ly, yz], [0.0, 0.0, lz]])


class Periodic(Boundary):
    """The periodic cell (scene ``boundary: periodic``)."""

    names = ("periodic",)
    flags = "p p p"
    measures = "dem.boundary.periodic.CellMeasures"


class CellMeasures(BoundaryMeasures):
    """The periodic cell of a running :class:`dem.run.Run` ``run``: stress, volume and
    F = h h_ref^-1 (exact for a periodic cell), reference the cell when this was built."""

    def __init__(self, run):
        self.run = run
        self.h_ref = self.cell()

    def cell(self) -> np.ndarray:
        """Current cell matrix h (3,3), m (:func:`cell_matrix`)."""
        lo, hi, xy, yz, xz, *_ = self.run.engine.lmp.extract_box()
        return cell_matrix(lo, hi, xy, yz, xz)

    def deformation_gradient(self) -> np.ndarray:
        """F = h h_ref^-1 (3,3)."""
        return self.cell() @ np.linalg.inv(self.h_ref)

    def volume(self) -> float:
        """|det h| (m^3)."""
        return float(abs(np.linalg.det(self.cell())))

    def stress(self) -> np.ndarray:
        """Contact-virial stress of the cell (3,3) Pa, tension positive
        (:meth:`dem.engine.Engine.contact_stress`)."""
        return stress_tensor(self.run.engine.contact_stress())
