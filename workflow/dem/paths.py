"""Finite-strain loading paths of a periodic cell (dissertation ch. 5, "Ensemble Averaged Finite
Strain Response"): isotropic compression with unload–reload, and confined triaxial compression
(CTC), optionally with grain crushing (:mod:`dem.fragmentation`).

A :class:`PeriodicPath` continues a confined periodic state from its LAMMPS restart (written by
``dem.confine.confine(..., restart_path=...)``) and drives the cell with one
``fix deform/pressure`` at a time (LAMMPS allows only one deform-type fix):

* isotropic stage to a target mean stress p_t (loading or unloading): every normal component
  is pressure-controlled toward p_t with the proportional law of the confinement servo,
  strain-rate cap r_cap = I sqrt(p / rho) / d_mean evaluated at the *current* stress
  p = min(measured, p_t) (floored at ``GAS_STRESS_FRACTION`` p_t), so the inertial number stays
  at the scene's bound I all along the path, not only at its end; gain r_cap / servo_band.
  The fix is re-issued when the cap has moved by more than ``RATE_REISSUE`` (relative).
  A stage ends at equilibrium: every |sigma_ii - p_t| / p_t below the stress tolerance, the unbalanced-force
  ratio below its tolerance, and (with crushing) a breakage check that finds no broken grain.
* CTC: isotropic stage to sigma_c, then the axial (z) direction shortened at the constant true
  strain rate r_a = I sqrt(sigma_c / rho) / d_mean (``z trate``), x and y pressure-controlled at
  sigma_c with a stiffer servo (cap ``lateral_rate_factor`` r_a, band ``lateral_servo_band``);
  the axial stress only grows, so the inertial number only falls below I.

Measures (one history row every ``record_every`` steps, and at every stage end):

* stress: the contact stress of the cell (``compute pressure ... virial``), *averaged over the
  steps since the last row* (``fix ave/time``, every step); columns ``stress_xx_Pa`` ...
  ``stress_yz_Pa``, tension positive (the convention of :mod:`dem.measure`: negative diagonal
  under compression), mean stress ``mean_stress_Pa`` = -tr/3 (compression positive);
* strain from the cell: F = diag(L / L0) with L0 the cell of the confined state read from the
  restart; log strains e_i = ln(L_i / L0_i); ``volumetric_strain`` = -sum e_i and
  ``axial_strain`` = -e_z (compression positive); in CTC also ``shear_axial_strain`` and
  ``shear_volumetric_strain`` from the cell at the start of axial loading;
* ``q_Pa`` = sigma_xx - sigma_zz, the axial minus the lateral compression (principal stress
  difference, compression positive as the dissertation plots it; the cell is loaded along its
  axes), ``q_lateral_mean_Pa`` = (sigma_xx + sigma_yy)/2 - sigma_zz, and in CTC
  ``lateral_error_x``/``_y`` = -sigma_ii / sigma_c - 1 (chunk averages);
* ``porosity`` = 1 - (sum of sphere volumes) / cell volume (with crushing under the
  ``keep_density`` rule the unresolved fines are not in it: they are off the DEM); with
  crushing also ``total_porosity``, which counts the intra-granular pores of grains with a
  ``crushing.internal_porosity`` as pore space (:meth:`dem.fragmentation.Fragmentation.solid_volume`);
* ``time_s``: simulated time since the restart; ``kinetic_energy_J``; grain count;
* with ``energy_every`` (the energy audit, :class:`EnergyAudit`): the energy books
  ``work_J``, ``stored_normal_J``, ``stored_tangential_J``, ``kinetic_J``,
  ``dissipated_cundall_J``, ``dissipated_viscous_normal_J``, ``dissipated_tangential_J``
  (plus ``tangential_work_J``, ``sliding_work_J``), ``dissipated_crushing_J`` (energy removed
  by grain replacements; 0 without crushing), and the closure in the summary
  (``energy_relative_residual`` ...).

Resumable: with a work folder (``PeriodicPath(..., workdir=...)``; the rule's is
``<history>.work``) a path writes a checkpoint at the end of every stage and every
:func:`dem.run.checkpoint_interval` steps within one, continues from it as a killed and rerun job does,
and so resumes bit for bit (:class:`PathCheckpoints`).

Under MPI every rank runs the same path; the crushing, the energy audit and the records read
every rank's grains and contacts (:meth:`dem.engine.Engine.all_atoms`, ``all_rows``), and
only rank 0 writes files.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from dem.boundary import Periodic, check_boundary
from dem.contact import contact_model, effective_radius, tangential_elastic_energy
from dem.energy_books import closure, contact_powers, contact_relative_velocity, cundall_power
from dem.dump_series import install_dump_series, series_dir
from dem.engine import AtomTypes, ClosedOnExit
from dem.measure import STRESS_COMPONENTS, mean_stress
from dem.run import Checkpoint, CheckpointSchedule, Run, clear_workdir, input_fingerprint
from dem.scene import PathSettings, Scene
from dem.state import json_ready

GAS_STRESS_FRACTION = 0.01  # the rate cap never uses a stress below this fraction of the target
RATE_REISSUE = 0.2          # re-issue the deform fix when the rate cap moved by this fraction
RUN_HORIZON = 1_000_000_000  # 'run ... stop' bound: fix deform's trate counts time from 'start'



def path_settings(scene: Scene | dict) -> PathSettings:
    """The scene's ``path_settings`` (:class:`dem.scene.PathSettings`, the schema's defaults filled)."""
    return Scene.of(scene).path_settings


def path_fingerprint(restart_path, state: dict, scene: dict, seed: int, energy_every, path_inputs) -> str:
    """Hash of everything a path run depends on, so a checkpoint resumes only the same run: the
    confined state's restart (its bytes) and arrays (survival draws included), the scene (less
    its health limits and dump series, which watch the run without changing it), the fragment
    seed, the energy-audit interval and ``path_inputs`` (JSON-ready: the levels, sigma_c,
    axial strain ... the caller will drive the path through)."""
    return input_fingerprint(scene, int(seed), energy_every, path_inputs, files=[restart_path], arrays=[state])


def check_path_inputs(scene: dict, state: dict, energy_every) -> None:
    """Raise ValueError, naming the field, when the inputs of a :class:`PeriodicPath` cannot
    make one: a scene not 'periodic', a state without the arrays of a confined state, a
    ``path_settings.record_every`` below one step, a bad ``energy_every`` (steps) or one asked
    of a scene with energies the audit does not book."""
    check_boundary(scene, Periodic.names, "a periodic path needs")
    for key in ("id", "radius", "type_youngs_modulus", "type_friction"):
        if key not in state:
            raise ValueError(f"state must hold '{key}' (the arrays of the confined state)")
    if int(path_settings(scene).record_every) < 1:
        raise ValueError("path_settings.record_every must be a positive number of steps")
    if energy_every is not None:
        if {"cohesion", "rolling"} & set(Scene.of(scene).effects):
            raise ValueError("energy_every: the energy audit books the normal and tangential springs only; "
                             "the scene's 'cohesion'/'rolling' energies are not measured")
        if isinstance(energy_every, bool) or int(energy_every) != energy_every or energy_every < 1:
            raise ValueError(f"energy_every must be a positive number of steps, got {energy_every!r}")


@dataclass
class PathResult:
    """History table (one row per record), PSD snapshots (with crushing) and a summary row."""

    history: pd.DataFrame
    psd_snapshots: list = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    commands: list = field(default_factory=list)


# relative distance to the Coulomb limit that counts as sliding (EnergyAudit): pair/local
# re-evaluates a contact with the end-of-step velocities, so the damping part of F_n differs
# from the one the pair model capped F_t with, and a sliding contact reads up to about 1 % below
# the limit
SLIDING_TOLERANCE = 1e-2


def audit_contacts(engine, contact, frictional: bool, ids, vel, omega, radius, types, rate, mass) -> dict:
    """The contact terms of an :class:`EnergyAudit` sample, from its ``audit_pairs`` and
    ``audit_ids`` local computes of every rank (dem.engine.Engine ``engine``): powers (W) of
    the normal elastic, viscous normal, tangential, sliding and viscous tangential forces, and
    the stored normal and tangential spring energies (J).  contact: the pair model
    (dem.contact); frictional: the scene has friction; ids, radius (m), types, mass (kg) (n,)
    and vel (m/s), omega (rad/s) (n,3) of every grain (all ranks); rate: the cell's rate of
    deformation (3,3) 1/s.  Collective under MPI: every rank calls it."""
    lmp = engine.lmp
    nrows = int(lmp.extract_compute("audit_pairs", 2, 4))
    # ids (exact as floats) and pair data of every rank's contacts, on every rank; gathered
    # before any early return, since a rank without contacts still takes part in the gather
    rows = np.zeros((0, 10))
    if nrows:
        rows = np.column_stack([np.array(lmp.numpy.extract_compute("audit_ids", 2, 2)).reshape(nrows, 2),
                                np.array(lmp.numpy.extract_compute("audit_pairs", 2, 2)).reshape(nrows, -1)])
    rows = engine.all_rows(rows)
    zero = {"normal_elastic_W": 0.0, "viscous_normal_W": 0.0, "tangential_W": 0.0, "sliding_W": 0.0,
            "viscous_tangential_W": 0.0,
            "stored_normal_J": 0.0, "stored_tangential_J": 0.0}
    if rows.shape[0] == 0:
        return zero
    pairs, atoms = rows[:, 2:], rows[:, :2].astype(np.int64)
    lookup = np.full(int(ids.max()) + 1, -1, dtype=np.int64)
    lookup[ids] = np.arange(len(ids))
    i, j = lookup[atoms[:, 0]], lookup[atoms[:, 1]]
    dist, fn, ft, branch = pairs[:, 0], pairs[:, 1], pairs[:, 2:5], pairs[:, 5:8]
    ti, tj = types[i] - 1, types[j] - 1
    r_star = effective_radius(radius[i], radius[j])
    overlap = radius[i] + radius[j] - dist
    f_h = contact.normal_force(overlap, ti, tj, r_star)
    rel = contact_relative_velocity(branch, radius[i], radius[j], vel[i], vel[j], omega[i], omega[j], rate)
    out = contact_powers(branch, fn, ft, rel, f_h)
    k_t = contact.tangential_stiffness(overlap, ti, tj, r_star)
    out["stored_normal_J"] = float(np.sum(contact.normal_energy(overlap, ti, tj, r_star)))
    out["stored_tangential_J"] = float(np.sum(tangential_elastic_energy(ft, k_t))) if frictional else 0.0
    limit = contact.friction[ti, tj] * np.clip(fn, 0.0, None)
    sliding = np.linalg.norm(ft, axis=1) >= (1.0 - SLIDING_TOLERANCE) * limit
    sliding &= limit > 0
    out["sliding_W"] = float(-np.sum(np.einsum("ij,ij->i", ft[sliding], rel[sliding])))
    # tangential damping of the sticking contacts: -eta_t v_t (v_t without the cell's
    # affine motion, as the pair model sees it) working on the full relative motion
    stick = ~sliding & (overlap > 0) & frictional
    m_star = mass[i] * mass[j] / (mass[i] + mass[j])
    eta_t = contact.tangential_damping(m_star, overlap, ti, tj, r_star)
    rel_pec = contact_relative_velocity(branch, radius[i], radius[j], vel[i], vel[j], omega[i], omega[j], None)
    nrm = branch / dist[:, None]
    vt_pec = rel_pec - np.einsum("ij,ij->i", rel_pec, nrm)[:, None] * nrm
    vt_full = rel - np.einsum("ij,ij->i", rel, nrm)[:, None] * nrm
    out["viscous_tangential_W"] = float(np.sum((eta_t * np.einsum("ij,ij->i", vt_pec, vt_full))[stick]))
    return out


class EnergyAudit:
    """Energy books of a :class:`PeriodicPath`, every term measured on its own route.

    * ``work_J``: boundary work of the cell, V sum_i sigma_i d ln L_i per sampled interval
      with the contact stress (tension positive) trapezoidal between samples and
      the mean volume (normal components: the cell is loaded along its axes);
    * ``stored_normal_J``: energy of the normal springs (the scene's contact model,
      :mod:`dem.contact`: Hertz (8/15) E* sqrt(R*) delta^{5/2}, linear k_n delta^2 / 2) summed
      over the contacts of ``compute pair/local`` (distance), with each pair's moduli from its
      grains' types and R* from their radii (ids from ``compute property/local``), at the sample;
    * ``stored_tangential_J``: |F_t|^2 / (2 k_t), F_t the contact's tangential force
      (pair/local p1-p3), k_t the model's tangential stiffness (Mindlin 8 G* a, or the linear
      spring); F_t holds the tangential damping
      force too, which is small in a quasi-static run;
    * ``kinetic_J``: ``compute ke`` + ``compute erotate/sphere`` (velocities without the cell's
      affine motion, which ``remap x`` keeps out of them);
    * ``dissipated_cundall_J``: integral of gamma sum |F_k v_k| over forces and torques
      (:func:`dem.energy_books.cundall_power`, from the per-atom damped force and velocity);
    * ``dissipated_viscous_normal_J``: integral of sum (F_n - F_H(delta)) delta_dot, the normal
      damping force (total normal force of pair/local minus the elastic force of the overlap)
      times the overlap rate from the grains' velocities, spins and the cell's rate;
    * ``dissipated_tangential_J`` (friction plus tangential damping): integral of the
      tangential contact power sum -F_t . v_rel minus the change of ``stored_tangential_J``.
      LAMMPS does not expose the Mindlin spring elongation, so the tangential spring energy
      and the tangential dissipation are not separated from each other by an independent
      measurement: their *sum* is measured (the tangential contact power, per contact), not
      taken as the remainder of the books; the closure therefore does not test
      ``stored_tangential_J`` (it cancels).  Two further columns split that sum:
      ``sliding_work_J`` (friction: the tangential power of the contacts at the Coulomb limit,
      |F_t| >= (1 - :data:`SLIDING_TOLERANCE`) mu F_n) and ``viscous_tangential_J`` (tangential damping
      of the other contacts, eta_t v_t . v_rel with the pair model's eta_t,
      :meth:`dem.contact.ContactModel.tangential_damping`); with them every tangential term
      is measured on its own (``dem.energy_books.closure(..., split_tangential=True)``), at the
      cost of classifying the contacts: LAMMPS does not report which contacts slid.

    * ``dissipated_crushing_J`` (with the ``crushing`` effect; 0 without): the mechanical energy
      that grain replacements remove, booked at each replacement as the drop of stored elastic
      (normal + tangential) plus kinetic (translational + rotational) energy of the model
      across it, each measured as above just before the replacement (the sample at the end of
      the last run) and just after (a force evaluation of the new grain set: ``run 0``).  The
      cell does not move meanwhile, so no work is done: the drop is what the broken grains'
      contacts and motion held minus what their fragments carry once inserted (their contacts
      start without tangential history, so a fragment's tangential spring energy is 0), plus
      the kinetic energy change of the mass-scaling update that follows a replacement (inertial
      masses of small grains change, velocities do not).  ``crushing_stored_removed_J`` and
      ``crushing_kinetic_removed_J`` are its two parts.  The tangential spring energy removed
      is taken out of the tangential books' origin, so that ``dissipated_tangential_J`` (power
      minus spring-energy change) does not count it a second time.

    Rates are sampled every ``every`` steps at the end of a step (the velocities then are a half
    step later than the ones the damping forces used), and integrated trapezoidally; the
    sampling error falls with ``every`` (1: every step).  A replacement restarts the
    trapezoid: the interval after it starts from the post-replacement sample.
    """

    def __init__(self, path: "PeriodicPath", every: int, attach: bool = True):
        self.path, self.every = path, every
        if attach:  # (a path resumed from a checkpoint attaches it once its model is read)
            self.attach()
        self.contact = path.contact  # forces, energies, stiffnesses and damping of the pair model
        self.gamma = path.numerics.damping if "cundall_damping" in path.effects else 0.0
        self.frictional = "friction" in path.effects
        self.totals = {"work_J": 0.0, "dissipated_cundall_J": 0.0, "dissipated_viscous_normal_J": 0.0,
                       "tangential_work_J": 0.0, "sliding_work_J": 0.0, "viscous_tangential_J": 0.0,
                       "crushing_stored_removed_J": 0.0, "crushing_kinetic_removed_J": 0.0}
        self.replacements = 0
        self.previous = None
        self.snapshot = {}

    def attach(self) -> None:
        """Define the audit's computes on the path's current engine (a new one after a checkpoint)."""
        eng = self.path.engine
        self.lmp = eng.lmp
        eng.command("compute audit_pairs all pair/local dist force p1 p2 p3 p10 p11 p12 cutoff radius")
        eng.command("compute audit_ids all property/local patom1 patom2 cutoff radius")
        eng.command("compute audit_erotate all erotate/sphere")

    # the books a checkpoint keeps: the integrals, the last sample (the next interval's
    # trapezoid starts from it: the sampling phase) and the tangential origin
    def checkpoint_state(self) -> dict:
        """The audit's books and sampling phase (JSON-ready after dem.run.json_ready)."""
        return {"totals": dict(self.totals), "replacements": self.replacements, "previous": self.previous,
                "origin": getattr(self, "origin", None)}

    def restore(self, saved: dict) -> None:
        """Take up the books of :meth:`checkpoint_state` as written (arrays from lists)."""
        self.totals = dict(saved["totals"])
        self.replacements = int(saved["replacements"])
        previous = saved["previous"]
        if previous is not None:
            previous = {k: np.array(v, dtype=float) if isinstance(v, list) else v for k, v in previous.items()}
        self.previous = previous
        if saved["origin"] is not None:
            self.origin = dict(saved["origin"])

    def _measure(self, rate=None) -> dict:
        """Energies, powers, stress and cell of the model now; rate: the cell's rate of
        deformation (3,3) 1/s (default: from the cell change since the last sample)."""
        lmp = self.lmp
        get = lambda name: np.array(self.path.engine.all_atoms(name))  # noqa: E731  (every grain, every rank)
        ids = get("id").astype(np.int64)
        vel, omega = get("v"), get("omega")
        force, torque, radius, types = get("f"), get("torque"), get("radius"), get("type")
        box = self.path.engine.box()
        length = box[:, 1] - box[:, 0]
        sigma = self.path.engine.contact_stress()[:3]  # normal components, tension positive
        dt = float(lmp.extract_global("dt"))
        if rate is None:
            if self.previous is None:
                rate = np.zeros((3, 3))
            else:
                rate = np.diag(np.log(length / self.previous["length"]) / (dt * self._previous_gap()))
        now = audit_contacts(self.path.engine, self.contact, self.frictional, ids, vel, omega, radius, types, rate,
                             get("rmass"))
        now["cundall_W"] = cundall_power(force, vel, self.gamma, torque, omega) if self.gamma > 0 else 0.0
        now["sigma"], now["length"], now["step"] = sigma, length, int(lmp.extract_global("ntimestep"))
        now["rate"] = rate
        now["kinetic_J"] = self.path.engine.compute_scalar("kinetic") + self.path.engine.compute_scalar("audit_erotate")
        return now

    def sample(self, first: bool = False) -> None:
        """Read the state at the current step and integrate the rates since the last sample."""
        now = self._measure()
        dt = float(self.lmp.extract_global("dt"))
        length, sigma = now["length"], now["sigma"]
        prev = self.previous
        if prev is not None:
            span = (now["step"] - prev["step"]) * dt
            volume = 0.5 * (np.prod(length) + np.prod(prev["length"]))
            strain = np.log(length / prev["length"])  # tension positive, as sigma
            self.totals["work_J"] += volume * float(np.sum(0.5 * (sigma + prev["sigma"]) * strain))
            for key, power in (("dissipated_cundall_J", "cundall_W"), ("dissipated_viscous_normal_J", "viscous_normal_W"),
                               ("tangential_work_J", "tangential_W"), ("sliding_work_J", "sliding_W"),
                               ("viscous_tangential_J", "viscous_tangential_W")):
                self.totals[key] += 0.5 * (now[power] + prev[power]) * span
        self.previous = now
        if first:
            self.origin = {k: now[k] for k in ("stored_normal_J", "stored_tangential_J")}

    def book_replacement(self) -> dict:
        """Book the grain replacement that has just happened (dem.fragmentation) as
        ``dissipated_crushing_J``: the mechanical energy of the model at the last sample (taken
        at this step, before the replacement) minus the one after it; returns the two parts (J).
        Runs ``run 0`` to build the neighbour lists and forces of the new grain set."""
        before = self.previous
        step = int(self.lmp.extract_global("ntimestep"))
        if before is None or before["step"] != step:
            raise RuntimeError("energy audit: a replacement must follow a sample at the same step "
                               f"(last sample at step {None if before is None else before['step']}, now {step})")
        self.path.engine.command("run 0 post no")
        after = self._measure(rate=before["rate"])
        stored = {k: before[k] - after[k] for k in ("stored_normal_J", "stored_tangential_J")}
        removed = {"crushing_stored_removed_J": stored["stored_normal_J"] + stored["stored_tangential_J"],
                   "crushing_kinetic_removed_J": before["kinetic_J"] - after["kinetic_J"]}
        for key, value in removed.items():
            self.totals[key] += value
        # the tangential spring energy of the removed contacts is booked here, not as a change
        # of the tangential books (dissipated_tangential_J = tangential power - spring-energy change)
        self.origin["stored_tangential_J"] -= stored["stored_tangential_J"]
        self.previous = after
        self.replacements += 1
        return removed

    def _previous_gap(self) -> int:
        step = int(self.lmp.extract_global("ntimestep"))
        return max(step - self.previous["step"], 1)

    def books(self) -> dict:
        """The book columns (J) at the last sample; dissipations and work cumulative from the
        first sample, stored and kinetic energies as they are."""
        if self.previous is None:
            raise RuntimeError("energy audit read before its first sample")
        now = self.previous
        out = {"work_J": self.totals["work_J"], "stored_normal_J": now["stored_normal_J"],
               "stored_tangential_J": now["stored_tangential_J"], "kinetic_J": now["kinetic_J"],
               "dissipated_cundall_J": self.totals["dissipated_cundall_J"],
               "dissipated_viscous_normal_J": self.totals["dissipated_viscous_normal_J"],
               # tangential power minus the change of tangential spring energy since the start
               "dissipated_tangential_J": self.totals["tangential_work_J"]
               - (now["stored_tangential_J"] - self.origin["stored_tangential_J"]),
               "tangential_work_J": self.totals["tangential_work_J"],
               "sliding_work_J": self.totals["sliding_work_J"],
               "viscous_tangential_J": self.totals["viscous_tangential_J"],
               "dissipated_crushing_J": self.totals["crushing_stored_removed_J"]
               + self.totals["crushing_kinetic_removed_J"],
               "crushing_stored_removed_J": self.totals["crushing_stored_removed_J"],
               "crushing_kinetic_removed_J": self.totals["crushing_kinetic_removed_J"]}
        return out


