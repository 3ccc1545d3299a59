"""Provenance carried by every output, and log redirection for rule scripts.

Every output says which study made it, with which code and which packages:

* ``study``: the study name;
* ``study_files``: list of ``{"path", "sha256"}``, one per study YAML file the workflow was
  started with (Snakemake's ``--configfile``, in order); ``sha256`` is the hex SHA-256 of the
  file's bytes, the number ``sha256sum <file>`` prints;
* ``study_hash``: :func:`dem.config.config_hash` of the *resolved* study (the files merged,
  ``--config`` overrides applied, schema defaults filled in): two outputs with the same
  ``study_hash`` came from the same study even when their files differ in comments or layout,
  and a ``--config`` override changes ``study_hash`` but not the file hashes;
* ``git_revision`` (12-digit commit of the project checkout) and ``git_dirty`` (True when
  tracked files differ from that commit, so the revision alone does not name the code);
* ``package_versions``: versions of the key packages installed (``python`` included);
* states add ``scene``, ``scene_hash`` (``config_hash`` of the validated scene), ``seed`` and
  the run's own attributes (LAMMPS version, grain count, ...).

Where they are kept: HDF5 states as attributes (lists and mappings as JSON text), CSV tables in
a sidecar ``<table>.provenance.json`` beside the table (:func:`write_table_provenance`), PNG
figures in the text chunk :data:`PNG_KEY`.  :func:`read_provenance` reads any of the three.

How a job learns its study: the workflow reads the study files once, before the DAG is built,
and exports :func:`study_record` to its jobs in the environment variable :data:`STUDY_RECORD_ENV`
(:func:`export_study_record`, called by ``workflow/rules/common.smk``).  Every job inherits it,
``script:`` rules as well as ``shell:`` rules started under an MPI launcher, and Snakemake's
rerun checks do not see it (a changed comment in the study file reruns nothing).  A process
without it (a library call, a test, ``python -m dem.cli`` run by hand without
``--study-file``) writes ``study_hash: "none"`` and says why in ``study_note``.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

from dem.config import config_hash
from dem.scene import Scene, scene_dict
from dem.state import mpi_rank, write_text

#: environment variable carrying the study record (JSON) from the workflow to its jobs
STUDY_RECORD_ENV = "DEM_STUDY_RECORD"

#: distributions whose versions every output records (those not installed are left out)
KEY_PACKAGES = ("lammps", "numpy", "scipy", "pandas", "h5py", "snakemake", "pymoo", "matplotlib")

#: suffix of a table's provenance sidecar: ``<table>.csv`` -> ``<table>.csv.provenance.json``
SIDECAR_SUFFIX = ".provenance.json"

#: PNG text chunk keyword holding a figure's provenance (JSON)
PNG_KEY = "dem_provenance"

#: provenance fields stored as JSON text in HDF5 attributes
JSON_FIELDS = ("study_files", "package_versions")

#: the fields :func:`read_provenance` returns from an HDF5 state (those present)
STATE_FIELDS = ("study", "study_files", "study_hash", "study_note", "scene", "scene_hash", "seed",
                "git_revision", "git_dirty", "package_versions", "lammps_version")

NO_STUDY_NOTE = (f"written outside a workflow job (no {STUDY_RECORD_ENV} in the environment): "
                 "the study files and the resolved study are not known")


def file_sha256(path) -> str:
    """Hex SHA-256 of the bytes of the file ``path``."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def study_record(paths, study: dict) -> dict:
    """The study part of the provenance: name, each study file with the SHA-256 of its bytes,
    and the hash of the resolved study.

    paths: the study YAML files in the order they were merged (``--configfile``).
    study: the resolved study they gave (:func:`dem.config.load_study_files`, ``--config``
    overrides applied); keys beginning with ``_`` are left out of ``study_hash``.
    """
    return {
        "study": study["study"],
        "study_files": [{"path": str(p), "sha256": file_sha256(p)} for p in paths],
        "study_hash": config_hash({k: v for k, v in study.items() if not k.startswith("_")}),
    }


def export_study_record(record: dict) -> dict:
    """Make ``record`` the study record of this process and of every process it starts (it goes
    into the environment, which Snakemake's jobs and MPI ranks inherit); returns it."""
    os.environ[STUDY_RECORD_ENV] = json.dumps(record, sort_keys=True)
    return record


def process_study_record() -> dict | None:
    """The study record this process inherited (:func:`export_study_record`), None without one."""
    text = os.environ.get(STUDY_RECORD_ENV)
    if not text:
        return None
    try:
        record = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"environment variable {STUDY_RECORD_ENV}: not JSON ({err})") from err
    missing = {"study", "study_files", "study_hash"} - set(record)
    if missing:
        raise ValueError(f"environment variable {STUDY_RECORD_ENV}: fields {sorted(missing)} missing")
    return record


