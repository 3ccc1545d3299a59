"""The finite-strain stage's ensemble tables and figures (rule entry points).

Ensemble curves (mean and spread on a common strain grid, :mod:`analysis.curves`) of the
isotropic and CTC paths, one pair of tables (mean, per realization) per scene and size, and
per confinement for CTC, in the curve format :mod:`analysis.calibrate` reads; and the energy
books of one audited run per path.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis import curves, energy
from analysis.figures import _figure, save_figure


def isotropic_curve_tables(history_paths, mean_path, per_path, figure_path, title: str) -> pd.DataFrame:
    """Ensemble isotropic loading curve of one scene and size; returns the mean table."""
    mean, per = curves.isotropic_ensemble([pd.read_csv(p) for p in history_paths])
    curves.write_ensemble_tables(mean, per, mean_path, per_path)
    fig = curves.plot_ensemble_curve(mean, "volumetric_strain", "mean_stress_Pa", per_realization=per, scale=1e-6,
                                     xlabel="volumetric strain 1 - V/V0 (-)", ylabel="mean stress (MPa)")
    fig.axes[0].set_title(title)
    save_figure(fig, figure_path)
    return mean


def ctc_curve_tables(history_paths_by_confinement: dict, mean_path, per_path, figure_path, title: str) -> pd.DataFrame:
    """Ensemble CTC curves of one scene and size, all confinements in one table pair."""
    means, pers = [], []
    fig = _figure(None, (6.0, 4.5))
    ax = fig.add_subplot(111)
    for sigma_c, paths in sorted(history_paths_by_confinement.items()):
        mean, per = curves.ctc_ensemble([pd.read_csv(p) for p in paths], sigma_c)
        means.append(mean)
        pers.append(per)
        curves.plot_ensemble_curve(mean, "axial_strain", "q_Pa", ax=ax, scale=1e-6, label=f"{sigma_c / 1e6:g} MPa",
                                   xlabel="axial strain 1 - L/L_conf (-)", ylabel="q (MPa)")
    ax.set_title(title)
    ax.legend()
    curves.write_ensemble_tables(pd.concat(means, ignore_index=True), pd.concat(pers, ignore_index=True),
                                 mean_path, per_path)
    save_figure(fig, figure_path)
    return pd.concat(means, ignore_index=True)


def energy_outputs(isotropic_history, ctc_history, out_dir, crushing_history=None) -> list[Path]:
    """Energy books and recovered energy of one audited isotropic and one CTC run, and of one
    audited isotropic run with crushing when given (``out_dir/isotropic_crushing``)."""
    out = Path(out_dir)
    paths = energy.energy_figures(pd.read_csv(isotropic_history), out / "isotropic")
    paths += energy.energy_figures(pd.read_csv(ctc_history), out / "ctc", strain="shear_axial_strain")
    if crushing_history is not None:
        paths += energy.energy_figures(pd.read_csv(crushing_history), out / "isotropic_crushing")
    return paths