class PeriodicPath(ClosedOnExit):
    """A confined periodic state continued from its restart and driven along a loading path.

    Parameters
    ----------
    restart_path : LAMMPS restart of the confined periodic cell.
    scene : validated scene (boundary 'periodic'); ``effects`` may list 'crushing', then the
        scene's ``crushing`` object configures :class:`dem.fragmentation.Fragmentation`.
    material : dem.material.Material (density, Poisson ratio, restitution, crush strength).
    state : arrays of the confined state ordered by grain id, as ``confine`` returns or writes
        them to HDF5: ``id`` (N,), ``radius`` (N,) m, ``type_youngs_modulus`` and
        ``type_friction`` (n_types,), and ``survival_draw`` (N,) when crushing.
    seed : seed of the fragment strengths and azimuths (crushing only).
    energy_every : None (no energy books) or the sampling interval of the energy audit in
        steps (1: every step, the audit's design point): the rates of the books are sampled
        every ``energy_every`` steps and integrated (trapezoidal), and every history row gets
        the columns of :data:`dem.energy_books.BOOK_COLUMNS` and ``dissipated_crushing_J``
        (see :class:`EnergyAudit`; with crushing it books each replacement).
    dump_dir : folder of the scene's dump series (:mod:`dem.dump_series`); None: none.
    workdir : work folder of the path's checkpoints (:class:`PathCheckpoints`; the rule's is
        ``<history>.work``, removed with dem.run.clear_workdir once the outputs are written);
        None: no checkpoints.  A checkpoint there of the same inputs is resumed from: the path
        methods (:meth:`isotropic`, :meth:`ctc`) then skip the stages it had finished.
    path_inputs : JSON-ready description of the path the caller drives (levels, sigma_c, axial
        strain ...), part of the checkpoint's fingerprint (:func:`path_fingerprint`).
    """

    def __init__(self, restart_path, scene: dict, material, state: dict, *, seed: int = 0,
                 log_path=None, progress=None, energy_every: int | None = None, health_path=None, dump_dir=None,
                 workdir=None, path_inputs=None):
        self.scene = scene = Scene.of(scene)
        check_path_inputs(scene, state, energy_every)
        self.material = material
        self.settings = scene.path_settings
        numerics = scene.numerics
        self.progress = progress or (lambda msg: print(msg, file=sys.stdout, flush=True))
        radius = np.asarray(state["radius"], dtype=float)
        self.d_mean = float(2.0 * radius.mean())
        self.types = AtomTypes(np.asarray(state["type_youngs_modulus"], dtype=float),
                               np.asarray(state["type_friction"], dtype=float),
                               material.poisson_ratio, material.restitution)
        self.contact = contact_model(scene, self.types)
        self.record_every = int(self.settings.record_every)
        self.seed, self.energy_every, self.dump_dir = int(seed), energy_every, dump_dir
        self.health_path = health_path
        # checkpoints (PathCheckpoints): only with a work folder
        self.checkpoint = None
        saved = None
        if workdir is not None:
            Path(workdir).mkdir(parents=True, exist_ok=True)
            key = path_fingerprint(restart_path, state, scene, seed, energy_every, path_inputs)
            self.checkpoint = Checkpoint(Path(workdir), key)
            saved = self.checkpoint.load()
        self.run = Run(scene, log_path, append_log=saved is not None)
        self.deform = CellDeform(self.run)
        self.checkpoints = PathCheckpoints(self, self.checkpoint)
        self.records, self.stepping = PathRecords(self), PathStepping(self)
        if saved is not None:
            self._continue_from(saved, resume=True)
            self.checkpoints.schedule.last_step = self.step
            self.progress(f"[{scene.name} path] resuming from the checkpoint at step {self.step} "
                          f"({self.stages_done} stage(s) done)")
            return
        # the pair model is issued again after read_restart (dem.engine.restart_commands says why),
        # the scene's contact law over the state's types
        self.run.start_from_restart(restart_path, self.contact, numerics.neighbor_skin * self.d_mean)
        self._define_measures()
        self.dt = float(self.engine.lmp.extract_global("dt"))
        self.box0 = self.engine.box()
        self.length0 = self.box0[:, 1] - self.box0[:, 0]
        self.shear_length0 = None
        self.time_s = 0.0
        self.history: list[dict] = []
        self.psd_snapshots: list[dict] = []
        self.stages_done = 0         # stages of the path finished (isotropic_path, ctc_path)
        self.stage_start = None      # step at which the running isotropic stage began
        self.shear_started = False   # CTC: the axial stage has begun
        self.crushing = None
        if "crushing" in self.effects:
            from dem.fragmentation import Fragmentation, crushing_settings
            self.crushing = Fragmentation(self.engine, material, crushing_settings(scene), state,
                                          self.numerics, seed=seed, progress=self.progress, contact=self.contact)
            self.dt = self.crushing.time_step
        self.audit = EnergyAudit(self, int(energy_every)) if energy_every is not None else None
        # run health (dem.health); a failure writes the last good state to health_path
        # (default: beside the LAMMPS log)
        self._watch()
        self._health_atoms = self.engine.natoms
        self._health_reference = None  # the stress the current stage drives to (Pa)
        self._align()
        if self.audit is not None:
            self.audit.sample(first=True)

    def _define_measures(self) -> None:
        """The scene's dump series and the record's stress average (again on every engine)."""
        self.dumps = install_dump_series(self.engine, self.scene, self.dump_dir)  # dem.dump_series; None: none
        self.engine.command(f"fix path_stress all ave/time 1 {self.record_every} {self.record_every} "
                            + " ".join(f"c_pressure_virial[{k}]" for k in range(1, 7)))

    def _watch(self) -> None:
        self.run.watch(f"{self.scene.name} path", self.material.density, self.d_mean, self.contact,
                       last_good_path=self.health_path, start_step=self.step)

    def _continue_from(self, saved: dict, resume: bool = False) -> None:
        """Continue from the checkpoint's restart on the run's (new) engine, through the same
        commands whether a running path continues or a killed job resumes.  resume: take up the
        path's Python-side state from ``saved`` too (a killed job); a running path keeps its
        own, so that a piece of state a checkpoint failed to hold shows as a resumed job that
        differs from the uninterrupted one (tests/reliability/test_path_resume.py)."""
        skin = self.numerics.neighbor_skin * self.d_mean
        self.run.start_from_restart(self.checkpoint.restart, self.contact, skin)
        self._define_measures()
        if resume:
            self.checkpoints.take_up(saved)
        self.deform.continued(self.step)
        self._stress_held = (self.step, np.array(saved["stress"], dtype=float))
        if self.crushing is not None:
            self.crushing.attach(self.engine)  # its computes, and its cached books read afresh
        if self.audit is not None:
            self.audit.attach()
        # the run health starts anew from its books (its interval tracking is not in them), for
        # the running path as for the resumed job
        self._watch()
        self.health.restore(saved["health"])
        self.health.expected_atoms = int(saved["expected_atoms"])
        self.health.note("checkpoint", f"LAMMPS checkpoint of step {self.step}: {self.checkpoint.restart}")
        self.engine.run(0)  # forces and computes of the model read back, before the first record
        self.run.needs_setup = True

    # the run's engine, step counter, health and scene parts (dem.run.Run)
    engine = property(lambda self: self.run.engine)
    step = property(lambda self: self.run.step)
    health = property(lambda self: self.run.health)
    effects = property(lambda self: self.run.effects)
    numerics = property(lambda self: self.run.numerics)
    equilibrium = property(lambda self: self.run.equilibrium)

    # -- running ------------------------------------------------------------------------
    def _ntimestep(self) -> int:
        return int(self.engine.lmp.extract_global("ntimestep"))

    _stress_held = None         # (step, (6,) Pa): the record stress a checkpoint kept at its step

    def unbalanced_ratio(self) -> float:
        return self.run.unbalanced_ratio()

    # the records of the cell (PathRecords: stress (6,) Pa tension positive, history rows,
    # health checks, the result) and its stepping (PathStepping: runs, audit samples, breakage)
    stress = property(lambda self: self.records.stress)
    record = property(lambda self: self.records.record)
    _check_health = property(lambda self: self.records.check_health)
    result = property(lambda self: self.records.result)
    _align = property(lambda self: self.stepping.align)
    _run = property(lambda self: self.stepping.run)
    _crushing_due = property(lambda self: self.stepping.crushing_due)
    _crush = property(lambda self: self.stepping.crush)

    def _local(self, name):
        """A per-atom array of every grain (:meth:`dem.engine.Engine.all_atoms`; under MPI, of
        all ranks' atoms)."""
        return self.engine.all_atoms(name)

    # -- stages (drivers of the cell: isotropic_stage, isotropic_path, ctc_path) ---------
    def isotropic_stage(self, p_target: float, stage: str) -> dict:
        """:func:`isotropic_stage` of this cell."""
        return isotropic_stage(self, p_target, stage)

    def isotropic(self, levels_Pa, unload_levels_Pa=(), unload_fraction: float | None = None) -> PathResult:
        """:func:`isotropic_path` of this cell."""
        return isotropic_path(self, levels_Pa, unload_levels_Pa, unload_fraction)

    def ctc(self, sigma_c: float, axial_strain: float | None = None) -> PathResult:
        """:func:`ctc_path` of this cell."""
        return ctc_path(self, sigma_c, axial_strain)

    def state_arrays(self) -> dict:
        """Current grains ordered by id (works when ids have gaps after crushing):
        ``id``, ``type`` (N,), ``position``, ``velocity``, ``angular_velocity`` (N,3) in m, m/s,
        rad/s, ``radius`` (N,) m, ``mass`` (N,) kg (inertial, with mass scaling), ``box`` (3,2) m,
        and with crushing ``book_mass`` (N,) kg and ``strength`` (N,) Pa."""
        ids = np.array(self._local("id"), dtype=np.int64)
        order = np.argsort(ids)
        out = {"id": ids[order]}
        for key, name in (("type", "type"), ("position", "x"), ("velocity", "v"),
                          ("angular_velocity", "omega"), ("radius", "radius"), ("mass", "rmass")):
            out[key] = np.array(self._local(name))[order]
        out["box"] = self.engine.box()
        if self.crushing is not None:
            out["book_mass"] = self.crushing.book_mass[out["id"]]
            out["strength"] = self.crushing.strength[out["id"]]
        return out

    def close(self):
        self.run.close()


