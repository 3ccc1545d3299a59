"""Confinement of a realization to an isotropic stress sigma_c (dissertation ch. 3, step 3).

Two ways, one servo:

* ``walls`` — grains placed loose in a box of six fixed, frictionless granular walls and
  compacted by *internal compaction*: all radii grow by a common factor, the growth rate set
  each check interval from the error between the mean wall stress and sigma_c.  When the
  servo has converged, the whole configuration (box, positions, radii) is rescaled so that
  the radii are the sampled ones again; Hertz contacts make stress independent of such a
  similarity transformation (F ~ E* sqrt(R) delta^(3/2) scales as length^2, like the area it
  acts on), so the state stays at sigma_c, and the hold resumes until equilibrium.
* ``periodic`` — grains placed loose in a periodic cell at their sampled radii; the cell is
  shrunk by ``fix deform/pressure`` on each normal stress component (normalized proportional
  gain, ``max/rate`` cap), so radii never change.

Servo (both): strain-rate magnitude min(rate_max, rate_qs |e| / band), e = (sigma_c - p)/sigma_c,
with rate_qs = I sqrt(sigma_c / rho) / d_mean the rate at which the inertial number at the
target stress equals the scene's bound I, and rate_max = rate_qs, or gas_rate_factor x rate_qs
while the packing carries less than 1 % of sigma_c (a granular gas has no inertial-number
constraint).  Equilibrium: |e| below the stress tolerance and the unbalanced-force ratio
(mean resultant force on grains / mean contact normal force, measured without Cundall
damping) below its tolerance.

Sign convention (:mod:`dem.measure`): stress tensors and the ``stress_xx_Pa`` ...
``stress_yz_Pa`` columns are tension positive (negative diagonal under confinement); the mean
stress p = ``mean_stress_Pa`` = -tr/3 and ``sigma_c`` are compression positive.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dem.boundary import Periodic, Walls, check_boundary, for_scene
from dem.boundary.periodic import CellMeasures
from dem.boundary.walls import WallBox
from dem.contact import contact_model
from dem.dump_series import install_dump_series, series_dir
from dem.engine import AtomTypes, check_effects, mass_scaling, setup_commands, write_data_file
from dem.material import Material, bin_atom_types
from dem.measure import STRESS_COMPONENTS, mean_stress, stress_components
from dem.placement import cube_edge_for_solid_fraction, random_sequential_placement
from dem.run import Checkpoint, CheckpointSchedule, Run, clear_workdir, input_fingerprint
from dem.scene import Scene

GAS_STRESS_FRACTION = 0.01  # below this fraction of sigma_c the packing counts as a gas


@dataclass
class ConfinementResult:
    """Final state arrays (ordered by grain id), a one-row summary, the servo history, the
    commands sent to LAMMPS, and the final contact virial ((6,) J, dem.engine.Engine.contact_virial)."""

    arrays: dict
    summary: dict
    history: list = field(default_factory=list)
    commands: list = field(default_factory=list)
    contact_virial: np.ndarray | None = None


def servo_strain_rate(error: float, p: float, sigma_c: float, numerics: dict, d_mean: float,
                      density: float) -> tuple[float, float]:
    """(signed compaction strain rate, its cap) in 1/s (positive compresses) for a relative error."""
    rate_qs = numerics.inertial_number * math.sqrt(sigma_c / density) / d_mean
    rate_max = rate_qs * (numerics.gas_rate_factor if p < GAS_STRESS_FRACTION * sigma_c else 1.0)
    return math.copysign(min(rate_max, rate_max * abs(error) / numerics.servo_band), error), rate_max


def fingerprint(realization: dict, scene: dict, sigma_c: float, property_bins: dict, seed: int) -> str:
    """Hash of everything a confinement depends on (dem.run.input_fingerprint): the realization's
    arrays, the scene's physics, sigma_c (Pa), the property bins and the placement seed.  A
    checkpoint resumes only the same run."""
    return input_fingerprint(scene, float(sigma_c), property_bins, int(seed), arrays=[realization])


class _Confinement:
    """One confinement run: a servo driving one :class:`dem.run.Run` (``run``), with the
    measurement commands it defined, its checkpoints (``schedule``, a dem.run.CheckpointSchedule)
    and the actuator the servo drives (``compaction``, :class:`Compaction`); its summary row is
    :func:`confinement_summary`."""

    def __init__(self, realization: dict, material: Material, scene: dict, sigma_c: float,
                 property_bins: dict, seed: int, workdir: Path, log_path, progress, dump_dir=None):
        self.scene = scene = Scene.of(scene)
        self.sigma_c, self.material, self.dump_dir = float(sigma_c), material, dump_dir
        self.numerics, self.equilibrium = scene.numerics, scene.equilibrium
        check_boundary(scene, Walls.names + Periodic.names, "confinement needs")
        self.boundary = scene.boundary  # its name, for the progress lines and the summary row
        # walls compact by radius growth inside fixed walls, a periodic cell by deforming the cell
        self.walled = isinstance(for_scene(scene), Walls)
        check_effects(scene.effects, for_scene(scene))  # before any file is touched; the Run keeps them
        self.progress = progress
        self.radii_true = 0.5 * np.asarray(realization["diameter"], dtype=float)
        if len(self.radii_true) < 2:
            raise ValueError("confinement needs at least 2 grains")
        self.d_mean = float(2.0 * self.radii_true.mean())
        types, youngs, friction = bin_atom_types(realization["youngs_modulus"],
                                                 realization["friction_angle_deg"],
                                                 property_bins["youngs_modulus"], property_bins["friction"])
        self.atom_types = types
        self.types = AtomTypes(youngs, friction, material.poisson_ratio, material.restitution)
        self.contact = contact_model(scene, self.types)
        rng = np.random.default_rng(seed)
        n = self.numerics
        if self.walled:
            edge = cube_edge_for_solid_fraction(self.radii_true, n.target_solid_fraction)
            self.multiplier = (n.initial_solid_fraction / n.target_solid_fraction) ** (1.0 / 3.0)
        else:
            edge = cube_edge_for_solid_fraction(self.radii_true, n.initial_solid_fraction)
            self.multiplier = 1.0
        radii0 = self.radii_true * self.multiplier
        self.densities, self.r_time_step = mass_scaling(self.radii_true, material.density,
                                                        n.mass_scaling_quantile)
        self.history: list[dict] = []
        self.compaction = Compaction(self)
        workdir.mkdir(parents=True, exist_ok=True)
        self.checkpoint = Checkpoint(workdir, fingerprint(realization, scene, sigma_c, property_bins, seed))
        self.log_path = log_path
        saved = self.checkpoint.load()
        self.run = Run(scene, log_path, append_log=saved is not None)
        self.walls = (WallBox(self.run, self.types, self.contact, scene.wall_friction)
                      if self.walled else None)
        if saved is not None:
            self._continue_from(saved)
            self.progress(f"[confine {self.boundary}] resuming from the checkpoint at step {self.step}")
        else:
            positions = random_sequential_placement(radii0, edge, rng, periodic=not self.walled)
            self.bounds = np.array([[0.0, edge]] * 3)
            data_file = workdir / "initial.data"
            write_data_file(data_file, positions, radii0, types, self.densities, self.bounds, self.types.n_types)
            self.dt = self.compaction.time_step()
            self.run.start(setup_commands(
                self.run.boundary, self.bounds, str(data_file), self.types, self.effects, self.numerics,
                self.dt, n.neighbor_skin * self.d_mean, scene.cohesion, scene.rolling,
                contact=self.contact))
        self._define_measures()
        self.schedule = CheckpointSchedule(self.run, self.checkpoint)  # from this step on
        self.run.watch(f"confine {self.boundary}", material.density, self.d_mean, self.contact,
                       last_good_path=workdir / "last_good.h5", start_step=self.step)
        if saved is not None:
            self.health.restore(saved["health"])

    # the run's engine, step counter, health and effects (dem.run.Run)
    engine = property(lambda self: self.run.engine)
    step = property(lambda self: self.run.step)
    health = property(lambda self: self.run.health)
    effects = property(lambda self: self.run.effects)

    # -- checkpoints ------------------------------------------------------------------------
    # A checkpoint is taken at the top of the servo loop, and the run then continues from the
    # file it has just written, through the same commands a resumed job sends (a new LAMMPS
    # instance, read_restart, the pair model and fixes issued again, run 0).  A job killed after
    # a checkpoint and resumed therefore follows the uninterrupted trajectory bit for bit.
    # Continuing the in-memory model instead would not: re-reading a restart changes the
    # summation order of a few contact forces (1e-13 relative), and a confinement is chaotic
    # enough to carry that to a different final packing (300 grains at 1 MPa: porosity
    # 0.380-0.400 over 16 such perturbations of one run).

    def _continue_from(self, saved: dict) -> None:
        """Continue from the checkpoint's LAMMPS restart and servo state (on a new engine)."""
        self.run.step, self.multiplier, self.dt = saved["step"], saved["multiplier"], saved["dt"]
        self.bounds = np.asarray(saved["bounds"])
        self.history = saved["history"]
        skin = self.numerics.neighbor_skin * self.d_mean
        self.run.start_from_restart(self.checkpoint.restart, self.contact, skin, bounds=self.bounds)
        self.run.set_ghost_cutoff(float(self.radii_true.max() * self.multiplier), skin)
        self.engine.command(f"timestep {self.dt:.10g}")
        self.compaction.continued(self.step)
        self.run.needs_setup = True
        self._continued_at = self.step

    def _maybe_checkpoint(self) -> bool:
        """Write a checkpoint when its step interval (dem.run.checkpoint_interval) has passed and
        continue from it; True when it did (the caller then starts the model as a resumed run does)."""
        if not self.schedule.due(len(self.radii_true)) or self.step == self._continued_at:
            # (the state at the step a run continued from is that checkpoint already; writing
            # and reading it again would change a few forces in their last bit)
            return False
        self._check_health(self.stress(), force=True)  # a checkpoint holds a state that passed
        # the state as a resumed job reads it back (JSON round-trips floats exactly); taken from
        # memory, not from the file, which under MPI only rank 0 writes
        state = json.loads(json.dumps({"step": self.step, "multiplier": self.multiplier, "dt": self.dt,
                                       "bounds": self.bounds.tolist(), "history": self.history,
                                       "health": self.health.books()}))
        self.schedule.write(state, self._continue_from)
        self._define_measures()
        return True

    # -- measurement ----------------------------------------------------------------------
    def _define_measures(self):
        """The walls' force sums and the scene's dump series (again on every engine)."""
        self.dumps = install_dump_series(self.engine, self.scene, self.dump_dir)
        if self.walls is not None:
            self.walls.place(self.bounds)
            self.walls.define_measures()
        # the boundary's live measures (dem.boundary.base.BoundaryMeasures) on this engine
        self.boundary_measures = self.walls if self.walls is not None else CellMeasures(self.run)

    def stress(self) -> np.ndarray:
        """Current stress (Pa, tension positive): (6,) xx yy zz xy xz yz, as the boundary
        measures it: walls, the walls' (:meth:`WallBox.stress`); periodic, the contact stress
        of the cell (:meth:`dem.boundary.periodic.CellMeasures.stress`)."""
        return stress_components(self.boundary_measures.stress())

    def volume(self) -> float:
        box = self.engine.box()
        return float(np.prod(box[:, 1] - box[:, 0]))

    def unbalanced_ratio(self) -> float:
        return self.run.unbalanced_ratio()

    _continued_at = None  # the step of the checkpoint this run last continued from

    def record(self, sigma, error, rate, unbalanced=math.nan):
        row = {"step": self.step, "time_step_s": self.dt, "mean_stress_Pa": mean_stress(sigma),
               "stress_error": error, "strain_rate_per_s": rate, "radius_multiplier": self.multiplier,
               "volume_m3": self.volume(), "kinetic_energy_J": self.engine.compute_scalar("kinetic"),
               "unbalanced_force_ratio": unbalanced}
        for k, name in enumerate(STRESS_COMPONENTS):
            row[f"stress_{name}_Pa"] = float(sigma[k])
        self.history.append(row)
        self._check_health(sigma)

    def _check_health(self, sigma, force: bool = False) -> None:
        """Run health at this step (dem.health): walls measure the box of the walls and, for the
        strain rate, its size in grain radii (radius growth compacts like a shrinking box)."""
        if self.walled:
            lengths = self.bounds[:, 1] - self.bounds[:, 0]
            cell = lengths / self.multiplier
        else:
            box = self.engine.box()
            lengths = cell = box[:, 1] - box[:, 0]
        self.health.d_mean = self.d_mean * self.multiplier
        self.health.check(self.step, mean_stress(sigma), self.sigma_c, float(np.prod(lengths)), cell,
                          force=force)

    def servo(self) -> None:
        """The servo loop to equilibrium at sigma_c (the module docstring gives the law)."""
        tol_s, tol_u = self.equilibrium.stress_tolerance, self.equilibrium.unbalanced_force_tolerance
        interval, max_steps = self.numerics.check_interval, self.equilibrium.max_steps
        self.engine.run(0)
        t0, last_report = time.time(), -1.0
        while True:
            if self._maybe_checkpoint():
                self.engine.run(0)  # what servo() of a resumed job starts with
            sigma = self.stress()
            p = mean_stress(sigma)
            error = (self.sigma_c - p) / self.sigma_c
            converged = abs(error) < tol_s
            unbalanced = math.nan
            if converged:
                unbalanced = self.unbalanced_ratio()
                if unbalanced < tol_u:
                    if self.walled and abs(self.multiplier - 1.0) > 1e-3:
                        self.record(sigma, error, 0.0, unbalanced)
                        self.compaction.rescale_to_sampled_radii()
                        self.run.advance(interval, setup=True)
                        continue
                    self.record(sigma, error, 0.0, unbalanced)
                    break
            if self.step >= max_steps:
                raise RuntimeError(
                    f"confinement of {len(self.radii_true)} grains to {self.sigma_c:.4g} Pa did not reach "
                    f"equilibrium in {max_steps} steps (stress error {error:+.3%}, unbalanced force ratio "
                    f"{unbalanced:.3g}); raise equilibrium.max_steps or numerics.inertial_number in scene "
                    f"'{self.scene.name}'")
            rate, rate_max = servo_strain_rate(error, p, self.sigma_c, self.numerics, self.d_mean,
                                               self.material.density)
            self.record(sigma, error, rate, unbalanced)
            if time.time() - last_report > 5.0:
                last_report = time.time()
                self.progress(f"[confine {self.boundary}] step {self.step:>9d}  p = {p / 1e6:9.4f} MPa  "
                              f"error {error:+.2e}  unbalanced {unbalanced:.2e}  wall {last_report - t0:6.1f} s")
            changed = self.compaction.apply_rate(rate, rate_max, interval)
            self.run.advance(interval, setup=changed)