def git_state(root=None) -> dict:
    """``{"git_revision": str, "git_dirty": bool | None}`` of the git checkout holding ``root``
    (default: this package's checkout).

    ``git_dirty`` is True when tracked files have uncommitted changes (``git status --porcelain
    --untracked-files=no``; new untracked files do not count).  Outside a checkout, or without
    git, the revision is ``"unknown"`` and the flag None."""
    root = Path(root) if root is not None else Path(__file__).resolve().parent

    def git(*args) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], capture_output=True, text=True, cwd=root, timeout=30)

    try:
        rev = git("rev-parse", "--short=12", "HEAD")
        if rev.returncode != 0 or not rev.stdout.strip():
            return {"git_revision": "unknown", "git_dirty": None}
        status = git("status", "--porcelain", "--untracked-files=no")
        dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
        return {"git_revision": rev.stdout.strip(), "git_dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"git_revision": "unknown", "git_dirty": None}


@functools.cache
def process_git_state() -> dict:
    """:func:`git_state` of the project checkout, asked once per process (git costs tens of ms)."""
    return git_state()


@functools.cache
def package_versions() -> dict:
    """``{distribution: version}`` of :data:`KEY_PACKAGES` that are installed, and ``python``."""
    versions = {"python": platform.python_version()}
    for name in KEY_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return versions


def run_record(study_name: str | None = None) -> dict:
    """The provenance every output of this process shares: the study record, git state and
    package versions.

    study_name: the study the output belongs to; when the inherited record names another one,
    the record is not used (its hashes would describe another study) and ``study_note`` says so.
    """
    record = process_study_record()
    if record is not None and study_name is not None and record["study"] != study_name:
        note = (f"the study record of this process is of study '{record['study']}', not '{study_name}': "
                "study files and resolved study not known")
        record = None
    else:
        note = NO_STUDY_NOTE
    if record is None:
        record = {"study": study_name if study_name is not None else "none", "study_files": [],
                  "study_hash": "none", "study_note": note}
    return {**record, **process_git_state(), "package_versions": package_versions()}


def provenance(study: dict, scene: Scene | dict | None = None, seed: int | None = None, **extra) -> dict:
    """Attributes of a state: :func:`run_record` of ``study["study"]``, scene name and hash
    (``config_hash`` of the scene's mapping, :meth:`dem.scene.Scene.as_dict`), seed
    (``study["seed"]`` unless given), plus ``extra``.

    study: needs only ``study`` (name) and ``seed``; the rules hand over a few keys of the study,
    so the study's own hash comes from the process's study record, never from this dict."""
    scene = scene_dict(scene) if scene else None
    attrs = {
        **run_record(study["study"]),
        "scene": scene["name"] if scene else "none",
        "scene_hash": config_hash(scene) if scene else "none",
        "seed": study["seed"] if seed is None else seed,
    }
    attrs.update(extra)
    return attrs


def sidecar_path(table_path) -> Path:
    """The provenance sidecar of the table ``table_path``: ``<table_path>.provenance.json``."""
    table_path = Path(table_path)
    return table_path.with_name(table_path.name + SIDECAR_SUFFIX)


def write_table_provenance(table_path, table_sha256: str) -> Path:
    """Write the sidecar of the table ``table_path``: the table's name, the SHA-256 of the bytes
    it is about to hold (so a sidecar left from an older table is recognised) and
    :func:`run_record`; atomically, rank 0 only.  Returns the sidecar's path."""
    path = sidecar_path(table_path)
    record = {"table": Path(table_path).name, "table_sha256": table_sha256, **run_record()}
    write_text(path, json.dumps(record, indent=1, sort_keys=True) + "\n")
    return path


def figure_metadata() -> dict:
    """PNG text chunks of a figure (matplotlib's ``savefig(metadata=...)``): the run record as
    JSON under :data:`PNG_KEY`."""
    return {PNG_KEY: json.dumps(run_record(), sort_keys=True)}


def read_provenance(path) -> dict:
    """The provenance of an output: an HDF5 state (``.h5``), a CSV table (its sidecar) or a PNG
    figure, as a dict with plain Python values (JSON text decoded).

    Raises FileNotFoundError naming the file (or the sidecar) when it is missing, ValueError
    for a file type without provenance, a PNG without the chunk, or a sidecar whose
    ``table_sha256`` is not that of the table beside it."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        import h5py
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such state")
        with h5py.File(path, "r") as h5:
            attrs = {key: h5.attrs[key] for key in STATE_FIELDS if key in h5.attrs}
        out = {}
        for key, value in attrs.items():
            value = value.decode() if isinstance(value, bytes) else value
            value = value.item() if hasattr(value, "item") else value  # numpy scalars to Python
            out[key] = json.loads(value) if key in JSON_FIELDS and isinstance(value, str) else value
        if out.get("git_dirty") == "none":  # None is stored as "none" (dem.state.hdf5_attribute)
            out["git_dirty"] = None
        return out
    if suffix == ".png":
        from PIL import Image
        with Image.open(path) as image:
            text = image.info.get(PNG_KEY)
        if text is None:
            raise ValueError(f"{path}: no '{PNG_KEY}' text chunk (a figure not written by analysis.figures?)")
        return json.loads(text)
    if suffix == ".csv":
        sidecar = sidecar_path(path)
        if not sidecar.exists():
            raise FileNotFoundError(f"{sidecar}: no provenance sidecar of table {path}")
        record = json.loads(sidecar.read_text())
        if record.get("table_sha256") != file_sha256(path):
            raise ValueError(f"{sidecar}: sidecar of another version of {path} (its table_sha256 differs "
                             "from the table's bytes): the table was rewritten without it")
        return record
    raise ValueError(f"{path}: provenance is read from .h5 states, .csv tables and .png figures")


@contextlib.contextmanager
def logging_to(path):
    """Send stdout and stderr of a rule script to its log file (line buffered: progress shows live).

    Under MPI, ranks other than 0 write to ``<log>.rank<r>``.
    """
    rank = mpi_rank()
    if rank:
        path = f"{path}.rank{rank}"
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    from dem.rule_inputs import RuleInputError
    stderr = sys.stderr
    with open(path, "w", buffering=1) as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(fh):
        try:
            yield fh
        except RuleInputError as err:
            # a bad input is the user's to fix, not a bug: one line, in the log and on the
            # job's stderr (Snakemake shows it beside the failed job), and exit status 1
            print(f"error: {err}", file=fh)
            print(f"error: {err}", file=stderr, flush=True)
            raise SystemExit(1) from None
        except Exception:
            import traceback
            traceback.print_exc(file=fh)
            raise
