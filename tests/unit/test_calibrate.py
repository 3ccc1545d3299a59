"""Unit tests of analysis.calibrate: loss definition, recovery of known constants, NSGA-II."""

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis import calibrate as cal
from analysis import hep


@pytest.fixture(scope="module")
def lib(hep_library):
    return hep_library


@pytest.fixture(scope="module")
def truth(hep_demo_params):
    # demo-like truth: Region 1 of positive width, exponents 4.9 and 6.25, void closure at 600 MPa
    return hep_demo_params


@pytest.fixture(scope="module")
def iso_curve(truth):
    # to 800 MPa: the curve crosses mu1, mu2 and mu_c, so it constrains all nine bulk constants
    return cal.synthetic_curves(truth, "isotropic", final_pressure_Pa=800e6, points_per_leg=30)


def _start(truth):
    factors = dict(K_0=1.2, P_1=0.85, K_1=1.15, mu_2=0.9, P_2=1.1, K_2=0.85, mu_c=1.05, P_c=0.9, K_c=1.2)
    return truth.replace(**{f: getattr(truth, f) * k for f, k in factors.items()})


def _bounds(truth, width=0.3):
    return {nm: [(1 - width) * getattr(truth, hep.SOURCE_NAMES[nm]), (1 + width) * getattr(truth, hep.SOURCE_NAMES[nm])]
            for nm in hep.BULK_NAMES}


def test_loss_is_relative_l2(truth, iso_curve):
    assert float(cal.isotropic_loss(truth, iso_curve)) == pytest.approx(0.0, abs=1e-14)
    scaled = iso_curve.assign(mean_stress_Pa=1.1 * iso_curve["mean_stress_Pa"])
    # ||y - 1.1 y|| / ||1.1 y|| = 0.1/1.1 exactly, up to round-off
    assert float(cal.isotropic_loss(truth, scaled)) == pytest.approx(0.1 / 1.1, rel=1e-12)


def test_ctc_loss_per_confinement(truth):
    curves = cal.synthetic_curves(truth, "ctc", confinements_Pa=(5e6, 50e6), n_axial=11, max_axial_strain=0.05)
    L = cal.ctc_loss(truth, curves)
    assert L.shape == (2,)
    np.testing.assert_allclose(L, 0.0, atol=1e-9)       # the driver tolerance leaves ~1e-12
    off = curves.assign(q_Pa=np.where(curves["confinement_Pa"] == 5e6, 0.5 * curves["q_Pa"], curves["q_Pa"]))
    L2 = cal.ctc_loss(truth, off)
    assert L2[0] == pytest.approx(1.0, rel=1e-6) and L2[1] == pytest.approx(0.0, abs=1e-9)


def test_bad_curve_columns(truth):
    with pytest.raises(ValueError, match="mean_stress_Pa"):
        cal.isotropic_loss(truth, pd.DataFrame({"volumetric_strain": [0.0, 0.1]}))
    with pytest.raises(ValueError, match="kind"):
        cal.synthetic_curves(truth, "shear")


def test_recovery_of_all_nine_bulk_constants(truth, iso_curve):
    res = cal.calibrate_bulk(iso_curve, _start(truth), dict(pop_size=32, n_gen=25, seed=1, bounds=_bounds(truth)))
    assert res["loss"] < res["loss_start"]
    for nm in hep.BULK_NAMES:
        f = hep.SOURCE_NAMES[nm]
        # required by the issue: within 2 % on every constrained constant (all nine here)
        assert getattr(res["params"], f) == pytest.approx(getattr(truth, f), rel=0.02), nm
    assert res["n_nonfinite"] == 0
    h = res["history"]
    assert np.all(np.diff(h["best_loss"].to_numpy()) <= 1e-15)        # elitist GA: best never worsens


def test_infeasible_sets_get_finite_penalty(truth, iso_curve):
    names = ["USUB2", "USUBC"]
    lo, hi = np.array([0.1, 0.1]), np.array([0.5, 0.5])
    obj = cal._Objective(truth, names, lo, hi, "isotropic", iso_curve, 1)
    F = obj(np.array([[1.0, 0.0], [0.25, 0.5]]))       # mu2 = 0.5 > mu_c = 0.1 is inadmissible
    assert np.all(np.isfinite(F))
    assert F[0, 0] > cal.PENALTY and F[1, 0] < cal.PENALTY


