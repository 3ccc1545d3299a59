"""Dump series of a run, to watch it in OVITO or ParaView (scene field ``output.dump_every``).

With ``output.dump_every: N`` (steps; 0, the default, writes nothing) a run writes, into the
series folder its rule's driver names (:func:`series_dir`: ``<output stem>.dump/`` beside the
rule's outputs), one file per LAMMPS timestep that is a multiple of N, and one for the state
the run starts from:

* ``grains.<step>.dump`` — LAMMPS text dump (``dump custom``, sorted by id) with the columns
  ``id type x y z radius vx vy vz`` (m, m/s) and ``stress_volume_xx ... _yz``: the grain's
  share of the contact virial from LAMMPS' ``compute stress/atom NULL pair``,
  s_p = -1/2 sum_c l_c (x) f_c over the grain's contacts c (l_c = x_p - x_other, f_c the
  force on p), in J = Pa m^3 (a stress times a volume: divide by a volume for a stress),
  tension positive.  LAMMPS' stress/atom is the negative of its per-atom virial, so over all
  grains sum_p s_p = W with W the contact virial of
  :meth:`dem.engine.Engine.contact_virial` (tension positive too, :mod:`dem.measure`).  Order
  xx yy zz xy xz yz.
* ``contacts.<step>.dump`` — LAMMPS ``dump local`` of the grain-grain contacts (one row per
  contact, walls and micro-boundary tractions not included): ``id1 id2``, ``fn_x fn_y fn_z``
  the normal force on grain id1 (N, along the branch, pushing id1 away from id2),
  ``ft_x ft_y ft_z`` the tangential force on id1 (N), ``branch_x branch_y branch_z`` =
  x_id1 - x_id2 (m, the periodic image taken).  They are what pair granular's ``single()``
  gives to ``compute pair/local`` (its ``fx fy fz``, ``p1 p2 p3`` and ``p10 p11 p12``),
  evaluated after the step: for grains at rest (the first file of a run started from rest)
  fn is the elastic law and -sum_c branch (x) (fn + ft) is W exactly; in motion the damping
  parts are those of the velocities at the step's end, not of the half-step velocities the
  step's own forces used, and ft is the stored spring not projected again on the contact plane
  (a normal part of |ft| times the turn of the normal in one step).
* ``surface.<step>.vtk`` — micro-boundary runs only: the alpha-shape surface in force at
  that step (legacy VTK polydata through :func:`dem.boundary.alpha.write_surface_vtk`, with
  the step as field data ``TIMESTEP``), written at the end of the first run chunk at or after
  each multiple of N (the boundary is refreshed between chunks only), so the surface and
  grain files share their steps when N is a multiple of ``numerics.check_interval``.

``<step>`` is LAMMPS' timestep zero-padded to 10 digits (a SUBC run continues the step count
of the box confinement it starts from), so every tool lists the files in order; OVITO opens
``grains.*.dump`` as one animation (radius column as the particle radius) and
``contacts.*.dump`` as bonds, ParaView groups ``surface.*.vtk`` into a time series.  Numbers
are printed with 17 significant digits (``%.17g``): a double read back is the double written.
Watching is free for the grain dump: a run with it ends bit for bit where it ends without.
The contact dump is not: compute pair/local calls pair granular's ``single()`` on every
contact, and a run with it drifts from the unwatched one at the rounding level (5e-11 m on
0.5 mm grains after 300 steps of a 108-grain lattice with contacts dumped at 3 of them; tests/physics/
test_dump_series.py), so a watched run is one more realization of the same physics, not a
copy of the unwatched one.  The text files are not compressed (the wheel has ``custom/gz``): a plain file opens in every
reader and in a text editor.

When a series is installed, files of the same folder from a later step than the run's start
are from an earlier run of the same output and are removed; a confinement continuing from its
checkpoint installs the series again and rewrites the files from there on.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dem.scene import Scene
from dem.state import mpi_rank

#: Suffix of the series folder beside a rule's output (``r0.h5`` -> ``r0.dump/``).
SERIES_SUFFIX = ".dump"
#: Digits of the zero-padded timestep in every file name of a series.
STEP_DIGITS = 10
GRAIN_COLUMNS = ("id", "type", "x", "y", "z", "radius", "vx", "vy", "vz",
                 "stress_volume_xx", "stress_volume_yy", "stress_volume_zz",
                 "stress_volume_xy", "stress_volume_xz", "stress_volume_yz")
CONTACT_COLUMNS = ("id1", "id2", "fn_x", "fn_y", "fn_z", "ft_x", "ft_y", "ft_z",
                   "branch_x", "branch_y", "branch_z")
_FILE = re.compile(r"^(grains|contacts|surface)\.(\d+)\.(dump|vtk)$")


def series_dir(output) -> Path:
    """The series folder of a rule with the output ``output``: its name up to the first dot
    plus ``.dump`` (``r0.h5`` and ``r0.history.csv`` -> ``r0.dump/``), beside it."""
    output = Path(output)
    return output.with_name(output.name.split(".")[0] + SERIES_SUFFIX)


def dump_every(scene) -> int:
    """The scene's ``output.dump_every`` (steps; 0: no series), its default from the schema."""
    return int(Scene.of(scene).output.dump_every)


