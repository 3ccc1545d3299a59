"""The run loop every LAMMPS stage shares: one :class:`Run` owns the model and its health.

A stage (confinement servo, micro-boundary run, periodic probe cell, finite-strain path) is a
small driver that holds one Run and adds only what is its own (a servo law, a boundary
coupling, a deform fix, crushing).  What the Run does for all of them:

* start a model, fresh (:meth:`Run.start`, the set-up commands of
  :func:`dem.engine.setup_commands`) or from a LAMMPS restart (:meth:`Run.start_from_restart`,
  the pair model issued again, :func:`dem.engine.restart_commands` says why), then set the
  neighbour skin (:meth:`Run.set_neighbor_skin`) and the ghost cutoff
  (:meth:`Run.set_ghost_cutoff`), both in m;
* watch itself (:meth:`Run.watch`: a :class:`dem.health.RunHealth` on its engine, whose
  ``guard`` turns LAMMPS' lost-atom stop inside :meth:`Run.advance` into a HealthError);
* advance (:meth:`Run.advance`), re-initialising LAMMPS only where the model changed
  (``needs_setup``, set by every command that changes it, e.g. the unbalanced-force
  measurement, which removes and restores the Cundall damping fix);
* measure the unbalanced-force ratio (:meth:`Run.unbalanced_ratio`, one definition:
  :meth:`dem.engine.Engine.unbalanced_force_ratio` with the run's current Cundall
  coefficient) and hold the model until it falls below a tolerance (:meth:`Run.equilibrate`);
* write a restart with the contact virial a read of it must reproduce
  (:meth:`Run.write_restart`), and continue from a restart on a new engine that keeps the
  command record and the log (:meth:`Run.reopen`, a checkpoint's continuation);
* keep checkpoints (:class:`Checkpoint`: a restart and the driver's state, committed
  atomically; :meth:`Run.save_checkpoint`);
* know its MPI rank and world size (:attr:`Run.rank`, :attr:`Run.size`), and stop at once when
  that world is not the task count the job was given (:func:`check_tasks`).

A driver's checkpoint schedule (when it writes one, and continuing from it) is a
:class:`CheckpointSchedule`; the key of a checkpoint or a ledger, the hash of a job's inputs, is
:func:`input_fingerprint`.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from dem.boundary import for_scene
from dem.engine import (ClosedOnExit, Engine, check_effects, cundall_command, ghost_cutoff_command, require_world_size,
                        restart_commands, unbalanced_force_ratio)
from dem.health import RunHealth
from dem.scene import Numerics, Scene, scene_dict
from dem.state import atomic_path, json_ready, mpi_rank

# a progress line at most this often (s of wall time): the log shows the run is alive
PROGRESS_SECONDS = 5.0
# the MPI task count the job was given (``python -m dem.cli ... --tasks N`` sets it from the
# rule's resources.tasks): every Run stops unless LAMMPS' world has that many ranks
TASKS_ENV = "DEM_MPI_TASKS"


def check_tasks(size: int) -> None:
    """Raise RuntimeError (dem.engine.require_world_size) unless a LAMMPS world of ``size`` ranks
    is the task count in the environment (:data:`TASKS_ENV`; none set: no check).  A launcher
    that does not reach the mpich wheel's MPI starts N serial copies, each of world size 1."""
    tasks = os.environ.get(TASKS_ENV)
    if tasks:
        require_world_size(size, int(tasks))


