"""Every boundary type has one live object that follows the boundary protocol
(dem.boundary.base.BoundaryMeasures): its per-chunk update, the stress, volume and deformation
gradient it measures, and its checkpoint books.  The physics of each measure is tested with
its driver (walls: test_confinement, test_sign_convention; cell: test_periodic_probe; micro:
test_micro_measures, test_subc*); this checks that no type lacks one or leaves a measure to the
protocol's default."""
import importlib

import numpy as np
import pytest

from dem.boundary import BOUNDARY_TYPES
from dem.boundary.base import BoundaryMeasures
from dem.boundary.walls import WallBox

MEASURED = ("stress", "volume", "deformation_gradient")


def live_class(boundary_type):
    module, _, name = boundary_type.measures.rpartition(".")
    return getattr(importlib.import_module(module), name)


@pytest.mark.parametrize("boundary_type", BOUNDARY_TYPES, ids=lambda t: t.__name__)
def test_every_boundary_type_names_a_live_class_that_measures_stress_volume_and_F(boundary_type):
    live = live_class(boundary_type)
    assert issubclass(live, BoundaryMeasures), live
    for method in MEASURED:
        assert getattr(live, method) is not getattr(BoundaryMeasures, method), (live, method)


class FakeEngine:
    """The wall-force sums of a box whose walls each carry |f| = 2 N in total per axis pair."""

    def compute_scalar(self, name):
        return {"wall_sum_x": 2.0, "wall_sum_y": 4.0, "wall_sum_z": 6.0}[name]


class FakeRun:
    engine = FakeEngine()


def test_walls_measure_compression_as_negative_stress_over_their_box_and_its_stretch():
    """Walls of a 1 x 2 x 4 m box: stress = -sum|f| / (2 A) per axis (two walls an axis),
    volume of the box, F = diag(L / L_ref) after the walls moved, books round trip."""
    walls = WallBox(FakeRun(), None, None, 0.0)
    walls.place(np.array([[0.0, 1.0], [0.0, 2.0], [0.0, 4.0]]))
    np.testing.assert_array_equal(walls.stress(), np.diag([-2.0 / 16.0, -4.0 / 8.0, -6.0 / 4.0]))
    assert walls.volume() == 8.0
    np.testing.assert_array_equal(walls.deformation_gradient(), np.eye(3))
    walls.place(np.array([[0.0, 0.5], [0.0, 2.0], [1.0, 5.0]]))  # x halved, z moved rigidly
    np.testing.assert_array_equal(walls.deformation_gradient(), np.diag([0.5, 1.0, 1.0]))
    again = WallBox(FakeRun(), None, None, 0.0)
    again.restore(walls.books())
    np.testing.assert_array_equal(again.deformation_gradient(), walls.deformation_gradient())
    assert again.volume() == walls.volume() and again.update(100) is False
