"""The LAMMPS engine: the only module of the project that imports ``lammps``.

Two layers:

* pure functions that turn a material (as atom types), a scene and a geometry into the
  list of LAMMPS commands a run needs (:func:`setup_commands`, :func:`restart_commands`,
  :func:`pair_commands`; the contact law's arguments come from :mod:`dem.contact`).  They
  emit commands only for the effects the scene lists, so a test can read the list without
  starting LAMMPS.  The boundary is an object handed in (the protocol of
  :class:`dem.boundary.base.Boundary`: its flags, the effects it refuses, the commands it
  installs); this module names no boundary kind and imports nothing of :mod:`dem.boundary`;
* :class:`Engine`, a thin owner of one ``lammps.lammps`` instance that executes those
  commands, keeps every command it sent (``Engine.commands``), and offers the few
  extractions the confinement and boundary code needs, in SI units.

Loading the PyPI wheel: its MPI build links ``libmpi.so.12`` from the PyPI ``mpich``
wheel, which lives in ``<prefix>/lib`` and is not on the loader's path.  :func:`load_lammps`
loads that library with ``RTLD_GLOBAL`` before ``import lammps``; nothing else in the
project needs to know.
"""
from __future__ import annotations

import ctypes
import glob
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# the contact law lives in dem.contact; its names used by the command builders' callers are
# available here too (the LAMMPS layer is where they are emitted)
from dem.contact import (AtomTypes, ContactModel, HertzMindlin, pair_friction,  # noqa: F401
                         pair_youngs_modulus, rayleigh_time_step)
from dem.scene import Cohesion, Numerics, Rolling

# Effects a scene may list and what each emits (see setup_commands).
KNOWN_EFFECTS = ("friction", "rolling", "cohesion", "cundall_damping", "crushing")

_LAMMPS_MODULE = None
_MPI_LIBRARY = None  # the MPI library LAMMPS is linked to (ctypes), for Engine.all_rows


def _mpich_library_candidates() -> list[str]:
    """Places where the mpich wheel puts ``libmpi.so.12`` (venv, user and system prefixes)."""
    prefixes = {sys.prefix, sys.base_prefix, os.path.dirname(os.path.dirname(sys.executable))}
    found = []
    for prefix in prefixes:
        found += glob.glob(os.path.join(prefix, "lib", "libmpi.so.12*"))
        found += glob.glob(os.path.join(prefix, "lib", "python*", "site-packages", "mpich", "lib", "libmpi.so.12*"))
    return sorted(set(found))


def load_lammps():
    """Import and return the ``lammps`` Python module, preloading mpich's MPI library.

    Raises ImportError with the searched locations when the library cannot be found.
    """
    global _LAMMPS_MODULE, _MPI_LIBRARY
    if _LAMMPS_MODULE is not None:
        return _LAMMPS_MODULE
    # ``import lammps`` succeeds without MPI; the shared library is only opened when the
    # first instance is made, so the preload must happen here, before any instance exists.
    # pair granular has no OpenMP variant; extra OpenMP threads only oversubscribe the cores
    # when several rules run side by side.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    candidates = _mpich_library_candidates()
    if candidates:
        _MPI_LIBRARY = ctypes.CDLL(candidates[0], mode=ctypes.RTLD_GLOBAL)
    else:
        try:
            _MPI_LIBRARY = ctypes.CDLL("libmpi.so.12", mode=ctypes.RTLD_GLOBAL)
        except OSError as err:
            raise ImportError(
                "lammps needs libmpi.so.12 from the 'mpich' wheel; none found under "
                f"{sys.prefix}/lib. Install the pinned environment: pip install -r environment.txt"
            ) from err
    import lammps as module
    _LAMMPS_MODULE = module
    return module


def check_world_size(tasks: int) -> None:
    """Stop unless LAMMPS runs on ``tasks`` MPI ranks.

    A launcher (``srun``, another MPI's ``mpiexec``) that does not reach the MPI library LAMMPS
    is linked to starts ``tasks`` independent serial copies, each of which would do the whole
    run and race for the same files.  Raises RuntimeError naming both counts and what to check.
    """
    lmp = load_lammps().lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    size = int(lmp.extract_setting("world_size"))
    lmp.close()
    require_world_size(size, tasks)


