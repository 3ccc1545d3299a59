"""A partition subdomain made a realization (dem.partition.probe_subdomain) on a frictionless
FCC lattice, where the answer is closed-form.

The parent is a periodic FCC lattice at uniform overlap (every contact at the delta of the
pressure p, test_probes' closed form); k = 2 cuts it into blocks of 3^3 unit cells (108
grains).  The cut block, every bond still at delta, carries the fraction f = p_cut / p of the
lattice's stress and of its stiffness (the bonds missing along the cut edges,
test_probes._edge_factor).  The SUBC hold at -p I compresses it until its contact stress is
p: all bonds at a common overlap delta' with f (delta' / delta)^(3/2) = 1 (Hertz), so the held
block's stiffness is f (delta' / delta)^(1/2) = f^(2/3) times the lattice's K_lattice =
Z n_s k_n l^2 / 18 at delta.  The test checks the held stress against p and that relation for
the KUBC probes, which fails if the hold does not compress the block to p (K would be f
K_lattice, 4.5 % lower), or if the cut, the data file, the restart of every probe or the probe
assembly misplace grains or forces; and that the SUBC moduli from the same state lie below the
KUBC ones (Hill's order of the two bounds).
"""
import types

import numpy as np
import pytest

from conftest import scene_copy
from dem.engine import rayleigh_time_step
from dem.partition import partition_state, probe_subdomain, subdomain_state
from dem.state import write_state
from test_probes import DENSITY, POISSON, PRESSURE, RADIUS, RESTITUTION, YOUNGS, _bulk_modulus_closed_form, \
    _overlap_for_pressure

CELLS = 6  # unit cells per axis of the periodic parent (864 grains): k = 2 gives 3^3-cell blocks


@pytest.fixture(scope="module")
def probed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("partition_fcc")
    delta, a = _overlap_for_pressure(PRESSURE)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) + 0.25  # no site on a cut face
    cells = np.array([[i, j, k] for i in range(CELLS) for j in range(CELLS) for k in range(CELLS)])
    pos = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3) * a
    n = len(pos)
    state = {"position": pos, "radius": np.full(n, RADIUS), "type": np.ones(n, dtype=int),
             "density": np.full(n, DENSITY), "box": np.array([[0.0, CELLS * a]] * 3),
             "type_youngs_modulus": np.array([YOUNGS]), "type_friction": np.array([0.0])}
    scenes = []
    for name in ("kubc_probe", "subc_probe"):
        scene = scene_copy(name)
        scene["effects"] = ["cundall_damping"]  # frictionless
        scene["equilibrium"]["unbalanced_force_tolerance"] = 1e-4  # a lattice has no rattlers
        scene["numerics"]["probe_strain"] = 2e-5  # secant bias of a Hertz contact 0.35 % (test_probes.PROBE)
        scenes.append(scene)
    dt = rayleigh_time_step(RADIUS, DENSITY, YOUNGS, POISSON, scenes[0]["numerics"]["dt_safety"])
    sub = partition_state(state, 2)[0]
    arrays, attrs = subdomain_state(sub, {"k": 2, "sigma_c_Pa": PRESSURE, "time_step_s": dt})
    path = tmp / "s0.h5"
    write_state(path, arrays, attrs)
    material = types.SimpleNamespace(poisson_ratio=POISSON, restitution=RESTITUTION, density=DENSITY)
    rows = probe_subdomain(path, material, scenes, base={"study": "test"}, progress=lambda *_: None)
    return {"rows": rows, "n": sub.n_grains, "K_lattice": _bulk_modulus_closed_form(delta, a),
            "stress_tolerance": scenes[1]["equilibrium"]["stress_tolerance"]}


def _row(probed, boundary, kind):
    return next(r for r in probed["rows"] if r["boundary"] == boundary and r["modulus_kind"] == kind)


def test_block_is_brought_from_its_cut_stress_to_p(probed):
    assert {(r["boundary"], r["modulus_kind"]) for r in probed["rows"]} == {
        (b, k) for b in ("kubc", "subc") for k in ("secant", "tangent")}
    for row in probed["rows"]:
        assert row["status"] == "settled" and row["n_grains"] == probed["n"] == 4 * 3 ** 3
        assert row["sigma_c_Pa"] == PRESSURE and row["study"] == "test"
        # the cut block reads below p by its missing edge bonds: between the square of the
        # 3-cell edge factor 6/7 of a symmetric block and 1 (measured 0.873)
        assert (6 / 7) ** 2 < row["cut_mean_stress_Pa"] / PRESSURE < 1.0
        # held at p within the SUBC probe scene's stress tolerance (measured 1 + 2e-15)
        assert abs(row["held_stress_ratio"] - 1.0) <= probed["stress_tolerance"]
        assert row["held_stress_ratio"] == row["held_mean_stress_Pa"] / PRESSURE


