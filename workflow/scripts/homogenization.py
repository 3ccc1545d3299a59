"""Rule homogenization: moduli table, Grubbs outliers, bound ratios, RVE size and their figures."""
from analysis.homogenization import homogenization_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
o = sm.output
with logging_to(sm.log[0]):
    out = homogenization_outputs(
        list(sm.input), sm.params.delta, sm.params.seed,
        {k: getattr(o, k) for k in ("moduli", "removed", "ratios", "rve", "weibull", "violations")},
        {"ratios": o.ratio_figure, "rve": o.rve_figure, "effective": o.effective_figure,
         "weibull_secant": o.weibull_secant, "weibull_tangent": o.weibull_tangent}, o.histograms,
        reference=dict(sm.params.reference))
    print(out["ratios"].to_string(index=False))
    print(out["rve"].to_string(index=False))
    print(f"{len(out['removed'])} Grubbs outliers; {len(out['violations'])} KUBC < SUBC violations")