class Run(ClosedOnExit):
    """One LAMMPS model of a scene, its step counter, damping and run health.

    scene: the scene (a :class:`dem.scene.Scene`, or its validated mapping), kept as the Scene;
    log_path: LAMMPS log, or None; append_log: continue that log (a resumed run);
    commands: the command record to continue (see :class:`dem.engine.Engine`).
    ``boundary`` is the scene's boundary (:func:`dem.boundary.for_scene`), under which
    :meth:`start_from_restart` continues a model.  ``step`` counts the time steps this run advanced; ``gamma`` is the Cundall damping
    coefficient in force (None: the scene has no ``cundall_damping``); ``needs_setup``: the
    next run must re-initialise LAMMPS.  ``health`` is None until :meth:`watch`.
    """

    def __init__(self, scene: Scene | dict, log_path=None, *, append_log: bool = False, commands: list | None = None):
        self.scene = scene = Scene.of(scene)
        self.numerics, self.equilibrium = scene.numerics, scene.equilibrium
        self.boundary = for_scene(scene)
        self.effects = check_effects(scene.effects, self.boundary)
        self.log_path = log_path
        self.engine = Engine(log_path, commands=[] if commands is None else commands, append_log=append_log)
        try:
            check_tasks(self.engine.world_size)
        except RuntimeError:
            self.engine.close()
            raise
        self.gamma = self.numerics.damping if "cundall_damping" in self.effects else None
        self.step = 0
        self.needs_setup = True
        self.health: RunHealth | None = None

    # -- start-up ----------------------------------------------------------------------
    def start(self, setup: list[str]) -> None:
        """A fresh model from its set-up commands (:func:`dem.engine.setup_commands`)."""
        self.engine.run_commands(setup)

    def start_from_restart(self, restart_file, contact, neighbor_skin: float, bounds=None) -> None:
        """Continue the model of ``restart_file`` (contact history kept) under the run's
        :attr:`boundary`, its commands installed at ``bounds`` ((3,2) m; the walls need them).

        contact: the scene's dem.contact.ContactModel (or AtomTypes), whose pair model is issued
        again after read_restart; neighbor_skin: m (:func:`dem.engine.restart_commands`).  Set
        the ghost cutoff (:meth:`set_ghost_cutoff`) before the first run.
        """
        if isinstance(contact, str):
            raise TypeError(f"Run.start_from_restart(restart_file, contact, neighbor_skin, bounds): the run continues "
                            f"under its scene's boundary (Run.boundary), not under a name ({contact!r})")
        self.engine.run_commands(restart_commands(str(restart_file), self.boundary, self.effects, self.numerics,
                                                  neighbor_skin, types=contact, bounds=bounds))

    def set_neighbor_skin(self, skin: float) -> None:
        """Neighbour skin, m (binned neighbour lists)."""
        self.engine.command(f"neighbor {skin:.10g} bin")

    def set_ghost_cutoff(self, radius_max: float, skin: float) -> None:
        """Ghost cutoff from the largest radius and the skin, m (:func:`dem.engine.ghost_cutoff_command`)."""
        self.engine.command(ghost_cutoff_command(radius_max, skin))

    def watch(self, label: str, density: float, d_mean: float, types=None, last_good_path=None,
              start_step: int = 0) -> RunHealth:
        """Start the run health (:class:`dem.health.RunHealth`) on this run's engine and return it.

        label: the run, for messages; density: kg/m^3; d_mean: mean grain diameter, m; types:
        AtomTypes or ContactModel (time-step check); last_good_path: where a failure writes the
        last good state (default beside the log, :meth:`dem.health.RunHealth.path_beside`).
        """
        self.health = RunHealth(self.engine, self.scene, label, density, d_mean, types,
                                last_good_path=last_good_path or RunHealth.path_beside(self.log_path),
                                start_step=start_step)
        return self.health

    # -- what the run is on ------------------------------------------------------------
    @property
    def time_step(self) -> float:
        """The model's time step, s."""
        return float(self.engine.lmp.extract_global("dt"))

    @property
    def rank(self) -> int:
        """This process's MPI rank in the LAMMPS world."""
        return int(self.engine.lmp.extract_setting("world_rank"))

    @property
    def size(self) -> int:
        """Number of MPI ranks LAMMPS runs on."""
        return int(self.engine.lmp.extract_setting("world_size"))

    @property
    def triclinic(self) -> bool:
        return bool(int(self.engine.lmp.extract_global("triclinic")))

    def set_damping(self, gamma: float) -> None:
        """Cundall damping coefficient ``gamma`` (forces and torques) from now on, the fix
        re-issued after every force fix defined since (it must see their forces)."""
        self.engine.run_commands(["unfix cundall", cundall_command(gamma)])
        self.gamma = gamma
        self.needs_setup = True

    # -- running -----------------------------------------------------------------------
    def advance(self, steps: int, setup: bool = False, bounds: tuple[int, int] | None = None,
                record: bool = True) -> None:
        """Advance ``steps`` time steps (none when ``steps`` <= 0); LAMMPS re-initialises when
        ``setup`` or :attr:`needs_setup` asks for it.  bounds, record: as
        :meth:`dem.engine.Engine.run`.  LAMMPS' lost-atom stop becomes a HealthError
        (:meth:`dem.health.RunHealth.guard`)."""
        if steps <= 0:
            return
        with self.health.guard():
            self.engine.run(int(steps), setup=setup or self.needs_setup, bounds=bounds, record=record)
        self.needs_setup = False
        self.step += int(steps)

    def unbalanced_ratio(self) -> float:
        """Mean resultant force on the grains in contact / mean contact normal force, on a fresh
        force evaluation without the Cundall damping (:meth:`dem.engine.Engine.unbalanced_force_ratio`,
        the damping restored at :attr:`gamma`).  The next run re-initialises."""
        self.needs_setup = True
        return unbalanced_force_ratio(self.engine, self.gamma)

    def equilibrate(self, at_check, advance=None, tolerance: float | None = None, max_steps: int | None = None,
                    what: str = "run", hint: str = "raise equilibrium.max_steps", report=None):
        """Advance in chunks of 10 check intervals until the unbalanced-force ratio is below
        ``tolerance`` (default the scene's ``equilibrium.unbalanced_force_tolerance``).

        at_check(ratio): called at every check, before the test (a record, a health check);
        its value is returned with the ratio.  advance(steps): the driver's advance (default
        :meth:`advance`).  report(ratio, checked): a progress line, at most every
        PROGRESS_SECONDS.  Returns (ratio, at_check's value).  Raises RuntimeError naming
        ``what``, the ratio and ``hint`` when ``max_steps`` (default the scene's
        ``equilibrium.max_steps``) pass first.
        """
        eq = self.equilibrium
        tolerance = eq.unbalanced_force_tolerance if tolerance is None else tolerance
        max_steps = eq.max_steps if max_steps is None else max_steps
        advance = advance or self.advance
        start, last = self.step, 0.0
        while True:
            ratio = self.unbalanced_ratio()
            checked = at_check(ratio)
            if report is not None and time.time() - last > PROGRESS_SECONDS:
                last = time.time()
                report(ratio, checked)
            if ratio < tolerance:
                return ratio, checked
            if self.step - start >= max_steps:
                raise RuntimeError(
                    f"{what}: no equilibrium after {max_steps} steps (unbalanced force ratio {ratio:.3g} > "
                    f"{tolerance:g}); {hint} in scene '{self.scene.name}'")
            advance(10 * self.numerics.check_interval)

    # -- restarts ----------------------------------------------------------------------
    def write_restart(self, path) -> np.ndarray:
        """Write a LAMMPS restart of the current state (atoms, contact history, time step) and
        return its contact virial ((6,) J, :meth:`dem.engine.Engine.contact_virial`), which a
        read of the restart must reproduce (:func:`dem.engine.check_restart_read`)."""
        virial = self.engine.contact_virial()
        self.engine.command(f"write_restart {path}")
        return virial

    def save_checkpoint(self, checkpoint: "Checkpoint", state: dict) -> None:
        """Write ``checkpoint`` (a LAMMPS restart of this model and the driver's JSON-ready
        ``state``, with its ``step``); a later health failure names it."""
        checkpoint.save(self.engine, state)
        if self.health is not None:
            self.health.note("checkpoint", f"LAMMPS checkpoint of step {state['step']}: {checkpoint.restart}")

    def reopen(self) -> None:
        """Close the engine and open a new one that continues the command record and the log
        (start it again with :meth:`start_from_restart`); the health follows the new engine."""
        commands = self.engine.commands
        self.engine.close()
        self.engine = Engine(self.log_path, commands=commands, append_log=True)
        if self.health is not None:
            self.health.engine = self.engine
        self.needs_setup = True

    def state_arrays(self) -> dict:
        """The grains ordered by id (:meth:`dem.engine.Engine.state_arrays`) and ``box`` (3,2) m."""
        arrays = self.engine.state_arrays()
        arrays["box"] = self.engine.box()
        return arrays

    def close(self) -> None:
        self.engine.close()