def require_world_size(size: int, tasks: int) -> None:
    """Raise RuntimeError unless the LAMMPS world of ``size`` ranks is the ``tasks`` the job was given."""
    if int(size) != int(tasks):
        raise RuntimeError(
            f"LAMMPS runs on {size} MPI rank(s), but the job was given {tasks} task(s): the launcher does not "
            "start one MPI job with the mpich wheel's library (check resources.mpi of the rule or the profile, "
            "e.g. 'mpiexec' from the virtual environment, or srun with --mpi=pmi2)")


# --------------------------------------------------------------------------------------
# Pure command builders
# --------------------------------------------------------------------------------------

def pair_commands(types: AtomTypes | ContactModel, effects: tuple[str, ...], cohesion: Cohesion | dict | None = None,
                  rolling: Rolling | dict | None = None, contact: ContactModel | None = None) -> list[str]:
    """``pair_style granular`` and one explicit ``pair_coeff`` for every type pair I <= J.

    contact: the scene's contact model (:func:`dem.contact.contact_model`, built over the same
    types, effects, cohesion and rolling); None: Hertz–Mindlin over ``types`` and ``effects``.
    A ContactModel given as ``types`` stands for both (its law over its types): so every builder
    that takes atom types to issue the pair model, :func:`restart_commands` included, issues the
    scene's law when handed the scene's contact model.
    """
    model = scene_contact(types, effects, cohesion, rolling, contact)
    types = model.types
    cmds = ["pair_style granular"]
    for i in range(types.n_types):
        for j in range(i, types.n_types):
            cmds.append(f"pair_coeff {i + 1} {j + 1} {model.pair_arguments(i, j)}")
    return cmds


def scene_contact(types: AtomTypes | ContactModel, effects, cohesion: Cohesion | dict | None = None,
                  rolling: Rolling | dict | None = None, contact: ContactModel | None = None) -> ContactModel:
    """The contact model the command builders issue: ``contact``, or ``types`` when that is a
    ContactModel, or else Hertz–Mindlin over ``types``, ``effects``, cohesion and rolling."""
    if isinstance(types, ContactModel):
        return types
    return contact if contact is not None else HertzMindlin(types, tuple(effects), cohesion, rolling)


def cundall_command(gamma: float) -> str:
    """Cundall local non-viscous damping of forces and torques with coefficient ``gamma``."""
    return f"fix cundall all damping/cundall {gamma:.6g} {gamma:.6g}"


def mass_scaling(radii: np.ndarray, density: float, quantile: float) -> tuple[np.ndarray, float]:
    """Per-grain density (kg/m^3, (N,)) that lifts the Rayleigh time of the smallest grains.

    Grains with radius below the ``quantile`` radius R_q get density rho (R_q / R)^2, so their
    Rayleigh time (proportional to R sqrt(rho)) equals that of R_q; the time step then follows
    R_q instead of the smallest grain.  Quasi-static paths only: the added inertia sits in the
    smallest grains, which carry little of the load.  quantile = 0 turns it off.
    Returns (densities, reference radius R_q in m).
    """
    radii = np.asarray(radii, dtype=float)
    if quantile <= 0:
        return np.full(len(radii), float(density)), float(radii.min())
    r_q = float(np.quantile(radii, quantile))
    return density * np.maximum(1.0, (r_q / radii) ** 2), r_q


def check_effects(effects, boundary=None) -> tuple[str, ...]:
    """Validate a scene's effect list against each other and the boundary; return it as a tuple.

    boundary: the scene's boundary (:class:`dem.boundary.base.Boundary`), which refuses the
    effects it cannot carry; None: the effects among themselves only.
    Raises ValueError naming the field ``effects`` for unknown or contradictory entries.
    """
    if isinstance(boundary, str):
        # a caller of the builders from before boundaries were types
        raise TypeError(f"the command builders take the scene's boundary object (dem.boundary.for_scene), "
                        f"not its name {boundary!r}")
    effects = tuple(effects)
    unknown = [e for e in effects if e not in KNOWN_EFFECTS]
    if unknown:
        raise ValueError(f"scene field 'effects': unknown effect(s) {unknown}; allowed: {list(KNOWN_EFFECTS)}")
    if len(set(effects)) != len(effects):
        raise ValueError(f"scene field 'effects': duplicate entries in {list(effects)}")
    if "rolling" in effects and "friction" not in effects:
        raise ValueError("scene field 'effects': 'rolling' resistance needs 'friction' "
                         "(rolling friction is defined relative to a sliding contact)")
    if boundary is not None:
        boundary.check_effects(effects)
    return effects


