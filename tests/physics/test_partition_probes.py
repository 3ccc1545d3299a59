"""A partition subdomain made a realization (dem.partition.probe_subdomain) on a frictionless
FCC lattice, where the answer is closed-form.

The parent is a periodic FCC lattice at uniform overlap (every contact at the delta of the
pressure p, test_probes' closed form); k = 2 cuts it into blocks of 3^3 unit cells (108
grains).  A cut block held by its outer layer is in equilibrium as built (every interior
grain keeps its 12 bonds), so the KUBC hold finds it at once and its response to a probe is
affine.  Every bond is at the same overlap, so the block's pre-stress and its stiffness
carry the same factor relative to the infinite lattice (the bonds missing along the cut
edges, test_probes._edge_factor): K_block / K_lattice = p_held / p, with K_lattice =
Z n_s k_n l^2 / 18.  The test checks that relation, which fails if the cut, the data file,
the hold, the restart of every probe or the probe assembly misplace grains or forces.
"""
import types

import numpy as np
import pytest

from dem.config import load_config
from dem.engine import rayleigh_time_step
from dem.partition import partition_state, probe_subdomain, subdomain_state
from dem.state import write_state
from test_probes import DENSITY, POISSON, PRESSURE, RADIUS, RESTITUTION, YOUNGS, _bulk_modulus_closed_form, \
    _overlap_for_pressure

CELLS = 6  # unit cells per axis of the periodic parent (864 grains): k = 2 gives 3^3-cell blocks


@pytest.fixture(scope="module")
def probed(tmp_path_factory, root):
    tmp = tmp_path_factory.mktemp("partition_fcc")
    delta, a = _overlap_for_pressure(PRESSURE)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) + 0.25  # no site on a cut face
    cells = np.array([[i, j, k] for i in range(CELLS) for j in range(CELLS) for k in range(CELLS)])
    pos = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3) * a
    n = len(pos)
    state = {"position": pos, "radius": np.full(n, RADIUS), "type": np.ones(n, dtype=int),
             "density": np.full(n, DENSITY), "box": np.array([[0.0, CELLS * a]] * 3),
             "type_youngs_modulus": np.array([YOUNGS]), "type_friction": np.array([0.0])}
    scene = load_config(root / "inputs/scenes/kubc_probe.yaml", "scene")
    scene["effects"] = ["cundall_damping"]  # frictionless
    scene["equilibrium"]["unbalanced_force_tolerance"] = 1e-4  # a lattice has no rattlers
    scene["numerics"]["probe_strain"] = 2e-5  # secant bias of a Hertz contact 0.35 % (test_probes.PROBE)
    dt = rayleigh_time_step(RADIUS, DENSITY, YOUNGS, POISSON, scene["numerics"]["dt_safety"])
    sub = partition_state(state, 2)[0]
    arrays, attrs = subdomain_state(sub, {"k": 2, "sigma_c_Pa": PRESSURE, "time_step_s": dt})
    path = tmp / "s0.h5"
    write_state(path, arrays, attrs)
    material = types.SimpleNamespace(poisson_ratio=POISSON, restitution=RESTITUTION, density=DENSITY)
    rows = probe_subdomain(path, material, scene, base={"study": "test"}, progress=lambda *_: None)
    return {"rows": rows, "n": sub.n_grains, "K_lattice": _bulk_modulus_closed_form(delta, a),
            "hold_window": scene["numerics"]["probe_hold_steps"]}


def test_block_is_held_as_cut(probed):
    secant = next(r for r in probed["rows"] if r["modulus_kind"] == "secant")
    assert secant["n_grains"] == probed["n"] == 4 * 3 ** 3
    assert secant["sigma_c_Pa"] == PRESSURE and secant["study"] == "test"
    # the cut block reads below p by its missing edge bonds: between the square of the 3-cell
    # edge factor 6/7 of a symmetric block and 1 (measured 0.873)
    ratio = secant["held_mean_stress_Pa"] / PRESSURE
    assert (6 / 7) ** 2 < ratio < 1.0
    # in equilibrium as built: the force tolerance holds at once and the stress is stationary
    # over the first window (probe_hold_steps), so nothing relaxed
    assert secant["hold_steps"] == probed["hold_window"]


@pytest.mark.parametrize("kind", ["secant", "tangent"])
def test_block_bulk_modulus_carries_the_factor_of_its_pre_stress(probed, kind):
    """K_block / K_lattice = p_held / p within 1.5 % (measured +0.5 % secant, +0.7 % tangent):
    secant bias 0.35 % and pre-stress terms of order p/K (0.3 %) are the known differences; a
    half-layer shift of the cap surface would change the volume and lever arms by ~3/(4c) =
    25 % at c = 3."""
    row = next(r for r in probed["rows"] if r["modulus_kind"] == kind)
    factor = row["held_mean_stress_Pa"] / PRESSURE
    assert row["K_isotropic_probe_Pa"] == pytest.approx(factor * probed["K_lattice"], rel=0.015)
    # the cubic block's K from the assembled stiffness is the isotropic probe's (C11 + 2 C12) / 3
    assert row["K_Pa"] == pytest.approx(row["K_isotropic_probe_Pa"], rel=0.01)