class PathRecords:
    """The records of a :class:`PeriodicPath`: the stress of the cell averaged over each record
    window (:meth:`stress`, (6,) Pa, tension positive), the history rows (:meth:`record`;
    the module docstring lists the columns), the run-health check at each, and the
    :class:`PathResult` (:meth:`result`).  path: the PeriodicPath.
    """

    def __init__(self, path: PeriodicPath):
        self.path = path

    def stress(self) -> np.ndarray:
        """Contact stress averaged over the last record_every steps (Pa, (6,), tension positive)."""
        p = self.path
        if p._ntimestep() % p.record_every:
            raise RuntimeError("stress average read off a record step")
        if p._stress_held is not None and p._stress_held[0] == p.step:
            # continued from a checkpoint at this step: the average of the window that ended
            # here was kept by it (the fix on the new engine has not averaged anything yet)
            return p._stress_held[1].copy()
        # the fix averages LAMMPS' pressure tensor (compression positive)
        return -np.array([p.engine.lmp.extract_fix("path_stress", 0, 1, k) for k in range(6)])

    def record(self, stage: str, sigma_c: float | None = None, unbalanced: float = math.nan) -> dict:
        """The history row of the current (record) step of ``stage``; sigma_c (Pa): the lateral
        stress of a CTC (its lateral errors); unbalanced: the ratio, when measured.  Appended
        and health-checked."""
        p = self.path
        sigma = self.stress()
        box = p.engine.box()
        length = box[:, 1] - box[:, 0]
        log_strain = np.log(length / p.length0)
        volume = float(np.prod(length))
        radius = p._local("radius")
        solid = 4.0 / 3.0 * math.pi * float(np.sum(radius ** 3))
        row = {"stage": stage, "step": p.step, "time_s": p.time_s, "time_step_s": p.dt,
               "mean_stress_Pa": mean_stress(sigma),
               "q_Pa": float(sigma[0] - sigma[2]),
               "q_lateral_mean_Pa": float(0.5 * (sigma[0] + sigma[1]) - sigma[2]),
               "volumetric_strain": float(-log_strain.sum()), "axial_strain": float(-log_strain[2]),
               "volume_m3": volume, "porosity": 1.0 - solid / volume,
               "kinetic_energy_J": p.engine.compute_scalar("kinetic"),
               "unbalanced_force_ratio": unbalanced, "n_grains": p.engine.natoms}
        for k, name in enumerate(STRESS_COMPONENTS):
            row[f"stress_{name}_Pa"] = float(sigma[k])
        for k, name in enumerate("xyz"):
            row[f"log_strain_{name}"] = float(log_strain[k])
        if p.shear_length0 is not None:
            shear = np.log(length / p.shear_length0)
            row["shear_axial_strain"] = float(-shear[2])
            row["shear_volumetric_strain"] = float(-shear.sum())
        if sigma_c is not None:
            row["lateral_error_x"] = float(-sigma[0] / sigma_c - 1.0)
            row["lateral_error_y"] = float(-sigma[1] / sigma_c - 1.0)
        if p.crushing is not None:
            row.update(p.crushing.books())
            # inter- plus intra-granular pores (crushing.internal_porosity); = porosity when 0
            row["total_porosity"] = 1.0 - row["solid_volume_m3"] / volume
        if p.audit is not None:
            row.update(p.audit.books())
        p.history.append(row)
        self.check_health(row)
        return row

    def check_health(self, row: dict, force: bool = False) -> None:
        """Run health at a record (dem.health), against the stress the stage drives to."""
        p = self.path
        reference = p._health_reference or row["mean_stress_Pa"]
        box = p.engine.box()
        p.health.check(p.step, row["mean_stress_Pa"], reference, row["volume_m3"], box[:, 1] - box[:, 0],
                       force=force)

    def result(self) -> PathResult:
        """The history table, PSD snapshots, summary row (crushing and energy books, run health)
        and commands of the path so far; the final state is health-checked."""
        p = self.path
        if p.history:
            self.check_health(p.history[-1], force=True)  # the final state is checked too
        hist = pd.DataFrame(p.history)
        summary = {"steps": p.step, "time_s": p.time_s, "n_grains": p.engine.natoms,
                   "final_mean_stress_Pa": float(hist["mean_stress_Pa"].iloc[-1]),
                   "final_volumetric_strain": float(hist["volumetric_strain"].iloc[-1])}
        if "lateral_error_x" in hist:
            shear = hist[hist["stage"] == "shear"]
            summary["max_lateral_error"] = float(np.max(np.abs(shear[["lateral_error_x", "lateral_error_y"]].to_numpy())))
            summary["final_q_Pa"] = float(shear["q_Pa"].iloc[-1])
        if p.crushing is not None:
            summary.update(p.crushing.books())
        if p.audit is not None:
            books = closure(hist)
            summary.update({f"energy_{k}": v for k, v in books.items()})
        summary.update(p.health.summary())
        return PathResult(hist, list(p.psd_snapshots), summary, list(p.engine.commands))


