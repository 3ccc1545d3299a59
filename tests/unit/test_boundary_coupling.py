"""Surface-update rule of the micro-boundary coupling (dem.boundary.micro), without LAMMPS."""
import numpy as np

from dem.boundary.micro import BoundaryCoupling


def _coupling(skin, floor):
    c = BoundaryCoupling(engine=None, kind="subc", skin=skin, skin_mean_floor=floor)
    c.caps = object()  # any surface: the rule only compares positions
    return c


def test_skin_rule_counts_fines_at_the_mean_radius():
    """skin 0.1, radii 0.2 / 1 / 2 (mean ~1.07): a fine moving 0.05 (a quarter of its radius,
    under 0.1 rbar) triggers only with its own radius as the length; a large grain moving 0.15
    (under 0.1 x 2) never triggers; anything past 0.1 rbar on a small grain always does."""
    radii = np.array([0.2, 1.0, 2.0])
    x0 = np.zeros((3, 3))
    for floor, fine_triggers in ((True, False), (False, True)):
        c = _coupling(0.1, floor)
        c._x_last = x0.copy()
        assert c.needs_update(x0 + [[0.05, 0, 0], [0, 0, 0], [0, 0, 0]], radii, 1) is fine_triggers
        assert not c.needs_update(x0 + [[0, 0, 0], [0, 0, 0], [0, 0.15, 0]], radii, 1)
        assert c.needs_update(x0 + [[0, 0, 0.11], [0, 0, 0], [0, 0, 0]], radii, 1)


def test_every_and_grain_count_force_an_update():
    c = _coupling(0.1, True)
    c.every = 100
    radii = np.ones(4)
    c._x_last = np.zeros((4, 3))
    assert not c.needs_update(np.zeros((4, 3)), radii, 99)
    assert c.needs_update(np.zeros((4, 3)), radii, 100)
    assert c.needs_update(np.zeros((5, 3)), np.ones(5), 1)  # grains added (crushing): new surface