# scene blocks that watch a run without changing it (run-health limits, dump series): a
# checkpoint or ledger survives a change of them
WATCH_BLOCKS = ("health", "output")


def scene_physics(scene: Scene | dict) -> dict:
    """The scene's mapping (:meth:`dem.scene.Scene.as_dict`) less its :data:`WATCH_BLOCKS`:
    what a run's result depends on."""
    return {k: v for k, v in scene_dict(scene).items() if k not in WATCH_BLOCKS}


def types_record(types) -> list | None:
    """JSON-ready record of the atom types (dem.engine.AtomTypes or a ContactModel's types):
    [E per type (Pa), friction per type, Poisson ratio, restitution]; None for None."""
    if types is None:
        return None
    return [np.asarray(types.youngs_modulus, dtype=float).tolist(),
            np.asarray(types.friction_coefficient, dtype=float).tolist(),
            float(types.poisson_ratio), float(types.restitution)]


def input_fingerprint(scenes, *inputs, files=(), arrays=()) -> str:
    """Hash of everything a job depends on: the key of its :class:`Checkpoint` or :class:`Ledger`
    (one of other inputs is ignored).  First 20 hex digits of a SHA-256 over, in this order:

    files: paths whose bytes are hashed (e.g. the LAMMPS restart a job starts from);
    arrays: each a dict of arrays (key and C-ordered bytes, keys sorted) or one array;
    scenes and inputs: the JSON (sorted keys, ``str`` of what JSON does not know) of the list
    [physics, *inputs], physics being :func:`scene_physics` of ``scenes`` (a scene dict), or the
    list of them (a list of scenes).  inputs: JSON-ready values (stresses in Pa, seeds ...).
    """
    h = hashlib.sha256()
    for path in files:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    for block in arrays:
        if isinstance(block, dict):
            for key in sorted(block):
                h.update(key.encode())
                h.update(np.ascontiguousarray(block[key]).tobytes())
        else:
            h.update(np.ascontiguousarray(block).tobytes())
    physics = scene_physics(scenes) if isinstance(scenes, (dict, Scene)) else [scene_physics(s) for s in scenes]
    h.update(json.dumps([physics, *inputs], sort_keys=True, default=str).encode())
    return h.hexdigest()[:20]