class PathStepping:
    """How a :class:`PeriodicPath` advances: record-aligned runs under its deform fix
    (:class:`CellDeform`), each followed by an energy-audit sample when it has one, and the
    breakage checks with what a replacement changes (time step, the grain count the run health
    expects, the audit's crushing books).  path: the PeriodicPath.
    """

    def __init__(self, path: PeriodicPath):
        self.path = path

    def align(self) -> None:
        """Bring the step counter to a multiple of record_every (fix ave/time outputs there)."""
        p = self.path
        # at least one interval, so that the first record has a stress average (the cell is
        # held fixed meanwhile: the confined state is at equilibrium)
        rest = (-p._ntimestep()) % p.record_every or p.record_every
        p.run.advance(rest, setup=True)
        p.time_s += rest * p.dt

    def run(self, steps: int) -> None:
        """Advance ``steps``; a re-initialised run re-issues the deform fix first, because
        fix deform takes its reference cell at initialisation and counts trate time from
        the run's ``start`` step.  With the energy audit, in runs of ``audit.every`` steps, each
        followed by a sample (their commands are not kept in Engine.commands: one per sample)."""
        p = self.path
        bounds = p.deform.before_run()
        left = int(steps)
        while left > 0:
            n = left if p.audit is None else min(left, p.audit.every)
            p.run.advance(n, bounds=bounds, record=p.audit is None)
            p.time_s += n * p.dt
            left -= n
            if p.audit is not None:
                p.audit.sample()

    def crushing_due(self) -> bool:
        """The crushing's check interval has passed (False without crushing)."""
        p = self.path
        return p.crushing is not None and p.crushing.due(p.step)

    def crush(self) -> int:
        """Breakage check (and replacement); True when grains were replaced (model changed)."""
        p = self.path
        n = p.crushing.check_and_replace(p.step)
        if n:
            p.dt = p.crushing.time_step
            p.run.needs_setup = True
            # the grain count the fragment books call for
            p.health.expected_atoms = p._health_atoms + p.crushing.n_fragments - p.crushing.n_broken
            if p.audit is not None:
                p.audit.book_replacement()
        return n


