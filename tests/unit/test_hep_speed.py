"""The fast HEP single-element driver against the implementation it replaced, and the
batched and side-by-side evaluations of the calibration against one-at-a-time ones.

REFERENCE holds p and q (Pa) of the driver before the speed-up (per-trial unloading curves,
no cached constants; commit 51b2f25), on paths that visit every branch: CTC at 5 and
20 MPa (virgin compaction, yield plateau), CTC unloaded and reloaded axially at constant
lateral stress (unloading branch inside the stress solve), uniaxial strain loaded, unloaded
and reloaded (strain-driven, non-isotropic: the reload chord).  The speed-up reorders no
arithmetic, so the values agree to the last bit here; the tolerance is what a change of
floating-point order may move: the lateral-stress solve stops anywhere within its
tolerance (tol_Pa = 1e-3 Pa plus 1e-10 of the target), so stresses may move by a few 1e-3 Pa
per step, far below 0.01 Pa over these paths, and relatively by round-off (1e-12).
"""
import numpy as np
import pandas as pd
import pytest

from analysis import calibrate as cal
from analysis import hep
from conftest import ROOT

#: stress-solve tolerance band (Pa) and round-off (relative), see the module docstring
ATOL_PA, RTOL = 1e-2, 1e-12
EA = np.linspace(0.0, 0.08, 41)
EVERY = slice(0, None, 6)

REFERENCE = {
    "soft_yield_ctc_unload": {
        "p": [1831096.1678009715, 9155480.839005036, 12429965.495336086, 15177254.37748743, 17928613.454742167, 20000000.001861934, 22668824.369135484, 23785572.231678847, 22824003.70819531, 20787260.859366905, 18772488.93923096, 18773250.777989924, 20788569.8760884, 22824675.614915177, 23785572.230932657, 23785572.231750056],
        "q": [4.939083809870394e-10, 0.0, 0.0, 0.0, 0.0, 0.001177236437809335, 8006473.107406341, 11356716.689213458, 8472011.12458282, 2361782.5854636957, 3682533.1742235944, 3680247.666028615, 2365709.628262695, 8474026.844745498, 11356716.688935231, 11356716.689240009],
    },
    "stiff_shear_uniaxial": {
        "p": [0.0, 13942480.38419422, 22081679.616566673, 31165337.110441566, 43118698.1915889, 16263302.762590535, 0.0, 0.0, 7760412.065037447, 27903558.13548969, 49178341.625630476, 75558224.5949617, 128178309.16320868, 217540437.20646277],
        "q": [0.0, 3110994.134382947, 4670150.75266717, 6300050.808323208, 8276729.695365362, 6260647.869477371, 0.0, 0.0, 716369.9429999236, 4289912.053803116, 7844431.83214768, 11800184.29325056, 18972256.39279172, 30883936.759641767],
    },
    "demo_truth_ctc_5MPa": {
        "p": [249999.99999995026, 1750000.0000000072, 3249999.9999998864, 4750000.000000121, 7210879.148073168, 10464528.617575629, 11727767.323591253, 13002508.904561477, 14114657.703799523, 14114657.706429362, 14114657.706733214],
        "q": [0.0, 0.0, 0.0, 0.0, 6632637.444219224, 16393585.852726823, 20183301.970774144, 24007526.713684257, 27343973.111399177, 27343973.116320133, 27343973.116888702],
    },
    "dsoil3_ctc_20MPa": {
        "p": [893398.9137782041, 6267628.323683781, 11884050.713971639, 18641482.761644084, 20553347.068743054, 21418792.19629412, 22330321.556450818, 23292276.96107767, 24309375.60181048, 25386740.197592635, 26529931.631626174],
        "q": [2.469541904935197e-10, 0.0, 3.951267047896315e-09, 0.0, 1660041.2062293403, 4256376.588882297, 6990964.66935271, 9876830.883233238, 12928126.805431679, 16160220.592778264, 19589794.89487888],
    },
}
#: ctc_loss of the four sets as one batch against q = 1 MPa + 100 MPa x axial strain at 5 and
#: 20 MPa: (confinement, member) in row-major order
REFERENCE_CTC_LOSS = [2.9350093922015725, 2.9350093922015725, 0.4972895501007233, 0.9706347830445339, 1.6576748390328442, 1.6576748390328442, 0.9294604102636334, 0.2611306610120242]