def confinement_summary(conf: _Confinement) -> dict:
    """The one-row summary of a finished confinement (after a final health check): stress
    (Pa, tension positive; its mean ``mean_stress_Pa`` compression positive), porosity,
    coordination, window size (m), steps, time step (s), grains lost, the mass scaling and the
    run health's summary."""
    sigma = conf.stress()
    conf._check_health(sigma, force=True)
    volume = conf.volume()
    solid = (4.0 / 3.0) * math.pi * float(np.sum((conf.radii_true * conf.multiplier) ** 3))
    box = conf.engine.box()
    row = {
        "boundary": conf.boundary,
        "n_grains": int(len(conf.radii_true)),
        "sigma_c_Pa": conf.sigma_c,
        "mean_stress_Pa": mean_stress(sigma),
        "porosity": 1.0 - solid / volume,
        "coordination_number": conf.engine.compute_scalar("coordination"),
        "window_size_m": float(np.mean(box[:, 1] - box[:, 0])),
        "unbalanced_force_ratio": conf.history[-1]["unbalanced_force_ratio"],
        "steps": conf.step,
        "time_step_s": conf.dt,
        "radius_multiplier": conf.multiplier,
        "lost_atoms": len(conf.radii_true) - conf.engine.natoms,
        "mass_scaling_quantile": conf.numerics.mass_scaling_quantile,
        "added_mass_fraction": float(np.sum((conf.densities - conf.material.density) * conf.radii_true ** 3)
                                     / np.sum(conf.material.density * conf.radii_true ** 3)),
    }
    for k, name in enumerate(STRESS_COMPONENTS):
        row[f"stress_{name}_Pa"] = float(sigma[k])
    row.update(conf.health.summary())
    return row