class PathCheckpoints:
    """The checkpoint books of a :class:`PeriodicPath`: what a checkpoint holds besides the
    LAMMPS restart (:meth:`state`), taking it up in a resumed job (:meth:`take_up`), and when
    one is written (:meth:`due`, :meth:`save`).

    A checkpoint (dem.run.Checkpoint: a LAMMPS restart plus :meth:`state`, in the work
    folder) is written at the end of every stage (each loading, unloading and reloading level
    of an isotropic path; the isotropic stage of a CTC) and, within a stage (a long, crushing
    level; the axial stage of a CTC), at the first record step after every
    dem.run.checkpoint_interval steps (a schedule fixed by the inputs).  Only record steps
    qualify: the stress of a record is a fix ave/time average over the last record_every steps,
    which LAMMPS does not keep in a restart, so a checkpoint there holds the finished average
    (``stress``) and the next window starts afresh after it.  As in dem.confine, the run then
    continues from the checkpoint it has just written (a new LAMMPS instance, read_restart,
    the same fixes and computes, run 0), so a job killed after a checkpoint and resumed
    follows the same commands as the uninterrupted one, bit for bit.  The run health starts
    anew from its books at every continuation (its interval tracking is not in them).

    path: the PeriodicPath; checkpoint: its dem.run.Checkpoint, or None (no checkpoints).
    """

    def __init__(self, path: PeriodicPath, checkpoint):
        self.path = path
        self.schedule = CheckpointSchedule(path.run, checkpoint)

    def state(self) -> dict:
        """Everything of the path's Python side a continuation needs, as a resumed job reads it
        back (JSON round-trips floats exactly, nan and inf included)."""
        p = self.path
        state = {"step": p.step, "time_s": p.time_s, "dt": p.dt, "stress": p.stress(),
                 "box0": p.box0, "shear_length0": p.shear_length0, "history": p.history,
                 "psd_snapshots": p.psd_snapshots, "stages_done": p.stages_done,
                 "stage_start": p.stage_start,
                 "shear_started": p.shear_started, "deform_spec": p.deform.spec,
                 "deform_target": p.deform.target, "health_reference": p._health_reference,
                 "health_atoms": p._health_atoms, "expected_atoms": p.health.expected_atoms,
                 "health": p.health.books(),
                 "crushing": None if p.crushing is None else p.crushing.checkpoint_state(),
                 "audit": None if p.audit is None else p.audit.checkpoint_state()}
        return json.loads(json.dumps(json_ready(state)))

    def save(self) -> bool:
        """Write a checkpoint now and continue from it; False (nothing written) without a work
        folder or with numerics.checkpoint_seconds 0 (no checkpoints)."""
        p = self.path
        if self.schedule.checkpoint is None or p.numerics.checkpoint_seconds <= 0:
            return False
        box = p.engine.box()  # a checkpoint holds a state that passed the health check
        p._check_health({"mean_stress_Pa": mean_stress(p.stress()),
                         "volume_m3": float(np.prod(box[:, 1] - box[:, 0]))}, force=True)
        self.schedule.write(self.state(), p._continue_from)
        return True

    def due(self) -> bool:
        """The step interval of dem.run.checkpoint_interval (for the grains there are now: a
        crushing path grows) has passed since the last checkpoint."""
        return self.schedule.due(self.path.engine.natoms)

    def take_up(self, saved: dict) -> None:
        """The path's Python-side state from a checkpoint (:meth:`state` as written)."""
        p = self.path
        p.run.step = int(saved["step"])
        p.time_s, p.dt = saved["time_s"], saved["dt"]
        p.box0 = np.array(saved["box0"], dtype=float)
        p.length0 = p.box0[:, 1] - p.box0[:, 0]
        p.shear_length0 = None if saved["shear_length0"] is None else np.array(saved["shear_length0"], dtype=float)
        p.history = saved["history"]
        p.psd_snapshots = [{**snap, "id": np.array(snap["id"], dtype=np.int64),
                            "diameter": np.array(snap["diameter"], dtype=float),
                            "mass": np.array(snap["mass"], dtype=float)} for snap in saved["psd_snapshots"]]
        p.stages_done, p.shear_started = int(saved["stages_done"]), bool(saved["shear_started"])
        p.stage_start = saved["stage_start"]
        p.deform.spec = None if saved["deform_spec"] is None else tuple(saved["deform_spec"])
        p.deform.target = saved["deform_target"]
        p._health_reference, p._health_atoms = saved["health_reference"], int(saved["health_atoms"])
        p.crushing = None
        if saved["crushing"] is not None:
            from dem.fragmentation import Fragmentation, crushing_settings
            p.crushing = Fragmentation.from_checkpoint(p.engine, p.material, crushing_settings(p.scene),
                                                       p.numerics, saved["crushing"], seed=p.seed,
                                                       progress=p.progress, contact=p.contact)
        p.audit = None
        if saved["audit"] is not None:
            p.audit = EnergyAudit(p, int(p.energy_every), attach=False)
            p.audit.restore(saved["audit"])


