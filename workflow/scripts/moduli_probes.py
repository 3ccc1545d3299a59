"""Rule moduli_probes: KUBC and SUBC probe sets of one SUBC-confined realization."""
import json

from dem.engine import AtomTypes
from dem.material import Material
from dem.probes import run_probes
from dem.provenance import logging_to
from dem.tables import write_table
from dem.state import read_state

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    material = Material.from_yaml(sm.params.material_path)
    state, attrs = read_state(sm.input.state)
    types = AtomTypes.from_state(state, material.poisson_ratio, material.restitution)
    rows, _ = run_probes(sm.input.restart, sm.params.scenes, sm.params.sigma_c, material.density,
                         log_path=f"{sm.log[0]}.lammps", types=types,
                         restart_virial=json.loads(attrs["contact_virial_J"]), written_by="rule subc_confine",
                         base={"study": sm.params.study, "realization": int(sm.wildcards.r)})
    write_table(sm.output[0], rows)