class Compaction:
    """The actuator of the confinement servo: how a strain rate compacts the packing (module
    docstring).  ``walls``: internal compaction, every radius grown by exp(rate steps dt) (rate
    1/s, positive compresses), the time step following the radii; ``periodic``: one
    ``fix deform/pressure`` on the three normal stresses, re-issued when its rate cap changes.

    conf: the confinement (its run, radius multiplier, time step ``dt`` s, walls and bounds).
    ``deform_id``: the deform fix's ID; ``deform_rate_max``: the rate cap of the fix in place
    (1/s; None: no fix on the current engine).
    """

    def __init__(self, conf: "_Confinement"):
        self.conf = conf
        self.deform_id, self.deform_rate_max = "deform_pressure", None

    def continued(self, step: int) -> None:
        """The model continues from the checkpoint at ``step`` on a new engine."""
        # a restart carries the deform fix's own restart data; a fix of the same ID defined after
        # read_restart would take it up and reset its box reference, so each continuation names
        # its fix after its step
        self.deform_id, self.deform_rate_max = f"deform_pressure_{step}", None

    def time_step(self) -> float:
        """The pair model's time step (s) at the current radius multiplier."""
        c = self.conf
        return c.contact.time_step(c.r_time_step * c.multiplier, c.material.density, c.numerics.dt_safety)

    def apply_rate(self, rate: float, rate_max: float, steps: int) -> bool:
        """Set the compaction for the next chunk of ``steps`` at ``rate`` (1/s) capped at
        ``rate_max``; True when the model changed (needs re-setup)."""
        c = self.conf
        if c.walled:
            factor = math.exp(rate * steps * c.dt)
            c.engine.scale_radii(factor)
            c.multiplier *= factor
            c.dt = self.time_step()
            c.engine.command(f"timestep {c.dt:.10g}")
            return True
        if rate_max != self.deform_rate_max:
            # fix deform/pressure runs the same proportional law every step:
            # rate = gain |e| capped at max/rate, with gain = rate_max / band.
            if self.deform_rate_max is not None:
                c.engine.command(f"unfix {self.deform_id}")
            gain = rate_max / c.numerics.servo_band
            parts = " ".join(f"{a} pressure {c.sigma_c:.10g} {gain:.10g}" for a in "xyz")
            c.engine.command(f"fix {self.deform_id} all deform/pressure 1 {parts} "
                             f"normalize/pressure yes max/rate {rate_max:.10g} remap x")
            self.deform_rate_max = rate_max
            return True
        return False

    def rescale_to_sampled_radii(self) -> None:
        """Similarity transformation that restores the sampled radii (walls only)."""
        c = self.conf
        s = 1.0 / c.multiplier
        centre = c.bounds.mean(axis=1, keepdims=True)
        c.bounds = centre + (c.bounds - centre) * s
        c.engine.command(f"change_box all x scale {s:.15g} y scale {s:.15g} z scale {s:.15g} remap")
        c.engine.scale_radii(s)
        c.multiplier = 1.0
        c.walls.move_to(c.bounds)
        c.dt = self.time_step()
        c.engine.command(f"timestep {c.dt:.10g}")