class CellDeform:
    """The one ``fix deform/pressure`` of a :class:`PeriodicPath` (LAMMPS allows one
    deform-type fix).  ``spec``: (per-axis spec, rate cap 1/s) of the fix in place, None before
    the first; ``target``: the mean stress (Pa) an isotropic stage drives it to (None in the
    axial stage); ``fix_id``: its ID; ``defined``: the fix exists on the current engine;
    ``start``: the step it was defined at (fix deform's trate counts time from the run's start).
    run: the path's dem.run.Run.
    """

    def __init__(self, run: Run):
        self.run = run
        self.spec, self.target = None, None
        self.fix_id, self.defined, self.start = "path_deform", False, 0

    def set(self, spec: str, rate_cap: float) -> None:
        """One fix deform/pressure (the only deform fix) with per-axis ``spec`` and rate cap (1/s)."""
        engine = self.run.engine
        if self.defined:
            engine.command(f"unfix {self.fix_id}")
        engine.command(f"fix {self.fix_id} all deform/pressure 1 {spec} normalize/pressure yes "
                       f"max/rate {rate_cap:.10g} remap x")
        self.spec, self.defined = (spec, rate_cap), True
        self.start = int(engine.lmp.extract_global("ntimestep"))
        self.run.needs_setup = True

    def continued(self, step: int) -> None:
        """The model continues from the checkpoint at ``step`` on a new engine."""
        # the restart carries the deform fix's own restart data, which a fix of the same ID
        # defined after read_restart would take up (and with it an old reference cell): each
        # continuation names its fix after its step, defined afresh at the next run
        self.fix_id, self.defined = f"path_deform_{step}", False
        self.start = step

    def before_run(self) -> tuple[int, int]:
        """The 'run ... start/stop' bounds of the next run; a run that re-initialises re-issues
        the fix first, because fix deform takes its reference cell at initialisation."""
        if self.run.needs_setup and self.spec is not None:
            self.set(*self.spec)
        return (self.start, self.start + RUN_HORIZON)


