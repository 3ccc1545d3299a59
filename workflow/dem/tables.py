"""The one table writer of the project: result tables as CSV, written atomically.

Pure I/O, no LAMMPS: the simulation library, the post-processing library and the rule entry
points all write their tables through :func:`write_table`.
"""
from __future__ import annotations

import pandas as pd

from dem.state import atomic_path


def write_table(path, rows) -> None:
    """A list of dicts or a DataFrame as CSV at ``path``, atomically (temporary name, then rename)."""
    with atomic_path(path) as tmp:
        pd.DataFrame(rows).to_csv(tmp, index=False)
