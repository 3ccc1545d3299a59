"""Runs of a free aggregate under micro-boundaries: SUBC confinement and the shared run loop.

A :class:`MicroRun` continues a confined realization from its LAMMPS restart (contact
history kept), removes the walls, couples SUBC/KUBC/MUBC through
:class:`dem.boundary.micro.BoundaryCoupling`, and advances in chunks of the scene's check
interval.  After every chunk it refreshes the boundary (skin or interval rule), optionally
adapts the Cundall damping to the boundary speed, and can measure:

* ``contact_stress`` — the contact-based volume average (1/V) sum_c f_c (x) l_c over all
  contacts, from the contact virial (:meth:`dem.engine.Engine.contact_virial`) divided by
  the alpha-shape volume V;
* ``love_weber_stress`` — (1/V) sum_q f_q (x) x_q from the forces the boundary applies
  (eq. 4.48), through :func:`dem.measure.love_weber_stress`;
* ``deformation_gradient`` — F from the ancillary grid fitted to the reference surface
  (:class:`dem.measure.AncillaryGrid`), exact for homogeneous deformations.

Given a work folder (:func:`subc_confine`, the rule's ``<state>.work``), the run writes a
checkpoint (LAMMPS restart plus its Python-side state) every :func:`dem.run.checkpoint_interval`
steps while it equilibrates (``numerics.checkpoint_seconds`` at the nominal throughput: a step
schedule fixed by the inputs), and a job killed after one resumes from it on the trajectory
of the uninterrupted run, bit for bit (:class:`MicroCheckpoints`).

Stress tensors are tension positive (Pa; the convention of :mod:`dem.measure`).  Adaptive damping (scene numerics
``adaptive_damping``): gamma = clamp((v_b / v_t)^4, damping_min, damping), with v_b the mean
boundary-grain speed and v_t = I sqrt(sigma_c / rho) L / (2 d_mean) the boundary speed at the
scene's inertial number I over an aggregate of size L (the rule of the reference
implementation; fast boundaries are damped hard, quiet ones lightly).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dem.boundary import for_scene
from dem.boundary.base import BoundaryMeasures
from dem.boundary.micro import BoundaryCoupling, boundary_settings
from dem.contact import contact_model
from dem.dump_series import install_dump_series
from dem.engine import ClosedOnExit, setup_commands
from dem.measure import AncillaryGrid, love_weber_stress
from dem.run import Checkpoint, CheckpointSchedule, Run, input_fingerprint, types_record
from dem.scene import Numerics, Scene
from dem.state import json_ready


@dataclass
class MicroRun(ClosedOnExit):
    """A restarted model under a micro-boundary; see the module docstring.

    restart_file: LAMMPS restart of a confined state.  scene: validated scene with boundary
    'subc' | 'kubc' | 'mubc' (MUBC's kinematic axes and the alpha shape's probe radius from
    its ``boundary_settings``, dem.boundary.micro.boundary_settings).  density: grain material
    density (kg/m^3, for the inertial number).
    sigma_ref: reference confinement (Pa, > 0) setting the target boundary speed.
    setup: instead of a restart, the full list of LAMMPS set-up commands of a fresh model
    (see :meth:`from_data_file`); restart_file is then only a label and may be None.
    checkpoint: a dem.run.Checkpoint (work folder and fingerprint of the run's inputs): the run
    continues from the checkpoint it holds, if any, and :meth:`equilibrate` writes one every
    :func:`dem.run.checkpoint_interval` steps (:class:`MicroCheckpoints`; :func:`subc_confine`).
    None (the probes): no checkpoints.  Its measures are those of :class:`AggregateMeasures`.
    """

    restart_file: str
    scene: Scene  # a scene mapping given is made a Scene
    density: float
    sigma_ref: float
    log_path: str | None = None
    stress: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    velocity_gradient: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    progress: object = print
    setup: list | None = None
    types: object = None
    health_path: object = None  # where a run-health failure writes the last good state
    dump_dir: object = None  # folder of the scene's dump series (dem.dump_series); None: none
    checkpoint: object = None  # dem.run.Checkpoint of the run's work folder; None: no checkpoints

    def __post_init__(self):
        self.scene = s = Scene.of(self.scene)
        self.boundary_settings = boundary_settings(s)  # kind, kinematic axes, alpha: the scene only
        self.kind, self.kinematic_axes = self.boundary_settings.kind, self.boundary_settings.kinematic_axes
        if not self.sigma_ref > 0:
            raise ValueError(f"sigma_ref must be a positive stress (Pa), got {self.sigma_ref}")
        saved = self.checkpoint.load() if self.checkpoint is not None else None
        if saved is not None and self.setup is not None:
            raise ValueError("a MicroRun continues from a checkpoint only when it starts from a restart")
        self.run = Run(s, self.log_path, append_log=saved is not None)
        self.checkpoints = MicroCheckpoints(self, self.checkpoint)
        self.stepping = MicroStepping(self)
        if saved is not None:
            self.checkpoints.resume(saved)
            self.progress(f"[{self.kind} {s.name}] resuming from the checkpoint at step {self.step}")
        else:
            self._start(self.restart_file)
            x, r = self.coupling.positions()
            self.coupling.update(0, x, r)
            self.dumps = install_dump_series(self.engine, s, self.dump_dir)
            # a fresh force evaluation with the boundary group in place, so that the stored
            # reactions (KUBC, MUBC) and every measure are current from the start
            self.engine.run(0)
            self.reference_positions = x
            self.reference_ids = self.coupling.caps.ids
            self.measures = AggregateMeasures(self.run, self.coupling,
                                              AncillaryGrid.from_reference(x, self.reference_ids))
            self.volume0 = self.coupling.caps.volume
            self.history: list[dict] = []
        # run health (dem.health): checked at every record; default state path beside the log
        self.run.watch(f"{self.kind} {s.name}", self.density, self.d_mean, self.types,
                       last_good_path=self.health_path, start_step=self.step)
        if saved is not None:
            self.health.restore(saved["health"])
        self.checkpoints.schedule.last_step = self.step

    def _start(self, restart_file) -> None:
        """Start the engine (from ``restart_file``, or from :attr:`setup`) with the coupling
        installed, set the neighbour skin and ghost cutoff, make the coupling, run 0 and keep
        the contact virial of the state as read (:attr:`start_virial`)."""
        s, n = self.scene, self.scene.numerics
        if self.setup is not None:
            self.run.start(self.setup)
        else:
            # neighbour skin is relative to the mean diameter; read it from the restart first
            # the pair model issued again after read_restart: the scene's contact law over the types
            contact = contact_model(s, self.types) if self.types is not None else None
            self.run.start_from_restart(restart_file, contact, 1.0e-6)
        radii_probe = self.engine.gather("radius", 1)
        self.d_mean = float(2.0 * radii_probe.mean())
        self.run.set_neighbor_skin(n.neighbor_skin * self.d_mean)
        self.run.set_ghost_cutoff(float(radii_probe.max()), n.neighbor_skin * self.d_mean)
        self.coupling = BoundaryCoupling(self.engine, self.kind, stress=self.stress,
                                         velocity_gradient=self.velocity_gradient,
                                         kinematic_axes=self.kinematic_axes,
                                         alpha_radius_factor=self.boundary_settings.alpha_radius_factor,
                                         skin=n.boundary_skin, every=n.boundary_every)
        self.engine.run(0)
        # the contact virial of the state as read, before the boundary sets any velocity (KUBC
        # stops its grains, which changes the damping part of their contact forces)
        self.start_virial = self.engine.contact_virial()

    # the run's engine, step counter, damping and health (dem.run.Run), as the probe drivers read them
    engine = property(lambda self: self.run.engine)
    step = property(lambda self: self.run.step)
    health = property(lambda self: self.run.health)
    effects = property(lambda self: self.run.effects)
    time_step = property(lambda self: self.run.time_step, doc="The model's time step (s).")
    # the step of the checkpoint this job resumed from (None: a fresh start)
    resumed_at = property(lambda self: self.checkpoints.resumed_at)

    @property
    def gamma(self) -> float | None:
        """The Cundall damping coefficient in force (None: undamped scene)."""
        return self.run.gamma

    @classmethod
    def from_data_file(cls, data_file, bounds, types, scene: dict, density: float, sigma_ref: float,
                       time_step: float, log_path=None, stress=None, velocity_gradient=None,
                       progress=print, dump_dir=None, radii=None) -> "MicroRun":
        """A fresh model from a LAMMPS data file (dem.engine.write_data_file) under the scene's
        micro-boundary, with no contact history (e.g. a constructed lattice).

        bounds, types, time_step, radii: as :func:`data_file_setup`; stress (3,3) Pa and
        velocity_gradient (3,3) 1/s as for the constructor."""
        return cls(str(data_file), scene, density, sigma_ref, log_path,
                   stress=np.zeros((3, 3)) if stress is None else stress,
                   velocity_gradient=np.zeros((3, 3)) if velocity_gradient is None else velocity_gradient,
                   progress=progress, setup=data_file_setup(data_file, bounds, types, scene, time_step, radii),
                   types=types, dump_dir=dump_dir)

    def write_restart(self, path) -> np.ndarray:
        """Write a LAMMPS restart and return its contact virial, (6,) J (:meth:`dem.run.Run.write_restart`)."""
        return self.run.write_restart(path)

    # -- loads --------------------------------------------------------------------------
    def set_load(self, stress=None, velocity_gradient=None) -> None:
        """Change the applied stress (Pa) and/or velocity gradient (1/s) from now on."""
        if stress is not None:
            self.coupling.stress = np.asarray(stress, dtype=float)
        if velocity_gradient is not None:
            self.coupling.velocity_gradient = np.asarray(velocity_gradient, dtype=float)
        self.coupling.update(self.step)

    # -- measures: those of AggregateMeasures on the current surface (stresses (3,3) Pa, tension
    # positive; V m^3; F (3,3)), and the unbalanced-force ratio of the Run
    volume = property(lambda self: self.measures.volume)
    contact_stress = property(lambda self: self.measures.contact_stress)
    love_weber_stress = property(lambda self: self.measures.love_weber_stress)
    deformation_gradient = property(lambda self: self.measures.deformation_gradient)
    unbalanced_ratio = property(lambda self: self.run.unbalanced_ratio)

    # -- running ------------------------------------------------------------------------
    def advance(self, steps: int) -> None:
        """Advance ``steps`` time steps in chunks, keeping the boundary current (:class:`MicroStepping`)."""
        self.stepping.advance(steps)

    def record(self, **extra) -> dict:
        """A history row of the current state (stress tensor tension positive, mean stress
        compression positive, Pa; F; V m^3) plus ``extra``; appended and health-checked."""
        row, f = self.measures.row(self.step, self.gamma)
        row.update(extra)
        self.history.append(row)
        self._check_health(row["mean_stress_Pa"], f)
        return row

    def _check_health(self, mean_stress: float | None = None, f: np.ndarray | None = None,
                      force: bool = False) -> None:
        """Run health at this step (dem.health); mean_stress (Pa, compression positive) and F
        measured here when not given."""
        if mean_stress is None:
            mean_stress = float(-np.trace(self.contact_stress()) / 3.0)
        if f is None and self.kind == "kubc":
            f = self.deformation_gradient()
        # the inertial number only where the boundary prescribes the deformation (KUBC): under
        # tractions the rate is the aggregate's own response, judged by its kinetic energy
        self.health.check(self.step, mean_stress, self.sigma_ref, self.volume(),
                          f if self.kind == "kubc" else None, force=force)

    def equilibrate(self, max_steps: int | None = None, tolerance: float | None = None, label: str = "") -> dict:
        """Advance until the unbalanced-force ratio is below the scene tolerance; returns the
        last history row.  Raises RuntimeError naming the limit when max_steps (scene default)
        pass first.  With a :attr:`checkpoint`, a checkpoint after any advance when its step
        interval has passed; a run resumed from one inside an equilibration goes on with it
        (:meth:`MicroCheckpoints.equilibration_steps`)."""
        t0 = time.time()
        if max_steps is None:
            max_steps = self.scene.equilibrium.max_steps
        max_steps = self.checkpoints.equilibration_steps(max_steps)

        def advance(steps):
            self.advance(steps)
            self.checkpoints.maybe_write()

        def report(ratio, row):
            self.progress(f"[{self.kind} {label}] step {self.step:>8d}  p = {row['mean_stress_Pa'] / 1e6:8.4f} MPa  "
                          f"unbalanced {ratio:.2e}  boundary {row['n_boundary']}  V {row['volume_m3']:.4e} m3  "
                          f"damping {row['damping']:.2f}  wall {time.time() - t0:6.1f} s")
        _, row = self.run.equilibrate(lambda ratio: self.record(unbalanced_force_ratio=ratio, phase=label),
                                      advance, tolerance, max_steps, what=f"{self.kind} {label}",
                                      hint="raise equilibrium.max_steps or lower numerics.inertial_number",
                                      report=report)
        self.checkpoints.equilibrate_from = None
        return row

    # the grains by id and the box (dem.run.Run.state_arrays); closing the run's engine
    state_arrays = property(lambda self: self.run.state_arrays)
    close = property(lambda self: self.run.close)


class MicroStepping:
    """How a :class:`MicroRun` advances: in chunks of the scene's ``numerics.check_interval``,
    before each one the SUBC rigid motion removed, the boundary refreshed (its skin or interval
    rule), the surface dump written and the Cundall damping adapted to the boundary speed
    (``numerics.adaptive_damping``, :func:`adaptive_damping`).  micro: the MicroRun."""

    def __init__(self, micro: MicroRun):
        self.micro = micro

    def adapt_damping(self) -> None:
        """The Cundall coefficient of :func:`adaptive_damping` at the boundary grains' mean
        speed, re-issued when it moved by more than 5 %."""
        m = self.micro
        n = m.scene.numerics
        if m.gamma is None or not n.adaptive_damping:
            return
        v = m.engine.gather("v", 3)[m.coupling.caps.ids]
        box = m.engine.box()
        gamma = adaptive_damping(float(np.linalg.norm(v, axis=1).mean()), float(np.mean(box[:, 1] - box[:, 0])),
                                 m.d_mean, m.sigma_ref, m.density, n)
        if abs(gamma - m.gamma) > 0.05 * m.gamma:
            m.run.set_damping(gamma)

    def remove_rigid_motion(self) -> None:
        """SUBC: remove the aggregate's rigid-body translation and rotation (velocities only).

        A free aggregate under self-equilibrated tractions (sum sigma.A_q = 0, no moment) has
        no restoring force against rigid motion, and Cundall damping, which acts grain by
        grain on the sign of each velocity component, does not conserve momentum: the
        centre-of-mass velocity random-walks (tenths of a m/s after 1e4 steps at 5 MPa),
        moves the grains past the boundary skin and keeps the unbalanced force from falling.
        Rigid motion does not change any measure (stress, F up to a rotation, V), so it is
        removed before every chunk.  Kinematic boundaries hold the aggregate themselves.
        """
        if self.micro.kind == "subc":
            self.micro.engine.command("velocity all zero linear")
            self.micro.engine.command("velocity all zero angular")

    def advance(self, steps: int) -> None:
        """Advance ``steps`` time steps in chunks, keeping the boundary current."""
        m = self.micro
        interval = m.scene.numerics.check_interval
        done = 0
        while done < steps:
            chunk = min(interval, steps - done)
            self.remove_rigid_motion()
            needs_setup = m.measures.update(m.step)
            m.dumps.surface(m.coupling.caps)
            self.adapt_damping()
            m.run.advance(chunk, setup=needs_setup)
            done += chunk
        m.measures.update(m.step)


class MicroCheckpoints:
    """The checkpoint books of a :class:`MicroRun`: what a checkpoint holds besides the LAMMPS
    restart, the continuation from one, and an equilibration resumed inside.

    As in dem.confine: a checkpoint is taken between two checks of :meth:`MicroRun.equilibrate`
    (after an advance, before the unbalanced-force measurement), and the run then continues from
    the restart it has just written through the commands a resumed job sends (a new LAMMPS
    instance, read_restart, the coupling's fixes, run 0, the saved surface's tractions, the
    damping).  A job killed after a checkpoint and resumed so follows the uninterrupted
    trajectory bit for bit; continuing the model in memory would not (a restart read changes
    the summation order of a few contact forces, and the run carries that on).

    micro: the MicroRun; checkpoint: its dem.run.Checkpoint, or None (no checkpoints).
    ``resumed_at``: the step of the checkpoint this job resumed from (None: a fresh start);
    ``equilibrate_from``: the step the equilibration in progress at that checkpoint began.
    """

    def __init__(self, micro: MicroRun, checkpoint):
        self.micro = micro
        self.schedule = CheckpointSchedule(micro.run, checkpoint)
        self.resumed_at = None
        self.equilibrate_from = None

    def resume(self, saved: dict) -> None:
        """Start the MicroRun from a checkpoint a killed job left (``saved``, as loaded)."""
        self.continue_from(saved)
        self.resumed_at = self.micro.step
        self.equilibrate_from = saved["equilibrate_from"]

    def state(self) -> dict:
        """What the continuation needs besides the restart, as a resumed job reads it back
        (JSON round-trips floats exactly)."""
        m = self.micro
        state = {"step": m.step, "damping": m.gamma, "coupling": m.measures.books(),
                 "start_virial": m.start_virial, "reference_positions": m.reference_positions,
                 "reference_ids": m.reference_ids, "volume0": m.volume0, "history": m.history,
                 "equilibrate_from": self.equilibrate_from, "health": m.health.books()}
        return json.loads(json.dumps(json_ready(state)))

    def continue_from(self, saved: dict) -> None:
        """Continue from the checkpoint's restart and its Python-side state (:meth:`state`) on
        the run's current engine (a new one)."""
        m = self.micro
        m._start(self.schedule.checkpoint.restart)
        m.run.step = int(saved["step"])
        m.start_virial = np.asarray(saved["start_virial"], dtype=float)
        m.reference_positions = np.asarray(saved["reference_positions"], dtype=float).reshape(-1, 3)
        m.reference_ids = np.asarray(saved["reference_ids"], dtype=np.int64)
        m.measures = AggregateMeasures(m.run, m.coupling,
                                       AncillaryGrid.from_reference(m.reference_positions, m.reference_ids))
        m.measures.restore(saved["coupling"])
        if saved["damping"] is not None:
            # the restart's model has the scene's damping; re-issued after the coupling's fixes
            m.run.set_damping(float(saved["damping"]))
        m.dumps = install_dump_series(m.engine, m.scene, m.dump_dir)
        m.engine.run(0)
        m.volume0 = float(saved["volume0"])
        m.history = saved["history"]
        m.run.needs_setup = True

    def maybe_write(self) -> bool:
        """Write a checkpoint when its step interval (:func:`dem.run.checkpoint_interval`) has
        passed, and continue from it; True when it did."""
        m = self.micro
        if not self.schedule.due(m.engine.natoms):
            return False
        m._check_health(force=True)  # a checkpoint holds a state that passed
        self.schedule.write(self.state(), self.continue_from)
        return True

    def equilibration_steps(self, max_steps: int) -> int:
        """The step budget of an equilibration starting now: ``max_steps``, less the steps done
        before the checkpoint when this is the first call of a job resumed inside one."""
        m = self.micro
        if self.equilibrate_from is not None and self.resumed_at is not None and m.step == self.resumed_at:
            return max_steps - (m.step - self.equilibrate_from)
        self.equilibrate_from = m.step
        return max_steps


class AggregateMeasures(BoundaryMeasures):
    """The micro-boundary's live measures (:class:`dem.boundary.base.BoundaryMeasures`): what a
    :class:`MicroRun` measures on its aggregate, on the run's current engine.

    run: the dem.run.Run; coupling: its dem.boundary.micro.BoundaryCoupling (surface caps,
    boundary reactions; its per-chunk surface update and its books are this boundary's);
    grid: the dem.measure.AncillaryGrid fitted to the reference surface.  Stress tensors (3,3)
    Pa, tension positive; :meth:`stress` is the contact-based average.
    """

    def __init__(self, run: Run, coupling: BoundaryCoupling, grid: AncillaryGrid):
        self.run, self.coupling, self.grid = run, coupling, grid

    def update(self, step: int) -> bool:
        """The surface again when the grains moved past the skin or its step interval is due
        (BoundaryCoupling.maybe_update); True when the next run must set up again."""
        return self.coupling.maybe_update(step) and self.coupling.needs_setup_after_update

    def books(self) -> dict:
        return self.coupling.books()

    def restore(self, books: dict) -> None:
        self.coupling.restore(books)

    def stress(self) -> np.ndarray:
        return self.contact_stress()

    def volume(self) -> float:
        """Current enclosed volume V (m^3) of the alpha-shape surface at the last update."""
        return float(self.coupling.caps.volume)

    def contact_stress(self) -> np.ndarray:
        """Contact-based average stress over the grains (3,3) Pa, tension positive.

        sigma = (1/V) sum_p sum_c f_c (x) (x_c - x_p): every force on every grain times its
        lever from the grain centre.  Grain-grain contacts give the contact virial
        sum f_c (x) l_c (:meth:`dem.engine.Engine.contact_virial`); a boundary grain q
        also carries the boundary force f_q acting at its surface point x_q, lever x_q - x_q^c.
        Without that term the average would refer to the volume enclosed by the boundary
        grains' centres instead of the surface.  In static equilibrium this equals the
        Love-Weber stress of the boundary forces exactly, so the two agree only as far as
        the aggregate is in equilibrium.
        """
        engine = self.run.engine
        xx, yy, zz, xy, xz, yz = engine.contact_virial()
        internal = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        caps = self.coupling.caps
        centres = engine.gather("x", 3)[caps.ids]
        lever = np.einsum("qi,qj->ij", self.coupling.boundary_reaction(), caps.centroid - centres)
        total = internal + 0.5 * (lever + lever.T)
        return total / self.volume()

    def love_weber_stress(self) -> np.ndarray:
        """(1/V) sum_q f_q (x) x_q of the boundary forces at their surface points (eq. 4.48), (3,3) Pa."""
        caps = self.coupling.caps
        return love_weber_stress(self.coupling.boundary_reaction(), caps.centroid, caps.volume).stress

    def deformation_gradient(self) -> np.ndarray:
        """F (3,3) of the boundary grains' current positions against the reference surface."""
        x, _ = self.coupling.positions()
        return self.grid.deformation_gradient(x)

    def row(self, step: int, gamma: float | None) -> tuple[dict, np.ndarray]:
        """(history row at ``step``, F (3,3)): V (m^3), boundary grains and updates, kinetic
        energy (J), the Cundall coefficient ``gamma`` (0 when None), the stress tensor (Pa,
        tension positive), its mean ``mean_stress_Pa`` (compression positive) and F."""
        sigma = self.contact_stress()
        f = self.deformation_gradient()
        caps = self.coupling.caps
        row = {"step": step, "volume_m3": self.volume(), "n_boundary": int(caps.n_boundary),
               "boundary_updates": self.coupling.n_updates,
               "kinetic_energy_J": self.run.engine.compute_scalar("kinetic"),
               "damping": gamma if gamma is not None else 0.0,
               "mean_stress_Pa": float(-np.trace(sigma) / 3.0)}
        for i, a in enumerate("xyz"):
            for j, b in enumerate("xyz"):
                if j >= i:
                    row[f"stress_{a}{b}_Pa"] = float(sigma[i, j])
                row[f"F_{a}{b}"] = float(f[i, j])
        return row, f


def data_file_setup(data_file, bounds, types, scene: Scene | dict, time_step: float, radii=None) -> list[str]:
    """The LAMMPS set-up commands of a fresh model from a data file (dem.engine.write_data_file)
    under the scene's micro-boundary (:meth:`MicroRun.from_data_file`): bounds (3,2) m, types
    dem.engine.AtomTypes, time_step s; neighbour skin from the grains' radii ((N,) m in the
    file's order, default read from the file; under MPI give them: only rank 0 writes the file,
    so another rank may read it before it is complete)."""
    scene = Scene.of(scene)
    radii = _data_file_radii(data_file) if radii is None else np.asarray(radii, dtype=float)
    skin = scene.numerics.neighbor_skin * 2.0 * float(radii.mean())
    cmds = setup_commands(for_scene(scene), np.asarray(bounds, dtype=float), str(data_file), types,
                          scene.effects, scene.numerics, time_step, skin,
                          scene.cohesion, scene.rolling,
                          contact=contact_model(scene, types))
    return cmds


def adaptive_damping(boundary_speed: float, size: float, d_mean: float, sigma_ref: float, density: float,
                     numerics: Numerics | dict) -> float:
    """Cundall coefficient clamp((v_b / v_t)^4, damping_min, damping) for a mean boundary-grain
    speed v_b (m/s) against v_t = I sqrt(sigma_ref / rho) size / (2 d_mean), the boundary speed
    at the scene's inertial number I over an aggregate of ``size`` (m); d_mean: m, sigma_ref: Pa,
    density: kg/m^3 (module docstring)."""
    n = Numerics.of(numerics)
    v_t = n.inertial_number * math.sqrt(sigma_ref / density) * size / (2.0 * d_mean)
    return min(n.damping, max(n.damping_min, (boundary_speed / v_t) ** 4))


def _data_file_radii(path) -> np.ndarray:
    """Radii (m) from the Atoms section of a data file written by dem.engine.write_data_file."""
    with open(path) as fh:
        lines = fh.read().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Atoms")) + 2
    rows = [line.split() for line in lines[start:] if line.strip()]
    return 0.5 * np.array([float(r[2]) for r in rows])


def isotropic(sigma_c: float) -> np.ndarray:
    """Cauchy stress (3,3) of an isotropic compression sigma_c > 0 (tension positive)."""
    return -float(sigma_c) * np.eye(3)


def subc_fingerprint(restart_file, scene: dict, sigma_c: float, density: float, types) -> str:
    """Hash of everything a SUBC confinement depends on: the bytes of the box-confined restart,
    the scene's physics (its health limits and dump series watch the run without changing it),
    sigma_c (Pa), the density (kg/m^3) and the atom types.  A checkpoint resumes only the same run."""
    return input_fingerprint(scene, float(sigma_c), float(density), types_record(types), files=[restart_file])


def subc_confine(restart_file, scene: dict, sigma_c: float, density: float, log_path=None, progress=print, *,
                 types, dump_dir=None, workdir=None):
    """Replace the walls of a box-confined state by SUBC at sigma_c I and equilibrate.

    types: the model's dem.engine.AtomTypes, required: the pair model is issued again after
    the restart is read, without which a restart can come back with wrong contact forces
    (dem.engine.restart_commands).  dump_dir: folder of the scene's dump series (None: none).
    workdir: the job's work folder (the rule's ``<state>.work``): a checkpoint every
    dem.run.checkpoint_interval steps, and a job killed after one resumes from it with the
    uninterrupted trajectory bit for bit (:class:`MicroCheckpoints`); the caller removes the
    folder (dem.run.clear_workdir) once its outputs are written.  None: no checkpoints.
    Returns (MicroRun still open, final history row).  The caller writes outputs and closes.
    """
    checkpoint = None
    if workdir is not None:
        workdir = Path(workdir)
        workdir.mkdir(parents=True, exist_ok=True)
        checkpoint = Checkpoint(workdir, subc_fingerprint(restart_file, scene, sigma_c, density, types))
    run = MicroRun(str(restart_file), scene, density, sigma_c, log_path, stress=isotropic(sigma_c),
                   progress=progress, types=types, dump_dir=dump_dir, checkpoint=checkpoint)
    try:
        if run.resumed_at is None:
            run.record(unbalanced_force_ratio=math.nan, phase="start")
        final = run.equilibrate(label="SUBC confinement")
    except BaseException:
        run.close()
        raise
    return run, final