# --------------------------------------------------------------------------------------
# Loading paths: drivers of a PeriodicPath
# --------------------------------------------------------------------------------------


def rate_cap(path: "PeriodicPath", p: float, p_target: float) -> float:
    """Strain-rate cap (1/s) of an isotropic stage at mean stress ``p`` toward ``p_target`` (Pa): the
    scene's inertial number at min(p, p_target), floored at GAS_STRESS_FRACTION p_target."""
    p_eff = max(min(p, p_target), GAS_STRESS_FRACTION * p_target)
    return path.numerics.inertial_number * math.sqrt(p_eff / path.material.density) / path.d_mean


def isotropic_stage(path: "PeriodicPath", p_target: float, stage: str) -> dict:
    """Drive the cell's mean stress to ``p_target`` (Pa) and hold it to equilibrium; returns the last row."""
    if not (p_target > 0 and math.isfinite(p_target)):
        raise ValueError(f"target pressure must be a positive stress in Pa, got {p_target!r}")
    tol_s = path.equilibrium.stress_tolerance
    tol_u = path.equilibrium.unbalanced_force_tolerance
    band = path.numerics.servo_band
    # a stage resumed from a checkpoint within it counts its steps from its own start
    start = path.step if path.stage_start is None else path.stage_start
    path.stage_start = start
    t0, last_report = time.time(), time.time()
    path._health_reference = p_target
    while True:
        row = path.record(stage)
        p = row["mean_stress_Pa"]
        error = (p_target - p) / p_target
        # every normal component within tolerance, not only their mean: a CTC starts
        # from this state with the lateral components held at p_target
        worst = max(abs(p_target + row[f"stress_{a}_Pa"]) for a in ("xx", "yy", "zz")) / p_target
        if worst < tol_s:
            unbalanced = path.unbalanced_ratio()
            if unbalanced < tol_u and not (path.crushing is not None and path._crush()):
                row = path.record(stage, unbalanced=unbalanced)
                path._check_health(row, force=True)
                row["stage_end"] = True
                if path.crushing is not None:
                    path.psd_snapshots.append(path.crushing.psd_snapshot(stage, p_target, p))
                path.stage_start = None
                return row
        if path.step - start > path.equilibrium.max_steps:
            raise RuntimeError(
                f"isotropic stage '{stage}' to {p_target:.4g} Pa did not reach equilibrium in "
                f"{path.equilibrium.max_steps} steps (p = {p:.4g} Pa); raise equilibrium.max_steps "
                f"in scene '{path.scene.name}'")
        cap = rate_cap(path, p, p_target)
        spec = " ".join(f"{a} pressure {p_target:.10g} {cap / band:.10g}" for a in "xyz")
        current = path.deform.spec
        if current is None or path.deform.target != p_target or abs(cap / current[1] - 1.0) > RATE_REISSUE:
            path.deform.set(spec, cap)
            path.deform.target = p_target
        path._run(path.record_every)
        if path._crushing_due():
            path._crush()
        if path.checkpoints.due():
            path.checkpoints.save()  # (the loop's next record reads the average it kept)
        if time.time() - last_report > 5.0:
            last_report = time.time()
            path.progress(f"[{stage}] step {path.step:>9d}  p = {p / 1e6:9.4f} MPa  error {error:+.2e}  "
                          f"wall {last_report - t0:6.1f} s")


def isotropic_path(path: "PeriodicPath", levels_Pa, unload_levels_Pa=(),
                   unload_fraction: float | None = None) -> PathResult:
    """Isotropic compression of the cell through ``levels_Pa`` (increasing, Pa); at each level also in
    ``unload_levels_Pa`` the cell is unloaded to ``unload_fraction`` x level and reloaded."""
    levels = [float(v) for v in levels_Pa]
    if not levels or any(b <= a for a, b in zip(levels, levels[1:])) or levels[0] <= 0:
        raise ValueError(f"levels_Pa must be a non-empty increasing list of positive stresses, got {levels_Pa!r}")
    fraction = path.settings.unload_fraction if unload_fraction is None else float(unload_fraction)
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"unload_fraction must lie in (0, 1), got {fraction!r}")
    unload = {float(v) for v in unload_levels_Pa}
    stages = []  # (target Pa, stage name), in order
    for level in levels:
        stages.append((level, f"load_{level:.4g}"))
        if any(math.isclose(level, u, rel_tol=1e-9) for u in unload):
            stages += [(fraction * level, f"unload_{level:.4g}"), (level, f"reload_{level:.4g}")]
    # a path resumed from a checkpoint has finished its first stages_done stages
    for k, (target, name) in enumerate(stages[path.stages_done:], start=path.stages_done):
        isotropic_stage(path, target, name)
        path.stages_done = k + 1
        path.checkpoints.save()
    return path.result()