def checkpoint_interval(numerics: Numerics | dict, n_grains: int, ranks: int = 1) -> int:
    """Time steps between checkpoints (0: none) of a run of ``n_grains`` on ``ranks`` MPI ranks.

    numerics.checkpoint_seconds at the nominal speed numerics.checkpoint_throughput
    (atom-steps per second per rank), at least one step: a step count fixed by the inputs, not
    read off the clock.  A run continues from every checkpoint through its restart, and a read
    restart sums a few contact forces in another order (1e-13 relative), which a chaotic
    granular run carries to another final packing: with checkpoints on the wall clock a run's
    result would depend on the machine's speed and load, and a resumed job would part from the
    uninterrupted one.  On a step schedule both checkpoint at the same steps and agree bit for
    bit, wherever they run.
    """
    numerics = Numerics.of(numerics)
    seconds = float(numerics.checkpoint_seconds)
    if seconds <= 0:
        return 0
    return max(1, math.ceil(seconds * float(numerics.checkpoint_throughput) * max(1, ranks) / max(1, n_grains)))


class CheckpointSchedule:
    """When a driver of a :class:`Run` writes its :class:`Checkpoint`, and its continuation.

    run: the driver's Run; checkpoint: the Checkpoint of its work folder, or None (no
    checkpoints: never :meth:`due`).  ``last_step``: the step of the last checkpoint written or
    resumed from (the driver sets it on a resume); the interval counts from it.
    """

    def __init__(self, run: Run, checkpoint: "Checkpoint | None"):
        self.run, self.checkpoint = run, checkpoint
        self.last_step = run.step

    def due(self, n_grains: int) -> bool:
        """:func:`checkpoint_interval` steps (for ``n_grains`` on the run's ranks) have passed
        since :attr:`last_step`."""
        if self.checkpoint is None:
            return False
        every = checkpoint_interval(self.run.numerics, n_grains, self.run.size)
        return every > 0 and self.run.step - self.last_step >= every

    def write(self, state: dict, continue_from) -> None:
        """Commit ``state`` (JSON-ready, with its ``step``) and the run's restart, then continue
        as a resumed job does: a new engine (:meth:`Run.reopen`) on which
        ``continue_from(state)`` reads the restart back.  A continuation from the file just
        written, not the model in memory: a read restart sums a few contact forces in another
        order, so only then does a killed and resumed job follow the uninterrupted one."""
        self.checkpoint.workdir.mkdir(parents=True, exist_ok=True)
        self.run.save_checkpoint(self.checkpoint, state)
        self.run.reopen()
        continue_from(state)
        self.last_step = self.run.step


