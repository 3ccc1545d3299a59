"""Rule source_model: sample the study's source model of grains into HDF5."""
from dem.cloud import write_source_model
from dem.material import Material
from dem.provenance import logging_to, provenance

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    study = sm.params.study
    write_source_model(sm.output[0], Material.from_yaml(study["material"]), study["source"]["n_grains"],
                       study["seed"], chunk=study["source"]["chunk"], attrs=provenance(study), progress=print)