def ctc_path(path: "PeriodicPath", sigma_c: float, axial_strain: float | None = None) -> PathResult:
    """The cell isotropic to ``sigma_c`` (Pa), then axial compression at constant lateral stress to
    ``axial_strain`` (log strain of the cell from the start of axial loading)."""
    target = path.settings.axial_strain if axial_strain is None else float(axial_strain)
    if not 0.0 < target < 1.0:
        raise ValueError(f"axial_strain must lie in (0, 1), got {target!r}")
    # a path resumed from a checkpoint skips what it has done: the isotropic stage (stages_done
    # 1), the start of the axial stage (shear_started), the axial records up to its step
    if path.stages_done == 0:
        isotropic_stage(path, float(sigma_c), "isotropic")
        path.stages_done = 1
        path.checkpoints.save()
    if not path.shear_started:
        box = path.engine.box()
        path.shear_length0 = box[:, 1] - box[:, 0]
        path._health_reference = float(sigma_c)
        rate = path.numerics.inertial_number * math.sqrt(sigma_c / path.material.density) / path.d_mean
        cap = path.settings.lateral_rate_factor * rate
        gain = cap / path.settings.lateral_servo_band
        spec = (f"x pressure {sigma_c:.10g} {gain:.10g} y pressure {sigma_c:.10g} {gain:.10g} "
                f"z trate {-rate:.10g}")
        path.deform.set(spec, cap)
        path.deform.target = None
        path.shear_started = True
        path.record("shear", sigma_c)
    t0, last_report = time.time(), time.time()
    while True:
        path._run(path.record_every)
        if path._crushing_due():
            path._crush()
        row = path.record("shear", sigma_c)
        if row["shear_axial_strain"] >= target:
            if path.crushing is not None:
                path.psd_snapshots.append(path.crushing.psd_snapshot("shear", sigma_c, row["mean_stress_Pa"]))
            break
        if path.checkpoints.due():
            path.checkpoints.save()
        if time.time() - last_report > 5.0:
            last_report = time.time()
            path.progress(f"[ctc {sigma_c / 1e6:.4g} MPa] axial strain {row['shear_axial_strain']:.4f}  "
                          f"q = {row['q_Pa'] / 1e6:8.4f} MPa  wall {last_report - t0:6.1f} s")
    return path.result()


# --------------------------------------------------------------------------------------
# Rule entry point
# --------------------------------------------------------------------------------------

FRAGMENT_STREAM = 6  # seed stream of the fragment draws of a realization's path run


def write_psd_snapshots(path, snapshots: list, attrs: dict) -> None:
    """PSD snapshots to HDF5: one group per snapshot (``snapshot_000`` ...) with datasets
    ``id``, ``diameter`` (m), ``mass`` (kg) and the snapshot's scalars as attributes."""
    import h5py

    from dem.state import atomic_path, hdf5_attribute

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as h5:
            for key, value in attrs.items():
                h5.attrs[key] = hdf5_attribute(value)
            for k, snap in enumerate(snapshots):
                group = h5.create_group(f"snapshot_{k:03d}")
                for name in ("id", "diameter", "mass"):
                    group.create_dataset(name, data=np.asarray(snap[name]), compression="gzip")
                for name, value in snap.items():
                    if name not in ("id", "diameter", "mass"):
                        group.attrs[name] = value


def run_path_rule(state_path, restart_path, study: dict, material_path, scene: dict, realization: int,
                  outputs: dict, log_path, sigma_c: float | None = None, levels_Pa=None,
                  unload_levels_Pa=None, axial_strain: float | None = None,
                  energy_every: int | None = None) -> PathResult:
    """Rule entry point: continue a confined periodic state along the scene's path.

    state_path: HDF5 of the confined state (dem.confine.run_confinement_rule); restart_path: its
    LAMMPS restart.  scene.path 'isotropic' needs levels_Pa and uses unload_levels_Pa (Pa;
    default none), the study's levels; 'ctc' needs sigma_c (Pa) and uses axial_strain (default:
    the scene's).  outputs: 'history' (CSV), 'summary' (one-row CSV), and 'psd' (HDF5 of the PSD
    snapshots; written, possibly empty, when given).  The LAMMPS log goes to ``<log>.lammps``.
    energy_every: sampling interval (steps) of the energy audit, None for none.  Checkpoints
    (:class:`PeriodicPath`) go to ``<history>.work/``, removed once the outputs are written; a
    rerun of a killed job resumes from the last one.
    """
    from dem.material import Material
    from dem.provenance import logging_to, provenance
    from dem.state import read_state
    from dem.tables import write_table

    with logging_to(log_path):
        state, attrs = read_state(state_path)
        material = Material.from_yaml(material_path)
        n = len(state["id"])
        seed = int(np.random.SeedSequence([study["seed"], FRAGMENT_STREAM, n, realization]).generate_state(1)[0])
        scene = Scene.of(scene)
        if scene.path == "isotropic":
            if levels_Pa is None:
                raise ValueError("run_path_rule: an 'isotropic' scene needs levels_Pa (Pa, the study's levels)")
            levels = levels_Pa
            unload = [] if unload_levels_Pa is None else unload_levels_Pa
            inputs = {"path": "isotropic", "levels_Pa": levels, "unload_levels_Pa": unload}
        elif scene.path == "ctc":
            if sigma_c is None:
                raise ValueError("run_path_rule: a 'ctc' scene needs sigma_c (Pa)")
            inputs = {"path": "ctc", "sigma_c_Pa": float(sigma_c), "axial_strain": axial_strain}
        else:
            raise ValueError(f"scene '{scene.name}' field 'path': a periodic path is 'isotropic' or 'ctc', "
                             f"got '{scene.path}'")
        workdir = Path(outputs["history"]).with_suffix(".work")
        wall0 = time.time()
        with PeriodicPath(restart_path, scene, material, state, seed=seed, log_path=f"{log_path}.lammps",
                          energy_every=energy_every, dump_dir=series_dir(outputs["history"]),
                          workdir=workdir, path_inputs=inputs) as run:
            if scene.path == "isotropic":
                result = run.isotropic(levels, unload)
            else:
                result = run.ctc(float(sigma_c), axial_strain)
        result.summary["wall_time_s"] = time.time() - wall0
        meta = provenance(study, scene, seed=seed, n_grains=n, realization=realization,
                          sigma_c_Pa=sigma_c if sigma_c is not None else "none")
        row = {"study": study["study"], "realization": realization, "scene": scene.name, **result.summary}
        write_table(outputs["summary"], [row])
        write_table(outputs["history"], result.history.assign(realization=realization))
        if outputs.get("psd"):
            write_psd_snapshots(outputs["psd"], result.psd_snapshots, meta)
        clear_workdir(workdir)
        print(f"[{scene.name}] done: {result.summary}")
    return result
