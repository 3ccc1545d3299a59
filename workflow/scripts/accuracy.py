"""Rule accuracy_study: knob sweeps, Pareto figures and the defaults table."""
import shutil
from pathlib import Path

from dem.accuracy import run_accuracy_study
from dem.provenance import logging_to

sm = snakemake  # noqa: F821
with logging_to(sm.log[0]):
    out_dir = Path(sm.output.table).parent
    paths = run_accuracy_study(dict(sm.params.settings), sm.params.material_path, dict(sm.params.scenes), out_dir)
    figures = Path(sm.output.figures)
    figures.mkdir(parents=True, exist_ok=True)
    for png in paths["figures"].values():
        shutil.move(str(png), figures / Path(png).name)
