"""refresh_caps: the caps of a previous boundary's facets at new positions (no triangulation).

At the positions of the previous surface it is alpha_caps bit for bit; after a motion the
surface is still closed and satisfies the discrete Gauss identity exactly; after a rigid
motion (which leaves the regular triangulation unchanged) it is the alpha_caps surface of the
moved grains."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dem.boundary.alpha import alpha_caps, refresh_caps

# Sums of the same O(n_b) terms in another frame or order: 1e-12 relative is a factor ~1e3
# above double rounding for these sizes, while one facet more or less changes a grain's area
# vector by about 1/6 of its size (as in test_alpha_scale).
REL = 1e-12

FIELDS = ("ids", "area", "centroid", "vertices", "faces", "face_owner", "facets", "facet_apex")


def jittered_block(n, spacing=1e-3, jitter=0.2, rmin=0.4, rmax=0.65, seed=0):
    """n^3 jittered cubic sites (m) and radii uniform in [rmin, rmax] spacing (m)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    x = (g + rng.uniform(-jitter, jitter, g.shape)) * spacing
    return x, rng.uniform(rmin, rmax, len(x)) * spacing


def moved(x, r, frac, seed=1):
    """Every grain displaced by frac * r in a random direction (m)."""
    d = np.random.default_rng(seed).normal(size=x.shape)
    return x + d * (frac * r / np.linalg.norm(d, axis=1))[:, None]


@pytest.fixture(scope="module")
def block():
    return jittered_block(12, seed=3)


@pytest.mark.parametrize("n, seeded", [(12, False), (19, True)])
def test_refresh_at_the_same_positions_is_alpha_caps_bit_for_bit(n, seeded):
    # 19^3 = 6859 grains: the shell path (seeded by an earlier boundary) gives the previous
    # surface, so its facets come from a shell triangulation with its own local indices
    x, r = jittered_block(n, seed=n)
    near = alpha_caps(moved(x, r, 0.05), r).ids if seeded else None
    caps = alpha_caps(x, r, near=near)
    again = refresh_caps(caps, x, r)
    for name in FIELDS:
        assert np.array_equal(getattr(again, name), getattr(caps, name)), name
    assert again.volume == caps.volume and again.centroid_shift == caps.centroid_shift
    assert again.alpha == caps.alpha


def test_refresh_after_motion_is_closed_and_satisfies_the_gauss_identity(block):
    x, r = block
    caps = alpha_caps(x, r)
    x1 = moved(x, r, 0.1)
    new = refresh_caps(caps, x1, r)
    # same facets, so the same boundary grains, and a surface of the moved grains
    assert np.array_equal(new.ids, caps.ids) and np.array_equal(new.facets, caps.facets)
    assert not np.allclose(new.area, caps.area, rtol=0, atol=1e-3 * np.abs(caps.area).max())
    amag = np.linalg.norm(new.area, axis=1).sum()
    # closed 2-chain: sum A_q = 0 to rounding of n_b terms
    assert np.linalg.norm(new.area.sum(0)) < 1e-13 * amag
    gauss = new.centroid.T @ new.area  # sum_q x_q (x) A_q = V I
    assert np.abs(gauss - new.volume * np.eye(3)).max() < REL * new.volume
    assert new.volume == pytest.approx(np.einsum("ij,ij->", new.centroid, new.area) / 3.0, rel=REL)
    # the enclosed volume follows the grains: the block is about 12^3 spacings of 1 mm
    assert new.volume == pytest.approx(caps.volume, rel=0.02)


def test_refresh_after_a_rigid_motion_equals_alpha_caps_of_the_moved_grains(block):
    x, r = block
    caps = alpha_caps(x, r)
    rot = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    shift = np.array([2.0e-3, -1.0e-3, 0.5e-3])
    x1 = x @ rot.T + shift
    new, ref = refresh_caps(caps, x1, r), alpha_caps(x1, r)
    assert np.array_equal(new.ids, ref.ids)
    amax = np.abs(ref.area).max()
    assert np.abs(new.area - ref.area).max() < REL * amax
    assert np.abs(new.area - caps.area @ rot.T).max() < REL * amax  # area vectors rotate
    size = np.abs(ref.centroid - ref.centroid.mean(0)).max()
    assert np.abs(new.centroid - ref.centroid).max() < REL * size
    assert new.volume == pytest.approx(ref.volume, rel=REL)


def test_refresh_refuses_a_surface_it_cannot_use(block):
    x, r = block
    caps = alpha_caps(x, r)
    with pytest.raises(ValueError, match="facet_apex"):
        refresh_caps(dataclasses.replace(caps, facet_apex=None), x, r)
    with pytest.raises(ValueError, match="outside"):
        refresh_caps(caps, x[: caps.facets.max()], r[: caps.facets.max()])