def setup_commands(boundary, bounds: np.ndarray, data_file: str, types: AtomTypes,
                   effects, numerics: Numerics | dict, time_step: float, neighbor_skin: float,
                   cohesion: Cohesion | dict | None = None, rolling: Rolling | dict | None = None,
                   thermo_every: int = 1000, contact: ContactModel | None = None) -> list[str]:
    """All commands that set up a granular model, in order.

    boundary: the scene's boundary (:class:`dem.boundary.base.Boundary`, e.g.
    ``dem.boundary.for_scene(scene)``): its flags and the commands it installs at ``bounds``;
    bounds: (3,2) box lo/hi in m; data_file: LAMMPS data file with the grains (atom_style
    sphere: id type diameter density x y z); numerics: the scene's :class:`dem.scene.Numerics`
    (or its mapping); cohesion, rolling: the scene's blocks (dem.scene.Cohesion, Rolling, or
    their mappings; None: none); contact: the scene's contact model
    (:func:`dem.contact.contact_model`; None: Hertz–Mindlin).
    """
    effects = check_effects(effects, boundary)
    model = scene_contact(types, effects, cohesion, rolling, contact)
    cmds = [
        "units si",
        "atom_style sphere 1",  # radii may change (internal compaction, fragments)
        f"boundary {boundary.flags}",
        "newton off",
        "comm_modify vel yes",
        "atom_modify map array",
        f"read_data {data_file}",
    ]
    cmds += pair_commands(model, effects)
    cmds.append(f"timestep {time_step:.10g}")
    cmds += model_commands(boundary.commands(bounds, model), effects, numerics, neighbor_skin, thermo_every)
    return cmds


def model_commands(boundary_commands: list[str], effects, numerics: Numerics | dict, neighbor_skin: float,
                   thermo_every: int = 1000) -> list[str]:
    """Everything after the grains and the pair model exist: neighbour settings, integrator,
    the boundary's commands (``boundary_commands``: :meth:`dem.boundary.base.Boundary.commands`),
    damping, and the measurement computes.

    The damping fix comes after every force fix (walls, boundary tractions): Cundall damping
    must see those forces to damp them.

    Shared by a fresh model (:func:`setup_commands`) and a model read from a restart file
    (:func:`restart_commands`), whose restart holds atoms, pair model and time step only.
    """
    effects = tuple(effects)
    cmds = [f"neighbor {neighbor_skin:.10g} bin", "neigh_modify delay 0 every 1 check yes",
            "fix integrate all nve/sphere"]
    cmds += boundary_commands
    if "cundall_damping" in effects:
        cmds.append(cundall_command(Numerics.of(numerics).damping))
    cmds += MEASURE_COMMANDS + [
        f"thermo {thermo_every}",
        "thermo_style custom step atoms ke c_pressure_virial[1] c_pressure_virial[2] c_pressure_virial[3]",
        "thermo_modify lost error norm no",
    ]
    return cmds


# Global measurements, evaluated only when read (no per-atom stress is tallied):
# contact virial, mean contact normal force, contacts per grain, coordination, kinetic energy.
MEASURE_COMMANDS = [
    "compute pressure_virial all pressure NULL virial",
    "compute contact_pairs all pair/local force cutoff radius",
    "compute contact_force_mean all reduce ave c_contact_pairs inputs local",
    "compute contacts_atom all contact/atom",
    "compute coordination all reduce ave c_contacts_atom",
    "compute kinetic all ke",
]


def ghost_cutoff_command(radius_max: float, neighbor_skin: float) -> str:
    """Explicit ghost-atom cutoff (m): two largest radii plus the neighbour skin.

    After read_restart, pair granular has no radius-based cutoff yet when communication is
    set up, so LAMMPS would build no ghost atoms (no periodic images, no contacts across MPI
    subdomains); the cutoff must be given.
    """
    return f"comm_modify vel yes cutoff {2.0 * radius_max + neighbor_skin:.10g}"


