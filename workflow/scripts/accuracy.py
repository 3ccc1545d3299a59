"""Rule accuracy_study: the table, defaults and Pareto figures gathered from the measurements."""
from pathlib import Path

from analysis.accuracy import gather_study
from dem.accuracy import read_measurement
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    measurements = {tuple(key): read_measurement(path) for key, path in zip(sm.params.run_keys, sm.input.runs)}
    ensemble = [read_measurement(path) for path in sm.input.ensemble]
    scatter = [read_measurement(path) for path in sm.input.scatter]
    Path(sm.output.figures).mkdir(parents=True, exist_ok=True)
    gather_study(dict(sm.params.settings), dict(sm.params.scenes), measurements, ensemble, sm.output.table,
                 sm.output.defaults, sm.output.figures, scatter)