def test_pair_sweep_minimum_at_truth(truth, iso_curve):
    s = dict(sweep_points=11, sweep_ga=False, bounds={"PSUB2": [100e6, 200e6], "PSUBC": [500e6, 700e6]})
    sw = cal.parameter_sweep(iso_curve, truth, ("PSUB2", "PSUBC"), s)
    g = sw["grid"]
    assert len(g) == 121
    best = g.loc[g["loss"].idxmin()]
    # the 11-point grid contains the truth (150, 600 MPa) exactly; loss 0 there
    assert best["x"] == pytest.approx(150e6) and best["y"] == pytest.approx(600e6)
    assert best["loss"] == pytest.approx(0.0, abs=1e-12)


def test_is_non_dominated_and_compromise_rule():
    F = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5], [0.6, 0.6], [0.2, 0.9]])
    np.testing.assert_array_equal(cal.is_non_dominated(F), [True, True, True, False, True])
    # normalized distances: (0,1)->1, (1,0)->1, (.5,.5)->.707, (.2,.9)->.922
    assert cal.compromise_index(F[cal.is_non_dominated(F)]) == 2


def _dominates(a, b):
    """a dominates b (minimization), written out here rather than taken from the module."""
    return bool(np.all(a <= b) and np.any(a < b))


def test_nsga2_front_lies_on_the_analytic_pareto_set(lib):
    """Two confinements made with different Poisson's ratios (0.20 at 5 MPa, 0.35 at 200 MPa),
    one free parameter (VCURL): f_5MPa vanishes at 0.20 and grows on both sides, f_200MPa
    vanishes at 0.35 and grows on both sides (checked on a brute-force grid below), so the
    Pareto set is exactly the interval [0.20, 0.35] and the front is the grid's curve over it."""
    nu_a, nu_b, c_a, c_b = 0.20, 0.35, 5e6, 200e6
    kw = dict(n_axial=11, max_axial_strain=0.06)
    curves = pd.concat([cal.synthetic_curves(lib.replace(nu_load=nu_a), "ctc", confinements_Pa=(c_a,), **kw),
                        cal.synthetic_curves(lib.replace(nu_load=nu_b), "ctc", confinements_Pa=(c_b,), **kw)],
                       ignore_index=True)
    lo, hi = 0.10, 0.40
    # brute force: both objectives on a fine grid, unimodal with minima at nu_a and nu_b
    nu = np.linspace(lo, hi, 61)
    L = cal.ctc_loss(hep.stack_params(lib, {"VCURL": nu}), curves)       # (2, 61)
    assert np.all(np.diff(L[0][nu <= nu_a]) < 0) and np.all(np.diff(L[0][nu >= nu_a]) > 0)
    assert np.all(np.diff(L[1][nu <= nu_b]) < 0) and np.all(np.diff(L[1][nu >= nu_b]) > 0)
    in_set = (nu >= nu_a - 1e-12) & (nu <= nu_b + 1e-12)
    brute = np.array([not any(_dominates(L[:, j], L[:, i]) for j in range(nu.size)) for i in range(nu.size)])
    np.testing.assert_array_equal(brute, in_set)

    res = cal.calibrate_moga(curves, lib, dict(moga_pop_size=16, moga_n_gen=10, seed=0, parameters=["VCURL"],
                                               bounds={"VCURL": [lo, hi]}))
    front = res["front"]
    v = front["VCURL"].to_numpy()
    F = front[[f"f_{c_a:.6g}", f"f_{c_b:.6g}"]].to_numpy()
    # the reported objectives are the losses of the reported parameters (recomputed here)
    np.testing.assert_allclose(F.T, cal.ctc_loss(hep.stack_params(lib, {"VCURL": v}), curves), rtol=1e-12)
    # every member in the Pareto set: a member outside it is dominated by any member between it
    # and the nearer end, so it survives only while the population holds none there; 0.005
    # (1/60 of the search range) is the spacing 16 members leave near the ends after 10
    # generations of crowding-distance selection
    assert np.all((v >= nu_a - 0.005) & (v <= nu_b + 0.005)), v
    # crowding distance keeps the extremes: the front spans most of the set
    assert v.max() - v.min() > 0.8 * (nu_b - nu_a)
    assert front["is_compromise"].sum() == 1


