"""Rule finite_strain_curves: isotropic and CTC path figures of every realization."""
from analysis.figures import path_curves_figure
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    path_curves_figure(list(sm.input.iso), sm.output.isotropic, "volumetric_strain", "mean_stress_Pa",
                       "volumetric strain 1 - V/V0 (%)", "mean stress p (MPa)", "Isotropic compression")
    path_curves_figure(list(sm.input.ctc), sm.output.ctc, "shear_axial_strain", "q_Pa",
                       "axial strain from the confined state (%)", "q = sigma_z - sigma_x (MPa)",
                       "Confined triaxial compression", stage="shear")