@pytest.fixture(scope="module")
def sets():
    lib = hep.load_params(ROOT / "inputs/hep/dsoil3.yaml")
    truth = lib.replace(K_0=800e6, P_1=10e6, K_1=300e6, mu_2=0.2, P_2=150e6, K_2=2500e6, mu_c=0.3, P_c=600e6,
                        K_c=15000e6)
    return {"dsoil3": lib, "demo_truth": truth,
            "soft_yield": truth.replace(A=30e6, B_0=-2e-8, nu_load=0.2, G_max=2e8),
            "stiff_shear": truth.replace(A=400e6, B_0=-4.89e-9, nu_load=0.45, G_max=5e9)}


def ctc_unload_path(p, confinement):
    """CTC to 4 % axial strain, back to 1 %, up to 6 %, lateral stress held at ``confinement``."""
    up = np.linspace(0.0, 0.04, 11)
    e = np.concatenate([up, np.linspace(0.04, 0.01, 13)[1:], np.linspace(0.01, 0.06, 21)[1:]])
    c = hep.ctc_path(p, confinement, up)
    tc = c.reference_index + 1
    lam_end = c.stretch[tc - 1, 0]
    stretch = np.empty((tc + e.size, 3))
    stretch[:tc] = c.stretch[:tc]
    stretch[tc:, 0] = (1 - e) * lam_end
    stretch[tc:, 1:] = lam_end
    ctrl = np.ones((tc + e.size, 3), bool)
    ctrl[tc:, 1:] = False
    stress = np.zeros((tc + e.size, 3))
    stress[tc:, 1:] = confinement
    return hep.LoadPath(ctrl, stretch, stress, reference_index=tc - 1)


def uniaxial_path():
    """Uniaxial strain to 12 %, back to 5 %, on to 20 % (lateral stretches 1)."""
    e = np.concatenate([np.linspace(0, 0.12, 25), np.linspace(0.12, 0.05, 15)[1:], np.linspace(0.05, 0.2, 31)[1:]])
    stretch = np.ones((e.size, 3))
    stretch[:, 0] = 1 - e
    return hep.LoadPath(np.ones((e.size, 3), bool), stretch, np.zeros((e.size, 3)))


@pytest.mark.parametrize("case", sorted(REFERENCE))
def test_driver_matches_the_implementation_it_replaced(sets, case):
    if case == "soft_yield_ctc_unload":
        out, pick = hep.single_element(sets["soft_yield"], ctc_unload_path(sets["soft_yield"], 20e6)), slice(0, None, 4)
    elif case == "stiff_shear_uniaxial":
        out, pick = hep.single_element(sets["stiff_shear"], uniaxial_path()), slice(0, None, 5)
    else:
        name, conf = {"demo_truth_ctc_5MPa": ("demo_truth", 5e6), "dsoil3_ctc_20MPa": ("dsoil3", 20e6)}[case]
        out, pick = hep.single_element(sets[name], hep.ctc_path(sets[name], conf, EA)), EVERY
    for key in ("p", "q"):
        np.testing.assert_allclose(out[key][pick], REFERENCE[case][key], rtol=RTOL, atol=ATOL_PA, err_msg=key)


