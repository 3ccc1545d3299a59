"""The HEP stage of the workflow: one function per rule, tables and figures together.

Each step calls the matching ``analysis.calibrate.run_*`` function (which writes the
tables) and then draws its figures into the same folder.  The calibrations read the DEM
ensemble curves of the finite-strain stage (:mod:`analysis.curves` tables): the isotropic
ensemble curve, the CTC curves, and the per-realization isotropic curves; their strains are
measured from the confined state, which the HEP element reaches first on its own virgin
curve (``reference_mean_stress_Pa``).
"""
from __future__ import annotations

from pathlib import Path

from analysis import calibrate, figures_hep


def library_step(library_yaml, settings: dict, out_dir) -> None:
    """Single-element curves of the library fit (dissertation Figs 6.2-6.8)."""
    paths = calibrate.run_library_curves(library_yaml, settings, out_dir)
    figures_hep.isotropic_figure(paths["isotropic"], Path(out_dir) / "library_isotropic.png",
                                 title="HEP library fit (DSOIL3): isotropic compression with unload-reload")
    figures_hep.ctc_figures(paths["ctc"], out_dir, prefix="library_ctc")


def bulk_step(curves_csv, library_yaml, settings: dict, out_dir) -> None:
    """Bulk SOGA on the isotropic ensemble curve: pairwise sweeps with contours (Figs
    6.9-6.13), then all nine (Table 6.2)."""
    paths = calibrate.run_bulk_calibration(curves_csv, library_yaml, settings, out_dir)
    figures_hep.isotropic_figure(paths["fit"], Path(out_dir) / "bulk_fit.png",
                                 title="Bulk calibration: DEM ensemble curve, library and fitted HEP")
    figures_hep.sweep_figures(paths["sweeps"], out_dir, optima=paths["sweep_optima"])
    figures_hep.ga_history_figure(paths["history"], Path(out_dir) / "bulk_ga_history.png")


def deviatoric_step(curves_csv, bulk_dir, settings: dict, out_dir) -> None:
    """Deviatoric SOGA per confinement (Table 6.3)."""
    paths = calibrate.run_deviatoric_calibration(curves_csv,
                                                 Path(bulk_dir) / "bulk_params.yaml", settings, out_dir)
    figures_hep.ctc_figures(paths["fit"], out_dir, prefix="deviatoric_fit")


def moga_step(curves_csv, bulk_dir, settings: dict, out_dir) -> None:
    """NSGA-II over all confinements: Pareto front and the compromise fit."""
    paths = calibrate.run_moga_calibration(curves_csv,
                                           Path(bulk_dir) / "bulk_params.yaml", settings, out_dir)
    figures_hep.pareto_figure(paths["front"], Path(out_dir) / "moga_pareto_front.png")


def realization_step(curves_csv, bulk_dir, settings: dict, out_dir) -> None:
    """Per-realization bulk calibration: parameter histograms with Weibull fits (Figs 6.14-6.22)."""
    paths = calibrate.run_realization_calibration(curves_csv,
                                                  Path(bulk_dir) / "bulk_params.yaml", settings, out_dir)
    figures_hep.parameter_histograms(paths["params"], out_dir)

