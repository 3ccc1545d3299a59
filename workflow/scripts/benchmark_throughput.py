"""Rule benchmark_throughput: bare LAMMPS versus engine throughput, and confinement wall times."""
import tempfile

import pandas as pd

from dem.benchmark import confinement_timing_rows, throughput_rows
from dem.material import Material
from dem.provenance import logging_to
from dem.tables import write_table

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    study, bench = sm.params.study, sm.params.study["benchmark"]
    material = Material.from_yaml(sm.params.material_path)
    with tempfile.TemporaryDirectory() as work:
        rows = confinement_timing_rows(material, sm.params.scenes, 1000, bench["confinement_Pa"],
                                       study["property_bins"], study["seed"], work)
        rows += throughput_rows(material, sm.params.scenes["periodic"], bench["n_grains"], bench["steps"],
                                bench["confinement_Pa"], study["property_bins"], study["seed"], work)
    table = pd.DataFrame(rows)
    print(table.to_string(index=False))
    write_table(sm.output[0], table)