def restart_commands(restart_file: str, boundary, effects, numerics: Numerics | dict, neighbor_skin: float,
                     types: AtomTypes | ContactModel | None = None, cohesion: Cohesion | dict | None = None,
                     rolling: Rolling | dict | None = None, bounds: np.ndarray | None = None) -> list[str]:
    """Commands that continue a model from a LAMMPS restart (contact history kept) under a new
    boundary (:class:`dem.boundary.base.Boundary`, its commands installed at ``bounds``, (3,2)
    m, where it needs them): the restart restores atoms, pair model and time step; fixes are
    not kept.  The restart's boundary flags must match the new boundary's (LAMMPS keeps those
    of the restart).  Follow these commands with :func:`ghost_cutoff_command` once the radii
    are known, before the first run."""
    effects = check_effects(effects, boundary)
    # The pair model is always issued again.  pair granular read back from a restart of this
    # LAMMPS build has no pairwise cutoff: the log says "master list distance cutoff = 0" and
    # "No pairwise cutoff or binsize set. Atom sorting therefore disabled", the neighbour bins
    # collapse to one per axis, and the stencil then misses contacts with periodic images (a
    # 300-grain cell confined at 0.996 MPa reads back at 0.737 MPa, in every start; a
    # micro-boundary model with its non-periodic box keeps its contacts, but its neighbour
    # search becomes O(N^2)).  Re-issuing pair_style and every pair_coeff restores the
    # radius-based cutoff; the contact history, kept by its own fix, is untouched.
    if types is None:
        raise ValueError(f"restart {restart_file}: a model read from a restart needs its atom types "
                         "(dem.engine.AtomTypes, e.g. AtomTypes.from_state of the state written beside it) "
                         "to issue the pair model again")
    model = scene_contact(types, effects, cohesion, rolling)
    return ["atom_modify map array", f"read_restart {restart_file}", *pair_commands(model, effects),
            "comm_modify vel yes"] + model_commands(boundary.commands(bounds, model), effects, numerics, neighbor_skin)


class RestartMismatch(RuntimeError):
    """A model read from a restart does not carry the contact forces it was written with."""


# Relative tolerance of a restart read-back: the contact virial of a re-read model differs from
# the one written only by the summation order of its contact forces (measured 1e-14 relative on
# 300-grain cells); one lost contact among a few hundred changes it by 1e-3 and more.
RESTART_VIRIAL_RTOL = 1.0e-9


def check_restart_read(measured, expected, restart_file, written_by: str) -> None:
    """Raise RestartMismatch when a contact virial read back ((6,) J) differs from the one the
    restart was written with (``expected``, (6,) J) by more than RESTART_VIRIAL_RTOL of its largest
    component; the message names the file and the rule that writes it."""
    measured, expected = np.asarray(measured, dtype=float), np.asarray(expected, dtype=float)
    scale = float(np.max(np.abs(expected)))
    error = float(np.max(np.abs(measured - expected)))
    if not (np.all(np.isfinite(measured)) and error <= RESTART_VIRIAL_RTOL * scale):
        raise RestartMismatch(
            f"restart {restart_file}: read back with a contact virial {measured[:3].mean():.6g} J (mean normal) "
            f"against {expected[:3].mean():.6g} J written (largest component error {error / scale:.2e} relative, "
            f"allowed {RESTART_VIRIAL_RTOL:g}); the file is not the state it was written as: rerun {written_by}")


