"""Rule comminuted_source: the source model of the sand comminuted at one crush-up level."""
from analysis.comminution import level_psd
from dem.cloud import write_comminuted_source_model
from dem.material import Material
from dem.provenance import logging_to, provenance

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    study, level = sm.params.study, float(sm.params.level_Pa)
    diameters, masses = level_psd(list(sm.input.psd), level)
    psd = write_comminuted_source_model(sm.output[0], Material.from_yaml(study["material"]), diameters, masses, level,
                                        study["source"]["n_grains"], study["seed"], chunk=study["source"]["chunk"],
                                        attrs=provenance(study), progress=print)
    print(f"comminuted at {level / 1e6:g} MPa: {diameters.size} grains pooled, {psd.diameters.size} distinct "
          f"diameters {psd.diameters.min() * 1e3:.4f}-{psd.diameters.max() * 1e3:.4f} mm")