def confine(realization: dict, material: Material, scene: dict, sigma_c: float, property_bins: dict,
            seed: int, workdir, log_path=None, restart_path=None, progress=None, dump_dir=None) -> ConfinementResult:
    """Confine one realization to sigma_c (Pa) as the scene says ('walls' or 'periodic').

    realization: dict of (N,) arrays ``diameter`` (m), ``youngs_modulus`` (Pa),
    ``friction_angle_deg`` and anything else per grain (carried through to the state).
    property_bins: {'youngs_modulus': k_E, 'friction': k_mu} atom-type bin counts.
    seed: placement seed.  dump_dir: folder of the scene's dump series (dem.dump_series; None:
    none).  Returns the final state, its summary row and the servo history.
    """
    progress = progress or (lambda msg: print(msg, file=sys.stdout, flush=True))
    wall0 = time.time()
    run = _Confinement(realization, material, scene, sigma_c, property_bins, seed, Path(workdir),
                       log_path, progress, dump_dir)
    try:
        with run.health.guard():
            run.servo()
        summary = confinement_summary(run)  # its final health check also stops on lost grains
        summary["wall_time_s"] = time.time() - wall0
        state = run.engine.state_arrays()
        # what a read of the restart must give back (dem.engine.check_restart_read); the last
        # force evaluation is the equilibrium check's
        contact_virial = run.engine.contact_virial()
        if restart_path is not None:
            run.engine.command(f"write_restart {restart_path}")
        order = state["id"] - 1
        arrays = {k: v for k, v in state.items()}
        for key, values in realization.items():
            arrays[key] = np.asarray(values)[order]
        arrays["box"] = run.engine.box()
        arrays["type_youngs_modulus"] = run.types.youngs_modulus
        arrays["type_friction"] = run.types.friction_coefficient
        summary["lammps_version"] = run.engine.version
        progress(f"[confine {run.boundary}] done: p = {summary['mean_stress_Pa'] / 1e6:.4f} MPa, porosity "
                 f"{summary['porosity']:.4f}, Z = {summary['coordination_number']:.2f}, "
                 f"{summary['steps']} steps, {summary['wall_time_s']:.1f} s")
        return ConfinementResult(arrays, summary, run.history, list(run.engine.commands), contact_virial)
    finally:
        run.run.close()