def write_data_file(path: str | Path, positions: np.ndarray, radii: np.ndarray, atom_types: np.ndarray,
                    density, bounds: np.ndarray, n_types: int) -> None:
    """LAMMPS data file for ``atom_style sphere`` (columns: id type diameter density x y z).

    density: scalar or (N,) per-grain density (kg/m^3; per grain when mass scaling is on).
    """
    n = len(radii)
    header = [
        "granular realization", "",
        f"{n} atoms", f"{n_types} atom types", "",
        f"{bounds[0, 0]:.15g} {bounds[0, 1]:.15g} xlo xhi",
        f"{bounds[1, 0]:.15g} {bounds[1, 1]:.15g} ylo yhi",
        f"{bounds[2, 0]:.15g} {bounds[2, 1]:.15g} zlo zhi", "",
        "Atoms # sphere", "",
    ]
    table = np.column_stack([np.arange(1, n + 1), atom_types, 2.0 * radii,
                             np.broadcast_to(np.asarray(density, dtype=float), (n,)), positions])
    from dem.state import atomic_path  # rank 0 writes; LAMMPS reads data files on rank 0 only
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        fh.write("\n".join(header) + "\n")
        np.savetxt(fh, table, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g", "%.17g"])


# per-atom properties as Engine.all_atoms reads them: three columns, integers
VECTOR_ATOM_PROPERTIES = ("x", "v", "f", "omega", "torque")
INTEGER_ATOM_PROPERTIES = ("id", "type", "image", "mask")
# MPICH's handles of the MPI types (mpi.h of the mpich wheel), for Engine.all_rows
MPICH_INT, MPICH_DOUBLE = 0x4c000405, 0x4c00080b


def check_mpi(code: int, call: str) -> None:
    """Raise RuntimeError when an MPI call returned an error code (MPI_SUCCESS is 0)."""
    if code != 0:
        raise RuntimeError(f"{call} failed with MPI error code {code}")


def broadcast(engine, values: np.ndarray | None) -> np.ndarray | None:
    """Rank 0's 1-D float64 array `values` (n,) on every rank of `engine`'s LAMMPS world
    (MPI_Bcast through the MPI library LAMMPS is linked to); the other ranks' argument is
    ignored.  ``None`` on rank 0 (its computation failed) gives ``None`` on every rank, so that
    none is left waiting.  Collective: every rank calls it.  On one rank it is ``values``."""
    if engine.world_size == 1:
        return values
    lmp = engine.lmp
    comm = ctypes.c_int(lmp.lib.lammps_get_mpi_comm(lmp.lmp))  # MPICH: MPI_Comm is an int
    root = engine.world_rank == 0
    if root and values is not None:
        values = np.ascontiguousarray(values, dtype=np.float64).ravel()
    # the length first (-1: nothing follows), as a double: exact below 2^53
    length = np.array([-1.0 if not root or values is None else float(values.size)])
    check_mpi(_MPI_LIBRARY.MPI_Bcast(ctypes.c_void_p(length.ctypes.data), 1, MPICH_DOUBLE, 0, comm), "MPI_Bcast")
    if length[0] < 0:
        return None
    out = values if root else np.empty(int(length[0]), dtype=np.float64)
    if out.size:
        check_mpi(_MPI_LIBRARY.MPI_Bcast(ctypes.c_void_p(out.ctypes.data), out.size, MPICH_DOUBLE, 0, comm),
                  "MPI_Bcast")
    return out


# --------------------------------------------------------------------------------------
# The engine
# --------------------------------------------------------------------------------------

class ClosedOnExit:
    """``with x:`` closes ``x`` at the end (its ``close()``), error or not: the LAMMPS
    instance of an engine, a run or a driver never outlives the block."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class Engine(ClosedOnExit):
    """One LAMMPS instance with a record of every command sent to it.

    log_path: LAMMPS log file (the rule's log), or None for no log; append_log: continue that
    file instead of starting it anew (a run resumed from a checkpoint).  Screen output is off.
    commands: the record to append to (a run that re-reads its checkpoint keeps one record).
    """

    log_path: str | None = None
    commands: list[str] = field(default_factory=list)
    append_log: bool = False

    def __post_init__(self):
        lammps = load_lammps()
        fresh_log = self.log_path and not self.append_log
        args = ["-log", str(self.log_path) if fresh_log else "none", "-screen", "none", "-nocite"]
        self.lmp = lammps.lammps(cmdargs=args)
        if self.log_path and self.append_log:
            # a run continued from a checkpoint keeps the log of what came before it
            self.lmp.command(f"log {self.log_path} append")

    # -- commands ---------------------------------------------------------------------
    def command(self, line: str) -> None:
        self.commands.append(line)
        try:
            self.lmp.command(line)
        except Exception as err:  # LAMMPS raises plain Exception
            if line.startswith("read_restart "):
                from dem.rule_inputs import rule_input_error
                raise rule_input_error(line.split()[1], f"LAMMPS cannot read it as a restart ({err})") from err
            raise

    def run_commands(self, lines) -> None:
        for line in lines:
            self.command(line)

    def run(self, steps: int, setup: bool = True, bounds: tuple[int, int] | None = None,
            record: bool = True) -> None:
        """Advance ``steps`` time steps.

        ``setup=False`` skips LAMMPS' re-initialisation (``pre no``), allowed only when no
        command changed the model and no radius changed since the last run.  The timing
        summary is never printed between chunks (``post no``): the log keeps its thermo lines.
        bounds: (start, stop) steps of the run's ``start``/``stop`` keywords (fixes that ramp
        over a run, e.g. fix deform's trate, count from ``start``).  record: False sends the
        command without keeping it in :attr:`commands` (runs repeated every few steps).
        """
        line = f"run {int(steps)}" + ("" if bounds is None else f" start {bounds[0]} stop {bounds[1]}")
        line += " post no" + ("" if setup else " pre no")
        if record:
            self.command(line)
        else:
            self.lmp.command(line)

    def close(self) -> None:
        self.lmp.close()


    # -- state ------------------------------------------------------------------------
    @property
    def version(self) -> int:
        return self.lmp.version()

    @property
    def natoms(self) -> int:
        return int(self.lmp.get_natoms())

    def box(self) -> np.ndarray:
        """Current box bounds, (3,2) lo/hi in m."""
        lo, hi, *_ = self.lmp.extract_box()
        return np.array([lo, hi]).T.copy()

    def gather(self, name: str, ncols: int, dtype=float) -> np.ndarray:
        """A per-atom property of all atoms ordered by atom id (works on every MPI rank)."""
        kind = 0 if dtype is int else 1
        data = self.lmp.gather_atoms(name, kind, ncols)
        arr = np.ctypeslib.as_array(data).copy()
        return arr.reshape(-1, ncols) if ncols > 1 else arr

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Positions, velocities, spins (m, m/s, rad/s; (N,3)), radii (N,), types, ids, ordered by id."""
        return {
            "id": self.gather("id", 1, int),
            "type": self.gather("type", 1, int),
            "position": self.gather("x", 3),
            "velocity": self.gather("v", 3),
            "angular_velocity": self.gather("omega", 3),
            "radius": self.gather("radius", 1),
            "image": self.gather("image", 1, int),
        }

    def gather_peratom(self, name: str, ncols: int) -> np.ndarray:
        """A compute's (``c_ID``) or fix's (``f_ID``) per-atom data of all atoms by atom id, (N, ncols)."""
        data = self.lmp.gather(name, 1, ncols)
        arr = np.ctypeslib.as_array(data).copy()
        return arr.reshape(-1, ncols) if ncols > 1 else arr

    def gather_fix_peratom(self, fix_id: str, ncols: int) -> np.ndarray:
        """A fix's per-atom array of all atoms ordered by atom id, (N, ncols)."""
        return self.gather_peratom(f"f_{fix_id}", ncols)

    @property
    def world_size(self) -> int:
        """Number of MPI ranks LAMMPS runs on."""
        return int(self.lmp.extract_setting("world_size"))

    @property
    def world_rank(self) -> int:
        """This process's rank in the LAMMPS world (0 on one rank)."""
        return int(self.lmp.extract_setting("world_rank"))

    def all_atoms(self, name: str) -> np.ndarray:
        """A per-atom property (``id``, ``type``, ``radius``, ``rmass``: (N,); ``x``, ``v``,
        ``omega``, ``f``, ``torque``: (N,3)) of every grain, on every MPI rank: the ranks'
        local atoms concatenated in rank order, the same order for every property read while
        nothing moves.  Unlike :meth:`gather` it needs no consecutive ids (fragments leave
        gaps).  On one rank it is the local array itself (a view: writes reach LAMMPS)."""
        nlocal = self.lmp.extract_global("nlocal")
        if self.world_size == 1:
            return self.lmp.numpy.extract_atom(name)[:nlocal]
        ncols = 3 if name in VECTOR_ATOM_PROPERTIES else 1
        integer = name in INTEGER_ATOM_PROPERTIES
        data = np.ctypeslib.as_array(self.lmp.gather_concat(name, 0 if integer else 1, ncols)).copy()
        return data.reshape(-1, ncols) if ncols > 1 else data

    def all_rows(self, rows: np.ndarray) -> np.ndarray:
        """The rows of a rank-local (n_local, k) float array (e.g. a local compute's contacts,
        which each rank holds for its own atoms) from every rank, concatenated in rank order,
        on every rank: (n, k).  Collective: every rank calls it, with or without rows.  On one
        rank it is ``rows`` itself."""
        if self.world_size == 1:
            return rows
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        ncols = rows.shape[1]
        comm = ctypes.c_int(self.lmp.lib.lammps_get_mpi_comm(self.lmp.lmp))  # MPICH: MPI_Comm is an int
        counts = np.zeros(self.world_size, dtype=np.intc)
        mine = ctypes.c_int(rows.size)
        as_void = ctypes.c_void_p
        check_mpi(_MPI_LIBRARY.MPI_Allgather(ctypes.byref(mine), 1, MPICH_INT, as_void(counts.ctypes.data), 1,
                                             MPICH_INT, comm), "MPI_Allgather")
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intc)
        out = np.empty(int(counts.sum()), dtype=np.float64)
        check_mpi(_MPI_LIBRARY.MPI_Allgatherv(as_void(rows.ctypes.data), mine, MPICH_DOUBLE, as_void(out.ctypes.data),
                                              as_void(counts.ctypes.data), as_void(offsets.ctypes.data), MPICH_DOUBLE,
                                              comm), "MPI_Allgatherv")
        return out.reshape(-1, ncols)

    def compute_scalar(self, compute_id: str) -> float:
        return float(self.lmp.extract_compute(compute_id, 0, 0))

    def compute_vector(self, compute_id: str, n: int) -> np.ndarray:
        vec = self.lmp.extract_compute(compute_id, 0, 1)
        return np.array([vec[i] for i in range(n)])

    def variable(self, name: str) -> float:
        return float(self.lmp.extract_variable(name))

    def contact_stress(self) -> np.ndarray:
        """(1/V_box) sum over grain contacts of f (x) l, (6,) Pa xx yy zz xy xz yz, tension positive
        (:mod:`dem.measure`), from the last force evaluation: the pair part of LAMMPS' pressure
        tensor (``compute pressure_virial``, compression positive, hence the sign)."""
        return -self.compute_vector("pressure_virial", 6)

    def contact_virial(self) -> np.ndarray:
        """V_box times :meth:`contact_stress` (J, (6,), tension positive), the sum over grain contacts
        of f (x) l; a restart read back must reproduce it (:func:`check_restart_read`)."""
        box = self.box()
        return self.contact_stress() * float(np.prod(box[:, 1] - box[:, 0]))

    def scale_radii(self, factor: float) -> None:
        """Multiply every grain radius by ``factor`` keeping density (mass scales as factor^3).

        Local atoms on each rank are scaled in place; ghost copies follow at the next
        communication (atom_style sphere 1 communicates radius every step).
        """
        nlocal = self.lmp.extract_global("nlocal")
        radius = self.lmp.numpy.extract_atom("radius")
        rmass = self.lmp.numpy.extract_atom("rmass")
        radius[:nlocal] *= factor
        rmass[:nlocal] *= factor ** 3


def unbalanced_force_ratio(engine: Engine, cundall_gamma: float | None) -> float:
    """Mean resultant force on the grains of ``engine`` / mean contact normal force (the
    equilibrium measure).

    Measured on a fresh force evaluation with Cundall damping removed (it rescales the
    resultant by up to 1 +- gamma); ``cundall_gamma`` is the damping to restore, or None.
    Returns inf when there is no contact.  The next run must re-initialise (setup=True).
    """
    if cundall_gamma is not None:
        engine.command("unfix cundall")
    engine.command("run 0 post no")
    # the mean runs over grains that touch something: rattlers (no contact, no force)
    # would otherwise dilute it, and a skeleton of a few loaded grains among many free
    # fines would pass for equilibrium
    # gather_concat: atom ids need not be consecutive (fragments leave gaps); both arrays
    # come in the same rank-local order since nothing moves between the two calls
    force = np.ctypeslib.as_array(engine.lmp.gather_concat("f", 1, 3)).reshape(-1, 3).copy()
    in_contact = np.ctypeslib.as_array(engine.lmp.gather_concat("c_contacts_atom", 1, 1)).copy() > 0
    contact = engine.compute_scalar("contact_force_mean")
    if cundall_gamma is not None:
        engine.command(cundall_command(cundall_gamma))
    if contact <= 0 or not in_contact.any():
        return math.inf
    return float(np.linalg.norm(force[in_contact], axis=1).mean()) / contact
