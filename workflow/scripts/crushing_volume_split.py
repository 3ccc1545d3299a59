"""Rule crushing_volume_split: ln(V0/V) of every crush-up split into pore compaction and replacement loss."""
from analysis.finite_strain import volume_split_outputs
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    table = volume_split_outputs(sm.params.runs, list(sm.input), sm.output.table, sm.output.figure)
    ends = table[table["stage_end"].fillna(False).astype(bool)]
    print(ends.groupby(["n", "stage"], sort=False)[["volumetric_strain", "pore_compaction_strain",
                                                    "replacement_loss_strain", "crushed_mass_fraction"]]
          .mean().to_string())