@dataclass
class DumpSeries:
    """The series a run writes (see the module docstring); ``every`` = 0: none (every method
    does nothing), so a runner calls it unconditionally."""

    engine: object = None
    directory: Path | None = None
    every: int = 0
    _surface_mark: int = -1  # the last multiple of ``every`` (in units of every) with a surface

    def timestep(self) -> int:
        return int(self.engine.lmp.extract_global("ntimestep"))

    def surface(self, caps) -> Path | None:
        """Write the micro-boundary surface ``caps`` (dem.boundary.alpha.AlphaCaps) when a multiple
        of ``every`` was reached since the last one written (and at the first call); its path."""
        if not self.every:
            return None
        step = self.timestep()
        if step // self.every <= self._surface_mark:
            return None
        from dem.boundary.alpha import write_surface_vtk
        self._surface_mark = step // self.every
        path = self.directory / f"surface.{step:0{STEP_DIGITS}d}.vtk"
        write_surface_vtk(caps, path, timestep=step)  # atomic, rank 0 only (dem.state.atomic_path)
        return path


def dump_commands(every: int, directory) -> list[str]:
    """LAMMPS commands of the grain and contact dumps every ``every`` steps into ``directory``."""
    directory = Path(directory)
    stress = " ".join(f"c_grain_stress[{k}]" for k in range(1, 7))
    grains = " ".join(GRAIN_COLUMNS[:9]) + " " + stress
    # pair granular's single() extras: p1-p3 tangential force on atom 1, p10-p12 x_1 - x_2
    contacts = "fx fy fz p1 p2 p3 p10 p11 p12"
    values = " ".join([f"c_contact_ids[{k}]" for k in (1, 2)] + [f"c_contact_forces[{k}]" for k in range(1, 10)])
    common = f"format float %.17g pad {STEP_DIGITS} time yes units yes first yes"
    rename = lambda names, lammps: " ".join(f"colname {a} {b}" for a, b in zip(lammps, names))  # noqa: E731
    return [
        "compute grain_stress all stress/atom NULL pair",
        # both local computes walk the same neighbour list with the same contact test (radius
        # overlap), so their rows pair up
        "compute contact_ids all property/local patom1 patom2 cutoff radius",
        f"compute contact_forces all pair/local {contacts} cutoff radius",
        f"dump grain_series all custom {every} {directory / 'grains.*.dump'} {grains}",
        f"dump_modify grain_series sort id {common} "
        + rename(GRAIN_COLUMNS[9:], [f"c_grain_stress[{k}]" for k in range(1, 7)]),
        f"dump contact_series all local {every} {directory / 'contacts.*.dump'} {values}",
        f"dump_modify contact_series {common} " + rename(CONTACT_COLUMNS, values.split()),
    ]


def install_dump_series(engine, scene, directory) -> DumpSeries:
    """Install the scene's dump series on ``engine`` (dem.engine.Engine), writing into
    ``directory`` (:func:`series_dir` of the rule's output; None: no series whatever the
    scene says).  Returns the :class:`DumpSeries` whose :meth:`DumpSeries.surface` a
    micro-boundary run calls after each chunk.  Raises ValueError naming the scene field when
    ``output.dump_every`` is not a non-negative number of steps."""
    every = dump_every(scene)
    if every < 0:
        raise ValueError(f"scene '{Scene.of(scene).name}' field 'output.dump_every': a number of steps >= 0, "
                         f"got {every}")
    if not every or directory is None:
        return DumpSeries()
    directory = Path(directory)
    series = DumpSeries(engine, directory, every)
    if mpi_rank() == 0:
        directory.mkdir(parents=True, exist_ok=True)
        start = series.timestep()
        for old in directory.iterdir():
            match = _FILE.match(old.name)
            if match and int(match.group(2)) >= start:
                old.unlink()
    engine.run_commands(dump_commands(every, directory))
    return series


def read_dump_frame(path) -> tuple[dict, dict[str, np.ndarray]]:
    """One file of a series (grains or contacts): (header, columns).

    header: ``timestep`` (int), ``time_s`` (float), ``box`` ((3,2) lo/hi in m), ``count`` (rows);
    columns: name -> (rows,) array, the names of :data:`GRAIN_COLUMNS` or :data:`CONTACT_COLUMNS`
    (ids and types as int).
    """
    lines = Path(path).read_text().splitlines()
    header: dict = {}
    k = 0
    while k < len(lines):
        item = lines[k]
        if item.startswith("ITEM: TIMESTEP"):
            header["timestep"] = int(lines[k + 1])
        elif item.startswith("ITEM: TIME"):
            header["time_s"] = float(lines[k + 1])
        elif item.startswith("ITEM: NUMBER OF"):
            header["count"] = int(lines[k + 1])
        elif item.startswith("ITEM: BOX BOUNDS"):
            header["box"] = np.array([[float(v) for v in lines[k + 1 + a].split()[:2]] for a in range(3)])
        elif item.startswith(("ITEM: ATOMS", "ITEM: ENTRIES")):
            names = item.split()[2:]
            rows = lines[k + 1:k + 1 + header["count"]]
            table = np.loadtxt(rows, ndmin=2) if rows else np.zeros((0, len(names)))
            integer = {"id", "type", "id1", "id2"}
            return header, {n: (table[:, i].astype(np.int64) if n in integer else table[:, i])
                            for i, n in enumerate(names)}
        k += 1
    raise ValueError(f"{path}: no ITEM: ATOMS or ITEM: ENTRIES section (not a LAMMPS dump file)")
