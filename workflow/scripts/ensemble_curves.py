"""Rules isotropic_ensemble_curve and ctc_ensemble_curves: ensemble curves on a common strain grid."""
from analysis.finite_strain import ctc_curve_tables, isotropic_curve_tables
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
o = sm.output
with logging_to(sm.log[0]):
    if sm.rule == "isotropic_ensemble_curve":
        isotropic_curve_tables(list(sm.input), o.mean, o.per_realization, o.figure,
                               f"Ensemble isotropic loading curve: {sm.wildcards.iso_scene}, n = {sm.wildcards.n}")
    else:
        # inputs are ordered confinement-major (expand over sigma, then r)
        n_r = len(sm.params.realizations)
        by_confinement = {s: list(sm.input)[k * n_r:(k + 1) * n_r] for k, s in enumerate(sm.params.confinements)}
        ctc_curve_tables(by_confinement, o.mean, o.per_realization, o.figure,
                         f"Ensemble CTC curves: {sm.wildcards.ctc_scene}, n = {sm.wildcards.n}")