PLACEMENT_STREAM = 3


def run_confinement_rule(realization_path, study: dict, material_path, scene: dict, sigma_c: float,
                         realization: int, outputs: dict, log_path) -> ConfinementResult:
    """Rule entry point: read a realization, confine it, write state, restart, summary, history.

    outputs: paths 'state' (HDF5), 'restart' (LAMMPS restart), 'summary' (one-row CSV),
    'history' (servo time series CSV).  The LAMMPS log goes to ``<log>.lammps`` and the
    commands sent to LAMMPS to ``<log>.in``, beside the rule's log.
    """
    from dem.provenance import logging_to, provenance
    from dem.state import atomic_path, read_state, write_state, write_text
    from dem.tables import write_table

    with logging_to(log_path):
        grains, attrs = read_state(realization_path)
        n = len(grains["diameter"])
        material = Material.from_yaml(material_path)
        seed = int(np.random.SeedSequence([study["seed"], PLACEMENT_STREAM, n, realization]).generate_state(1)[0])
        workdir = Path(outputs["state"]).with_suffix(".work")
        with atomic_path(outputs["restart"]) as restart_tmp:
            result = confine(grains, material, scene, sigma_c, study["property_bins"], seed, workdir,
                             log_path=f"{log_path}.lammps", restart_path=restart_tmp,
                             dump_dir=series_dir(outputs["state"]))
        write_text(f"{log_path}.in", "\n".join(result.commands) + "\n")
        meta = provenance(study, scene, seed=seed, n_grains=n, realization=realization, sigma_c_Pa=sigma_c,
                          lammps_version=result.summary["lammps_version"])
        write_state(outputs["state"], result.arrays, {**meta, "summary": result.summary,
                                                      "contact_virial_J": json.dumps(result.contact_virial.tolist())})
        row = {"study": study["study"], "realization": realization, **result.summary}
        write_table(outputs["summary"], [row])
        write_table(outputs["history"], result.history)
        clear_workdir(workdir)
    return result