def test_deviatoric_soga_recovers_generating_constants(lib):
    """CTC curve at 50 MPa made with nu = 0.25 and A = 300 MPa (B0, Y0 of the library), taken
    to 15 % axial strain so it reaches the failure surface: the plateau is
    q = A (1 - exp(B0 p)), p = 50 MPa + q/3, i.e. 100.60 MPa by hand
    (300 (1 - exp(-4.89e-9 * 83.53e6)) = 300 (1 - 0.66466)); the elastic slope fixes nu.
    The GA, started from the library (nu 0.327, A 410 MPa), must find both back."""
    truth = lib.replace(A=300e6, nu_load=0.25)
    curves = cal.synthetic_curves(truth, "ctc", confinements_Pa=(50e6,), n_axial=31, max_axial_strain=0.15)
    # the curve really reaches the plateau computed by hand (round-off of the 5-digit hand value)
    assert curves["q_Pa"].iloc[-1] == pytest.approx(100.60e6, rel=1e-4)
    bounds = {"VCURL": [0.1, 0.4], "ASUB1_YIELD": [150e6, 600e6]}
    tab = cal.calibrate_deviatoric(curves, lib, dict(pop_size=12, n_gen=10, seed=0, bounds=bounds,
                                                     parameters=["VCURL", "ASUB1_YIELD"]))
    assert float(cal.ctc_loss(lib, curves)[0]) > 0.2          # the start is far from the data
    # A sets the plateau alone (relative error of q there = that of A); nu sets the elastic
    # slope 3G with d ln G / d nu = -2/(1-2nu) - 1/(1+nu) = -4.8 at 0.25, so 3 % on nu is 3.6 %
    # on the slope: a fit at relative L2 below 0.03 leaves neither more than about 3 % off
    assert tab["loss"].iloc[0] < 0.03
    assert tab["VCURL"].iloc[0] == pytest.approx(0.25, rel=0.03)
    assert tab["ASUB1_YIELD"].iloc[0] == pytest.approx(300e6, rel=0.03)


def test_per_realization_calibration_and_csv(truth, tmp_path):
    curves = cal.synthetic_curves(truth, "isotropic", final_pressure_Pa=800e6, points_per_leg=15,
                                  n_realizations=2, scatter=0.05, seed=4)
    tab = cal.calibrate_realizations(curves, truth, dict(realization_pop_size=16, realization_n_gen=8, polish_starts=3,
                                                         bounds=_bounds(truth, 0.3), seed=0))
    assert list(tab["realization"]) == [0, 1]
    assert np.all(tab["loss"] < 1e-6)      # polish reaches the generating constants
    path = cal.write_realization_csv(tab, tmp_path / "r.csv")
    back = pd.read_csv(path)
    assert len(back) == 2 and "ASUBC_Pa" in back.columns and "USUBC" in back.columns


def test_run_bulk_calibration_outputs(truth, iso_curve, tmp_path):
    lib_path = hep.save_params(_start(truth), tmp_path / "start.yaml")
    s = dict(pop_size=12, n_gen=3, seed=0, bounds=_bounds(truth), sweep_points=4, sweep_pop_size=6, sweep_n_gen=2,
             polish=False)
    paths = cal.run_bulk_calibration(iso_curve, lib_path, s, tmp_path / "out")
    assert all(Path(p).exists() for p in paths.values())
    fitted = hep.load_params(paths["params"])
    assert float(cal.isotropic_loss(fitted, iso_curve)) <= float(cal.isotropic_loss(_start(truth), iso_curve))
    table = pd.read_csv(paths["table"])
    assert list(table["name"]) == list(hep.BULK_NAMES)
    assert len(pd.read_csv(paths["sweeps"])) == 5 * 16


