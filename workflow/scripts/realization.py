"""Rule realization: draw realization r of n grains (with replacement) from the source model."""
from dem.cloud import draw_realization
from dem.provenance import logging_to, provenance
from dem.state import write_state

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    study, n, r = sm.params.study, int(sm.wildcards.n), int(sm.wildcards.r)
    grains = draw_realization(sm.input[0], n, study["seed"], r)
    write_state(sm.output[0], grains, provenance(study, n_grains=n, realization=r))
    print(f"realization n={n} r={r}: mean diameter {grains['diameter'].mean() * 1e3:.4f} mm")