def test_unloaded_ctc_holds_its_lateral_stress_and_returns_to_the_yield_surface(sets):
    """Checks by hand: lateral stress = confinement on every axial step (within the solve
    tolerance), p = confinement + q/3 there, and on the plateau q = Y(p) = A - C exp(B0 p)."""
    p = sets["soft_yield"]
    out = hep.single_element(p, ctc_unload_path(p, 20e6))
    axial = slice(21, None)
    assert out["converged"].all()
    solve_tol = 1e-3 + 1e-10 * 20e6   # the driver's lateral-stress tolerance (Pa)
    np.testing.assert_allclose(out["stress"][axial, 1:], 20e6, rtol=0, atol=solve_tol)
    # p = (sigma_a + 2 sigma_r)/3 = sigma_r + (sigma_a - sigma_r)/3, sigma_r within the solve
    # tolerance; q = |sigma_a - sigma_r| (the axial unloading goes past the isotropic state)
    dev = out["stress"][axial, 0] - out["stress"][axial, 1]
    np.testing.assert_allclose(out["p"][axial], 20e6 + dev / 3.0, rtol=0, atol=solve_tol)
    np.testing.assert_allclose(out["q"][axial], np.abs(dev), rtol=1e-12, atol=1e-6)
    top = np.argmax(out["q"])
    y = p.A - p.C * np.exp(p.B_0 * out["p"][top])
    assert out["q"][top] == pytest.approx(y, rel=1e-9)   # radial return lands on the surface
    assert dev.min() < 0 < dev.max()                        # unloaded past isotropy and reloaded


def test_confinements_as_one_batch_equal_one_call_each(sets):
    names = ["A", "B_0", "nu_load", "G_max"]
    batch = hep.stack_params(sets["demo_truth"], {n: np.array([float(getattr(s, n)) for s in sets.values()])
                                                  for n in names})
    groups = [(c, EA, None) for c in (5e6, 20e6)]
    together = cal.ctc_responses(batch, groups)
    for (c, ea, _), out in zip(groups, together):
        alone = hep.single_element(batch, hep.ctc_path(batch, c, ea))
        for key in ("q", "p", "stretch", "converged"):
            np.testing.assert_array_equal(out[key], alone[key], err_msg=f"{key} at {c:g} Pa")
    curves = pd.concat([pd.DataFrame({"confinement_Pa": c, "axial_strain": EA, "q_Pa": 1e6 + 1e8 * EA})
                        for c in (5e6, 20e6)], ignore_index=True)
    np.testing.assert_allclose(np.ravel(cal.ctc_loss(batch, curves)), REFERENCE_CTC_LOSS, rtol=1e-12)


def test_side_by_side_deviatoric_gas_find_what_each_finds_alone(sets, tmp_path):
    """On one worker the deviatoric GAs of the confinements advance side by side (one batch per
    generation); with a pool of two each runs on its own.  Same best members, same losses."""
    lib, truth = sets["dsoil3"], sets["soft_yield"]
    ea = EA[::4]   # 11 points: the equality does not depend on the curve length
    curves = pd.concat([pd.DataFrame({"confinement_Pa": c, "axial_strain": ea,
                                      "q_Pa": hep.single_element(truth, hep.ctc_path(truth, c, ea))["q"][-ea.size:]})
                        for c in (5e6, 20e6)], ignore_index=True)
    settings = {"pop_size": 6, "n_gen": 3, "seed": 4}
    hep.save_params(lib, tmp_path / "bulk.yaml")
    tables = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        cal.run_deviatoric_calibration(curves, tmp_path / "bulk.yaml", {**settings, "n_workers": workers}, out)
        tables.append(pd.read_csv(out / "deviatoric_soga.csv"))
    pd.testing.assert_frame_equal(tables[0], tables[1], check_exact=True)


def test_one_progress_line_per_generation(sets, capsys):
    """Each GA generation prints generation, evaluations, best loss and seconds per generation;
    the numbers are those of the run's history."""
    truth = sets["demo_truth"]
    mu = np.linspace(0.0, 0.2, 21)
    curve = pd.DataFrame({"volumetric_strain": mu / (1.0 + mu),
                          "mean_stress_Pa": hep.isotropic_response(truth, mu)[0]})
    res = cal.calibrate_bulk(curve, sets["dsoil3"], {"pop_size": 6, "n_gen": 4, "seed": 2, "polish": False},
                             label="bulk test")
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("[hep bulk test]")]
    assert len(lines) == len(res["history"]) == 4
    for line, (_, row) in zip(lines, res["history"].iterrows()):
        assert f"generation {int(row.generation)}: {int(row.n_eval)} evaluations, best loss {row.best_loss:.4e}," in line
        assert float(line.split(", ")[-1].split()[0]) >= 0.0 and line.endswith("s/generation")
