"""Rule moduli_probes: KUBC and SUBC probe sets of one SUBC-confined realization."""
from dem.material import Material
from dem.probes import run_probes
from dem.provenance import logging_to
from dem.stages import write_table

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    material = Material.from_yaml(sm.params.material_path)
    rows, _ = run_probes(sm.input.restart, sm.params.scenes, sm.params.sigma_c, material.density,
                         log_path=f"{sm.log[0]}.lammps",
                         base={"study": sm.params.study, "realization": int(sm.wildcards.r)})
    write_table(sm.output[0], rows)
