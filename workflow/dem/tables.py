"""The one table writer of the project: result tables as CSV, written atomically, each with its
provenance sidecar.

Pure I/O, no LAMMPS: the simulation library, the post-processing library and the rule entry
points all write their tables through :func:`write_table`.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import pandas as pd

from dem.provenance import write_table_provenance
from dem.state import atomic_path


def write_table(path, rows) -> Path:
    """A list of dicts or a DataFrame as CSV at ``path``, atomically (temporary name, then
    rename), with the sidecar ``<path>.provenance.json`` (:mod:`dem.provenance`); returns ``path``.

    The provenance is a sidecar, not a comment header, so that every CSV reader (pandas without
    ``comment="#"``, a spreadsheet) reads the table as it is.  The sidecar is written first and
    names the SHA-256 of the table's bytes: a job cut short between the two leaves no table
    beside an older sidecar that could pass for its own."""
    data = pd.DataFrame(rows).to_csv(index=False).encode()
    write_table_provenance(path, hashlib.sha256(data).hexdigest())
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)
    return Path(path)