class Checkpoint:
    """A LAMMPS restart plus the driver's Python-side state (e.g. a servo's), in a run's work folder.

    Written every :func:`checkpoint_interval` steps.  The restart goes to a file named
    after its step, the JSON (which names that restart) is renamed into place after it and is
    the commit point, and older restarts are removed only then: a job killed at any moment,
    even between the two renames, leaves a JSON and the restart of the same step.  A
    checkpoint of other inputs (fingerprint) is ignored.
    """

    def __init__(self, workdir: Path, key: str):
        self.workdir, self.state, self.key = workdir, workdir / "checkpoint.json", key
        self.restart = None  # the restart of the last checkpoint written or loaded

    def load(self) -> dict | None:
        if not self.state.exists():
            return None
        saved = json.loads(self.state.read_text())
        restart = self.workdir / saved.get("restart", "")
        if saved.get("fingerprint") != self.key or not restart.is_file():
            return None
        self.restart = restart
        return saved

    def save(self, engine, state: dict) -> None:
        restart = self.workdir / f"checkpoint.{state['step']}.restart"
        with atomic_path(restart) as tmp:
            engine.command(f"write_restart {tmp}")
        with atomic_path(self.state) as tmp:
            Path(tmp).write_text(json.dumps({**state, "restart": restart.name, "fingerprint": self.key}))
        self.restart = restart
        if mpi_rank() == 0:
            for old in self.workdir.glob("checkpoint.*.restart"):
                if old != restart:
                    old.unlink()


class Ledger:
    """The finished pieces of a job made of independent pieces (one moduli probe, one partition
    subdomain), each committed atomically to ``<workdir>/ledger.json`` the moment it ends.

    A job killed at any point and run again takes every finished piece from the ledger and
    computes only the rest; with pieces that each start from a file on disk (a probe from the
    settled restart, a subdomain from its data file) the resumed job's output is the
    uninterrupted one bit for bit.  ``key`` is the fingerprint of the job's inputs: a ledger
    written for other inputs is ignored (and overwritten by the first new piece).  Values are
    JSON-ready dicts (:func:`dem.state.json_ready` turns numpy arrays and scalars into lists and
    floats).
    Files a piece needs to survive a kill (e.g. the settled restart the probes start from) go
    in :meth:`file`; :func:`clear_workdir` removes the folder once the job's outputs are written.
    """

    def __init__(self, workdir, key: str):
        self.workdir, self.key = Path(workdir), str(key)
        self.path = self.workdir / "ledger.json"
        self.pieces: dict = {}
        if self.path.is_file():
            saved = json.loads(self.path.read_text())
            if saved.get("fingerprint") == self.key:
                self.pieces = saved["pieces"]

    def __contains__(self, name: str) -> bool:
        return name in self.pieces

    def get(self, name: str):
        """The value committed for ``name``, or None."""
        return self.pieces.get(name)

    def put(self, name: str, value) -> None:
        """Commit ``value`` (JSON-ready) as the finished piece ``name`` (rank 0 writes)."""
        self.pieces[name] = json_ready(value)
        if mpi_rank() == 0:
            self.workdir.mkdir(parents=True, exist_ok=True)
            with atomic_path(self.path) as tmp:
                Path(tmp).write_text(json.dumps({"fingerprint": self.key, "pieces": self.pieces}))

    def file(self, name: str) -> Path:
        """A path in the work folder for a file that must outlive a kill (the folder is made)."""
        self.workdir.mkdir(parents=True, exist_ok=True)
        return self.workdir / name


def clear_workdir(workdir) -> None:
    """Remove a job's work folder (checkpoints, ledger) once its outputs are written (rank 0)."""
    workdir = Path(workdir)
    if mpi_rank() != 0 or not workdir.is_dir():
        return
    for leftover in workdir.glob("*"):
        leftover.unlink()
    workdir.rmdir()