def test_figures_label_axes_with_units(truth, iso_curve, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from analysis import figures_hep as fh

    figs = [fh.plot_isotropic(iso_curve)]
    ctc = cal.synthetic_curves(truth, "ctc", confinements_Pa=(5e6, 50e6), n_axial=6, max_axial_strain=0.03)
    figs.append(fh.plot_ctc(ctc, 5e6))
    sw = cal.parameter_sweep(iso_curve, truth, ("PSUB2", "PSUBC"), dict(sweep_points=5, sweep_ga=False))
    figs.append(fh.plot_sweep(sw["grid"], "PSUB2", "PSUBC"))
    front = pd.DataFrame({"VCURL": [0.2, 0.3], "f_5e+06": [0.1, 0.2], "f_5e+07": [0.2, 0.1], "is_compromise": [True, False]})
    figs.append(fh.plot_pareto_front(front))
    table = pd.DataFrame({"realization": range(5), "ASUBC_Pa": [1.0e10, 1.2e10, 1.1e10, 0.9e10, 1.05e10]})
    figs.append(fh.plot_parameter_histogram(table, "ASUBC"))
    for fig in figs:
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>":
                continue
            # one unit style across the report: "quantity (unit)", as the other figure modules
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert label.endswith(")") and "(" in label and "[" not in label, label
    # the isotropic figure draws the curve it was given: strain in %, stress in MPa
    (curve_line,) = [ln for ln in figs[0].axes[0].get_lines() if ln.get_label() == "curve"]
    x, y = curve_line.get_data()
    np.testing.assert_allclose(x, 100 * iso_curve["volumetric_strain"], rtol=1e-15)
    np.testing.assert_allclose(y, 1e-6 * iso_curve["mean_stress_Pa"], rtol=1e-15)
    # pressures are shown in MPa: the sweep's x axis spans the bounds divided by 1e6
    lo, hi = cal.default_bounds(truth, ["PSUB2"])["PSUB2"]
    assert figs[2].axes[0].get_xlim() == pytest.approx((lo / 1e6, hi / 1e6))
    p = fh.save_figure(figs[0], tmp_path / "iso.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovery_with_default_library_bounds(truth, iso_curve, seed):
    # default settings (pop 60, 100 generations, polish) and the wide default bounds
    # (factor 4 around the start): all nine constants back within 2 % for several seeds
    res = cal.calibrate_bulk(iso_curve, _start(truth), dict(seed=seed))
    for nm in hep.BULK_NAMES:
        f = hep.SOURCE_NAMES[nm]
        assert getattr(res["params"], f) == pytest.approx(getattr(truth, f), rel=0.02), nm


# ------------------------------------------------------------------ reference state (DEM curves)

def _rereferenced(curve, params, p_ref):
    """The part of an HEP-made isotropic loading curve above p_ref, with its strains counted
    from the state at p_ref (1 - V/V_ref), as a DEM curve confined at p_ref counts them."""
    mu_ref = float(hep.invert_loading(params, p_ref))
    ev = curve["volumetric_strain"].to_numpy(float)
    keep = (ev / (1 - ev) >= mu_ref) & (np.maximum.accumulate(ev) == ev)
    ev_ref = mu_ref / (1 + mu_ref)
    rel = 1.0 - (1.0 - ev[keep]) / (1.0 - ev_ref)
    return pd.DataFrame({"volumetric_strain": np.concatenate(([0.0], rel)),
                         "mean_stress_Pa": np.concatenate(([p_ref], curve["mean_stress_Pa"].to_numpy(float)[keep])),
                         "reference_mean_stress_Pa": p_ref})


def test_reference_state_composes_densities(truth):
    """rho/rho0 = (rho/rho_ref)(rho_ref/rho0): the HEP pressure of a strain counted from the
    state at p_ref equals that of the total strain counted from rho0 (round-off)."""
    p_ref = 5e6
    mu_rel = np.linspace(0.0, 0.2, 41)
    total = hep.compression_from_reference(truth, mu_rel, p_ref)
    mu_ref = float(hep.invert_loading(truth, p_ref))
    assert total[0] == pytest.approx(mu_ref, rel=1e-14)
    P_rel, _ = hep.isotropic_response(truth, mu_rel, reference_pressure_Pa=p_ref)
    P_tot, _ = hep.isotropic_response(truth, np.concatenate(([0.0], total)))
    np.testing.assert_allclose(P_rel, P_tot[1:], rtol=1e-12)
    assert P_rel[0] == pytest.approx(p_ref, rel=1e-12)
    with pytest.raises(ValueError, match="reference_pressure_Pa"):
        hep.compression_from_reference(truth, mu_rel, -1.0)


def test_loss_of_a_curve_counted_from_a_confined_state(truth, iso_curve):
    """A curve cut at 5 MPa and counted from there has zero loss for the parameters that made
    it only when the reference state is honoured; read from rho0 instead, the loss is large."""
    curve = _rereferenced(iso_curve, truth, 5e6)
    assert float(cal.isotropic_loss(truth, curve)) == pytest.approx(0.0, abs=1e-12)
    as_if_from_rho0 = curve.drop(columns="reference_mean_stress_Pa")
    assert float(cal.isotropic_loss(truth, as_if_from_rho0)) > 0.05
    # batched evaluation: one reference compression per member, same losses as one by one
    batch = hep.stack_params(truth, {"ASUBC": np.array([1.0, 1.2]) * truth.K_c})
    members = [truth.replace(K_c=truth.K_c * f) for f in (1.0, 1.2)]
    np.testing.assert_allclose(cal.isotropic_loss(batch, curve),
                               [float(cal.isotropic_loss(m, curve)) for m in members], rtol=1e-12)
    with pytest.raises(ValueError, match="reference_mean_stress_Pa"):
        cal.isotropic_loss(truth, curve.assign(reference_mean_stress_Pa=np.linspace(1e6, 2e6, len(curve))))


def test_bulk_fit_from_a_confined_state(truth):
    """The GA plus polish, started off the truth, fits a curve counted from 5 MPa back to
    within round-off of the data (the constants below 5 MPa are constrained only through the
    reference compression, so the test asserts the fit, not each constant)."""
    curve = _rereferenced(cal.synthetic_curves(truth, "isotropic", final_pressure_Pa=800e6, points_per_leg=30),
                          truth, 5e6)
    start = _start(truth)
    res = cal.calibrate_bulk(curve, start, dict(pop_size=30, n_gen=30, seed=3, bounds=_bounds(truth)))
    assert res["loss_start"] > 0.05
    assert res["loss"] < 1e-3 * res["loss_start"]


def test_reference_state_with_the_energy_term(truth):
    """With the energy term on, the element reaches the reference state along its virgin curve
    in 200 equal steps (the internal energy gathered there feeds the energy pressure): the same
    as an explicit path from rho0 through those 200 steps, to round-off."""
    p = truth.replace(energy=True)
    p_ref = 20e6
    mu_rel = np.linspace(0.0, 0.1, 21)
    P_rel, _ = hep.isotropic_response(p, mu_rel, reference_pressure_Pa=p_ref)
    mu_ref = float(hep.invert_loading(p, p_ref))
    prefix = np.linspace(0.0, 1.0, 201) * mu_ref
    total = np.concatenate((prefix, hep.compression_from_reference(p, mu_rel, p_ref)[1:]))
    P_tot, _ = hep.isotropic_response(p, total)
    np.testing.assert_allclose(P_rel[1:], P_tot[201:], rtol=1e-10)
    # and the energy pressure is switched on: it differs from the energy-free response
    assert np.max(np.abs(P_rel - hep.isotropic_response(truth, mu_rel, reference_pressure_Pa=p_ref)[0])) > 0


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs CPU affinity (Linux)")
def test_worker_count_follows_the_cores_the_job_was_given():
    """n_workers 0 means the cores this process may use (a SLURM job's CPUs), not the node's."""
    assert cal.worker_count({"n_workers": 3}) == 3
    allowed = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(allowed)})  # as srun --cpus-per-task=1 binds a job
        assert cal.worker_count({"n_workers": 0}) == 1
    finally:
        os.sched_setaffinity(0, allowed)
    assert cal.worker_count({"n_workers": 0}) == len(allowed)
