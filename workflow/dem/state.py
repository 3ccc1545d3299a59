"""Realization states on disk: one HDF5 file per state, written atomically, with provenance.

A state file holds per-grain arrays (N rows, ordered by grain id):
``position`` (N,3) m, ``velocity`` (N,3) m/s, ``angular_velocity`` (N,3) rad/s,
``radius`` (N,) m, ``type`` (N,) LAMMPS atom type, ``youngs_modulus`` (N,) Pa,
``friction_angle_deg`` (N,), ``survival_draw`` (N,), ``source_index`` (N,);
per-type tables ``type_youngs_modulus`` (T,) Pa and ``type_friction`` (T,);
``box`` (3,2) m; and attributes (provenance, :mod:`dem.provenance`, and run summary).
"""
from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np


def mpi_rank() -> int:
    """This process's MPI rank (0 when not launched by an MPI launcher)."""
    for var in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK", "SLURM_PROCID"):
        if var in os.environ:
            return int(os.environ[var])
    return 0


def process_umask() -> int:
    """The process's file-mode creation mask (read from /proc on Linux, else set and restored)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)  # os.umask can only be read by setting it
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    An interrupted job therefore never leaves a half-written result under the final name.
    The file gets the mode a plain ``open(path, 'w')`` would give (0666 less the umask, 0644
    under umask 022), so a group sharing the project can read the results; mkstemp alone
    makes it owner-only.  A failed write (disk full, quota) raises OSError naming ``path``
    with the original errno; the temporary file is removed and an older ``path`` is kept.
    Under MPI every rank runs the same script: only rank 0 writes; other ranks get a
    throwaway path (collective LAMMPS writes such as write_restart take rank 0's name).
    """
    if mpi_rank() != 0:
        with tempfile.TemporaryDirectory() as scratch:
            yield os.path.join(scratch, Path(path).name)
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~process_umask())
    finally:
        os.close(fd)
    try:
        try:
            yield tmp
            os.replace(tmp, path)
        except OSError as err:
            # the message names the result, not the hidden temporary file the writer saw
            raise OSError(err.errno, f"writing {path} failed: {err.strerror or err}", str(path)) from err
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_text(path, text: str) -> None:
    """Write a text file atomically (rank 0 only under MPI)."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


def hdf5_attribute(value):
    """``value`` as an HDF5 attribute: dicts and sequences as JSON text, None as \"none\"."""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, default=str)
    if value is None:
        return "none"
    return value


def write_state(path, arrays: dict, attrs: dict, compression: str | None = "gzip") -> None:
    """Write arrays and attributes to the HDF5 file ``path`` atomically."""
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as h5:
            for name, arr in arrays.items():
                arr = np.asarray(arr)
                kwargs = {"compression": compression} if compression and arr.size > 1024 else {}
                h5.create_dataset(name, data=arr, **kwargs)
            for key, value in attrs.items():
                h5.attrs[key] = hdf5_attribute(value)


def read_state(path) -> tuple[dict, dict]:
    """Read a state file: (arrays, attributes).

    A missing, truncated or corrupt file raises dem.rule_inputs.RuleInputError naming the file
    and the rule that writes it."""
    from dem.rule_inputs import rule_input_error
    try:
        with h5py.File(path, "r") as h5:
            arrays = {name: h5[name][()] for name in h5.keys()}
            attrs = {key: (v.decode() if isinstance(v, bytes) else v) for key, v in h5.attrs.items()}
    except (OSError, KeyError, ValueError) as err:  # h5py's errors for unreadable files and objects
        raise rule_input_error(path, f"not a readable HDF5 state ({err})") from err
    return arrays, attrs


def read_table(path):
    """Read a CSV table of an earlier rule as a pandas DataFrame; an empty, truncated or
    malformed file raises dem.rule_inputs.RuleInputError naming the file and its writer."""
    import pandas as pd

    from dem.rule_inputs import rule_input_error
    try:
        table = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise rule_input_error(path, f"not a readable CSV table ({type(err).__name__}: {err})") from err
    if table.empty:
        raise rule_input_error(path, "a CSV table without rows (written by a run cut short?)")
    return table


def json_ready(value):
    """``value`` with numpy arrays as (nested) lists, numpy scalars as Python numbers, paths as
    text and every mapping as a dict with text keys: plain data for JSON and YAML."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value