@pytest.mark.parametrize("kind", ["secant", "tangent"])
def test_held_block_bulk_modulus_is_that_of_its_compressed_bonds(probed, kind):
    """K_block / K_lattice = f^(2/3), f = p_cut / p, within 1.5 % (measured +0.2 %): secant bias
    0.35 % and pre-stress terms of order p/K (0.3 %) are the known differences, and the hold's
    compression is taken as uniform over the bonds; a block probed at its cut stress (no
    compression) would give f, 4.5 % lower, and a half-layer shift of the cap surface ~25 %."""
    row = _row(probed, "kubc", kind)
    factor = (row["cut_mean_stress_Pa"] / PRESSURE) ** (2.0 / 3.0)
    assert row["K_isotropic_probe_Pa"] == pytest.approx(factor * probed["K_lattice"], rel=0.015)
    # the cubic block's K from the assembled stiffness is the isotropic probe's (C11 + 2 C12) / 3
    assert row["K_Pa"] == pytest.approx(row["K_isotropic_probe_Pa"], rel=0.01)


def test_subc_moduli_lie_below_the_kubc_ones(probed):
    """Hill's order from one state: the traction-boundary (lower bound) secant moduli at most the
    displacement-boundary (upper bound) ones.  K: 0.77 against 0.92 K_lattice (the SUBC block's
    surface grains yield to the isotropic increment).  G: the lattice shears affinely under
    either boundary, so the two agree (measured SUBC +0.2 %) and the order holds to the probes'
    accuracy, 1 % (secant bias 0.35 %, the tolerance above)."""
    kubc, subc = _row(probed, "kubc", "secant"), _row(probed, "subc", "secant")
    assert 0.0 < subc["K_Pa"] < kubc["K_Pa"]
    assert 0.0 < subc["G_Pa"] < 1.01 * kubc["G_Pa"]


# --------------------------------------------------------------------------------------
# A random packing the size of the ci study's partition block
# --------------------------------------------------------------------------------------

CI_SUBDOMAINS = 2  # of the k^3 of the ci partition, probed here


@pytest.fixture(scope="module")
def ci_rows(tmp_path_factory, root, eglin):
    """Probe rows of the first subdomains of a partition the size of the ci study's (its
    n_grains, first k and confinement): a periodic parent of sampled grains confined in the
    workflow's periodic scene, cut as dem.partition.run_partition_rule cuts."""
    from dem.config import load_config
    from dem.confine import confine
    from dem.engine import mass_scaling
    from dem.material import sample_grains

    study = load_config(root / "inputs/studies/ci.yaml", "study")
    part, k = study["partition"], study["partition"]["k"][0]
    tmp = tmp_path_factory.mktemp("partition_ci")
    periodic = scene_copy("periodic_confine")
    grains = sample_grains(eglin, np.random.default_rng(study["seed"]), part["n_grains"])
    result = confine(grains, eglin, periodic, part["confinement_Pa"], study["property_bins"], seed=study["seed"],
                     workdir=tmp / "w", restart_path=str(tmp / "parent.restart"), progress=lambda m: None)
    state = dict(result.arrays)
    state["density"], _ = mass_scaling(state["radius"], eglin.density, periodic["numerics"]["mass_scaling_quantile"])
    scenes = [scene_copy("kubc_probe"), scene_copy("subc_probe")]
    rows = []
    for flat, sub in enumerate(partition_state(state, k)[:CI_SUBDOMAINS]):
        arrays, attrs = subdomain_state(sub, {"k": k, "sigma_c_Pa": part["confinement_Pa"],
                                              "time_step_s": result.summary["time_step_s"]})
        write_state(tmp / f"s{flat}.h5", arrays, attrs)
        rows += probe_subdomain(tmp / f"s{flat}.h5", eglin, scenes, base={"subdomain": flat}, progress=lambda *_: None)
    return {"rows": rows, "sigma_c": part["confinement_Pa"], "scenes": scenes}


@pytest.mark.slow
def test_ci_partition_rows_are_held_at_sigma_c_under_kubc_and_subc(ci_rows):
    """Every settled row of both boundaries was probed from a state whose contact mean stress is
    sigma_c within the SUBC probe scene's stress tolerance (the hold's target, the periodic
    cells' stress), though the cut left it well below; rows that did not settle say so and
    carry no moduli."""
    from dem.partition import STATUSES

    tol = ci_rows["scenes"][1]["equilibrium"]["stress_tolerance"]
    rows = ci_rows["rows"]
    assert {r["boundary"] for r in rows if r["status"] == "settled"} == {"kubc", "subc"}
    for row in rows:
        assert row["status"] in STATUSES and row["sigma_c_Pa"] == ci_rows["sigma_c"]
        if row["status"] == "settled":
            assert abs(row["held_stress_ratio"] - 1.0) <= tol
            assert row["held_mean_stress_Pa"] == pytest.approx(row["held_stress_ratio"] * ci_rows["sigma_c"],
                                                                rel=1e-12)
            assert np.isfinite(row["K_Pa"]) and np.isfinite(row["G_Pa"])
            if row["boundary"] == "kubc":  # a prescribed strain on a held, settled state: a stiffness
                assert row["K_Pa"] > 0 and row["G_Pa"] > 0
            # (SUBC tangent moduli of ~100 grains are not resolved: the second half of an
            # isotropic stress probe gave K = -885 MPa on a subdomain whose secant K was 36 MPa)
        else:
            assert np.isnan(row["K_Pa"]) and row["status_detail"]
    # the cut state of a ~100-grain subdomain reads 0.36-0.90 sigma_c: the hold is what brought it up
    cut = [r["cut_mean_stress_Pa"] / ci_rows["sigma_c"] for r in rows]
    assert max(cut) < 1.0 - tol
