"""Runs of a free aggregate under micro-boundaries: SUBC confinement and the shared run loop.

A :class:`MicroRun` continues a confined realization from its LAMMPS restart (contact
history kept), removes the walls, couples SUBC/KUBC/MUBC through
:class:`dem.boundary.micro.BoundaryCoupling`, and advances in chunks of the scene's check
interval.  After every chunk it refreshes the boundary (skin or interval rule), optionally
adapts the Cundall damping to the boundary speed, and can measure:

* ``contact_stress`` — the contact-based volume average (1/V) sum_c f_c (x) l_c over all
  contacts, from LAMMPS' pair virial (its pressure tensor times the box volume) divided by
  the alpha-shape volume V;
* ``love_weber_stress`` — (1/V) sum_q f_q (x) x_q from the forces the boundary applies
  (eq. 4.48), through :func:`dem.measure.love_weber_stress`;
* ``deformation_gradient`` — F from the ancillary grid fitted to the reference surface
  (:class:`dem.measure.AncillaryGrid`), exact for homogeneous deformations.

Stress tensors are tension positive (Pa).  Adaptive damping (scene numerics
``adaptive_damping``): gamma = clamp((v_b / v_t)^4, damping_min, damping), with v_b the mean
boundary-grain speed and v_t = I sqrt(sigma_c / rho) L / (2 d_mean) the boundary speed at the
scene's inertial number I over an aggregate of size L (the rule of the reference
implementation; fast boundaries are damped hard, quiet ones lightly).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dem.boundary.micro import BoundaryCoupling, boundary_settings
from dem.contact import contact_model
from dem.dump_series import install_dump_series
from dem.engine import Engine, cundall_command, ghost_cutoff_command, restart_commands, setup_commands
from dem.health import RunHealth
from dem.measure import AncillaryGrid, love_weber_stress


@dataclass
class MicroRun:
    """A restarted model under a micro-boundary; see the module docstring.

    restart_file: LAMMPS restart of a confined state.  scene: validated scene with boundary
    'subc' | 'kubc' | 'mubc' (MUBC's kinematic axes and the alpha shape's probe radius from
    its ``boundary_settings``, dem.boundary.micro.boundary_settings).  density: grain material
    density (kg/m^3, for the inertial number).
    sigma_ref: reference confinement (Pa, > 0) setting the target boundary speed.
    setup: instead of a restart, the full list of LAMMPS set-up commands of a fresh model
    (see :meth:`from_data_file`); restart_file is then only a label and may be None.
    """

    restart_file: str
    scene: dict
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

    def __post_init__(self):
        s, n = self.scene, self.scene["numerics"]
        self.boundary_settings = boundary_settings(s)  # kind, kinematic axes, alpha: the scene only
        self.kind, self.kinematic_axes = self.boundary_settings.kind, self.boundary_settings.kinematic_axes
        if not self.sigma_ref > 0:
            raise ValueError(f"sigma_ref must be a positive stress (Pa), got {self.sigma_ref}")
        self.effects = tuple(s["effects"])
        self.engine = Engine(self.log_path)
        if self.setup is not None:
            self.engine.run_commands(self.setup)
        else:
            # neighbour skin is relative to the mean diameter; read it from the restart first
            # the pair model issued again after read_restart: the scene's contact law over the types
            contact = contact_model(s, self.types) if self.types is not None else None
            self.engine.run_commands(restart_commands(self.restart_file, self.kind, self.effects, n, 1.0e-6,
                                                      self.kinematic_axes, types=contact))
        radii_probe = self.engine.gather("radius", 1)
        self.d_mean = float(2.0 * radii_probe.mean())
        self.engine.command(f"neighbor {n['neighbor_skin'] * self.d_mean:.10g} bin")
        self.engine.command(ghost_cutoff_command(float(radii_probe.max()), n["neighbor_skin"] * self.d_mean))
        self.gamma = n["damping"] if "cundall_damping" in self.effects else None
        self.step = 0
        self.coupling = BoundaryCoupling(self.engine, self.kind, stress=self.stress,
                                         velocity_gradient=self.velocity_gradient,
                                         kinematic_axes=self.kinematic_axes,
                                         alpha_radius_factor=self.boundary_settings.alpha_radius_factor,
                                         skin=n["boundary_skin"], every=n["boundary_every"])
        self.engine.run(0)
        # the contact virial of the state as read, before the boundary sets any velocity (KUBC
        # stops its grains, which changes the damping part of their contact forces)
        self.start_virial = self.engine.contact_virial()
        x, r = self.coupling.positions()
        self.coupling.update(0, x, r)
        self.dumps = install_dump_series(self.engine, s, self.dump_dir)
        # a fresh force evaluation with the boundary group in place, so that the stored
        # reactions (KUBC, MUBC) and every measure are current from the start
        self.engine.run(0)
        self.reference_positions = x
        self.grid = AncillaryGrid.from_reference(x, self.coupling.caps.ids)
        self.volume0 = self.coupling.caps.volume
        self.history: list[dict] = []
        self._needs_setup = True
        # run health (dem.health): checked at every record; default state path beside the log
        self.health = RunHealth(self.engine, s, f"{self.kind} {s.get('name')}", self.density, self.d_mean,
                                self.types, last_good_path=self.health_path or RunHealth.path_beside(self.log_path))

    @classmethod
    def from_data_file(cls, data_file, bounds, types, scene: dict, density: float, sigma_ref: float,
                       time_step: float, log_path=None, stress=None, velocity_gradient=None,
                       progress=print, dump_dir=None) -> "MicroRun":
        """A fresh model from a LAMMPS data file (dem.engine.write_data_file) under the scene's
        micro-boundary, with no contact history (e.g. a constructed lattice).

        bounds: (3,2) box lo/hi (m) of the data file; types: dem.engine.AtomTypes;
        time_step: s; stress (3,3) Pa and velocity_gradient (3,3) 1/s as for the constructor.
        """
        radii = _data_file_radii(data_file)
        skin = scene["numerics"]["neighbor_skin"] * 2.0 * float(radii.mean())
        cmds = setup_commands(scene["boundary"], np.asarray(bounds, dtype=float), str(data_file), types,
                              scene["effects"], scene["numerics"], time_step, skin,
                              scene.get("cohesion"), scene.get("rolling"),
                              kinematic_axes=boundary_settings(scene).kinematic_axes,
                              contact=contact_model(scene, types))
        return cls(str(data_file), scene, density, sigma_ref, log_path,
                   stress=np.zeros((3, 3)) if stress is None else stress,
                   velocity_gradient=np.zeros((3, 3)) if velocity_gradient is None else velocity_gradient,
                   progress=progress, setup=cmds, types=types, dump_dir=dump_dir)

    @property
    def time_step(self) -> float:
        """The model's time step (s)."""
        return float(self.engine.lmp.extract_global("dt"))

    def write_restart(self, path) -> np.ndarray:
        """Write a LAMMPS restart of the current state (atoms, contact history, time step) and
        return its contact virial ((6,) J, dem.engine.Engine.contact_virial), which a read of
        the restart must reproduce (dem.engine.check_restart_read)."""
        virial = self.engine.contact_virial()
        self.engine.command(f"write_restart {path}")
        return virial

    # -- loads --------------------------------------------------------------------------
    def set_load(self, stress=None, velocity_gradient=None) -> None:
        """Change the applied stress (Pa) and/or velocity gradient (1/s) from now on."""
        if stress is not None:
            self.coupling.stress = np.asarray(stress, dtype=float)
        if velocity_gradient is not None:
            self.coupling.velocity_gradient = np.asarray(velocity_gradient, dtype=float)
        self.coupling.update(self.step)

    # -- measures -----------------------------------------------------------------------
    def volume(self) -> float:
        """Current enclosed volume V (m^3) of the alpha-shape surface at the last update."""
        return float(self.coupling.caps.volume)

    def contact_stress(self) -> np.ndarray:
        """Contact-based average stress over the grains (3,3) Pa, tension positive.

        sigma = (1/V) sum_p sum_c f_c (x) (x_c - x_p): every force on every grain times its
        lever from the grain centre.  Grain-grain contacts give the pair virial
        sum f_c (x) l_c (LAMMPS' pressure tensor times the box volume); a boundary grain q
        also carries the boundary force f_q acting at its surface point x_q, lever x_q - x_q^c.
        Without that term the average would refer to the volume enclosed by the boundary
        grains' centres instead of the surface.  In static equilibrium this equals the
        Love-Weber stress of the boundary forces exactly, so the two agree only as far as
        the aggregate is in equilibrium.
        """
        p = self.engine.compute_vector("pressure_virial", 6)  # compression positive, box volume
        box = self.engine.box()
        v_box = float(np.prod(box[:, 1] - box[:, 0]))
        xx, yy, zz, xy, xz, yz = -p * v_box
        internal = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        caps = self.coupling.caps
        centres = self.engine.gather("x", 3)[caps.ids]
        lever = np.einsum("qi,qj->ij", self.coupling.boundary_reaction(), caps.centroid - centres)
        total = internal + 0.5 * (lever + lever.T)
        return total / self.volume()

    def love_weber_stress(self) -> np.ndarray:
        caps = self.coupling.caps
        return love_weber_stress(self.coupling.boundary_reaction(), caps.centroid, caps.volume).stress

    def deformation_gradient(self) -> np.ndarray:
        x, _ = self.coupling.positions()
        return self.grid.deformation_gradient(x)

    def unbalanced_ratio(self) -> float:
        self._needs_setup = True
        return self.engine.unbalanced_force_ratio(self.gamma)

    # -- running ------------------------------------------------------------------------
    def _adapt_damping(self) -> None:
        n = self.scene["numerics"]
        if self.gamma is None or not n.get("adaptive_damping", False):
            return
        v = self.engine.gather("v", 3)[self.coupling.caps.ids]
        v_b = float(np.linalg.norm(v, axis=1).mean())
        box = self.engine.box()
        size = float(np.mean(box[:, 1] - box[:, 0]))
        v_t = n["inertial_number"] * math.sqrt(self.sigma_ref / self.density) * size / (2.0 * self.d_mean)
        gamma = min(n["damping"], max(n["damping_min"], (v_b / v_t) ** 4))
        if abs(gamma - self.gamma) > 0.05 * self.gamma:
            self.engine.run_commands(["unfix cundall", cundall_command(gamma)])
            self.gamma = gamma
            self._needs_setup = True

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
        if self.kind == "subc":
            self.engine.command("velocity all zero linear")
            self.engine.command("velocity all zero angular")

    def advance(self, steps: int) -> None:
        """Advance ``steps`` time steps in chunks, keeping the boundary current."""
        interval = self.scene["numerics"]["check_interval"]
        done = 0
        while done < steps:
            chunk = min(interval, steps - done)
            self.remove_rigid_motion()
            updated = self.coupling.maybe_update(self.step)
            self.dumps.surface(self.coupling.caps)
            self._adapt_damping()
            with self.health.guard():  # LAMMPS' lost-atom stop becomes a HealthError
                self.engine.run(chunk, setup=(updated and self.coupling.needs_setup_after_update)
                                or self._needs_setup)
            self._needs_setup = False
            self.step += chunk
            done += chunk
        self.coupling.maybe_update(self.step)

    def record(self, **extra) -> dict:
        sigma = self.contact_stress()
        f = self.deformation_gradient()
        row = {"step": self.step, "volume_m3": self.volume(), "n_boundary": int(self.coupling.caps.n_boundary),
               "boundary_updates": self.coupling.n_updates, "kinetic_energy_J": self.engine.compute_scalar("kinetic"),
               "damping": self.gamma if self.gamma is not None else 0.0,
               "mean_stress_Pa": float(-np.trace(sigma) / 3.0)}
        for i, a in enumerate("xyz"):
            for j, b in enumerate("xyz"):
                if j >= i:
                    row[f"stress_{a}{b}_Pa"] = float(sigma[i, j])
                row[f"F_{a}{b}"] = float(f[i, j])
        row.update(extra)
        self.history.append(row)
        # the inertial number only where the boundary prescribes the deformation (KUBC): under
        # tractions the rate is the aggregate's own response, judged by its kinetic energy
        self.health.check(self.step, row["mean_stress_Pa"], self.sigma_ref, row["volume_m3"],
                          f if self.kind == "kubc" else None)
        return row

    def equilibrate(self, max_steps: int | None = None, tolerance: float | None = None, label: str = "") -> dict:
        """Advance until the unbalanced-force ratio is below the scene tolerance.

        Raises RuntimeError naming the limit when max_steps (scene default) pass first.
        """
        eq = self.scene["equilibrium"]
        max_steps = eq["max_steps"] if max_steps is None else max_steps
        tolerance = eq["unbalanced_force_tolerance"] if tolerance is None else tolerance
        interval = self.scene["numerics"]["check_interval"]
        start, t0, last = self.step, time.time(), 0.0
        while True:
            ratio = self.unbalanced_ratio()
            row = self.record(unbalanced_force_ratio=ratio, phase=label)
            if time.time() - last > 5.0:
                last = time.time()
                self.progress(f"[{self.kind} {label}] step {self.step:>8d}  p = {row['mean_stress_Pa'] / 1e6:8.4f} MPa  "
                              f"unbalanced {ratio:.2e}  boundary {row['n_boundary']}  V {row['volume_m3']:.4e} m3  "
                              f"damping {row['damping']:.2f}  wall {last - t0:6.1f} s")
            if ratio < tolerance:
                return row
            if self.step - start >= max_steps:
                raise RuntimeError(
                    f"{self.kind} {label}: no equilibrium after {max_steps} steps (unbalanced force ratio "
                    f"{ratio:.3g} > {tolerance:g}); raise equilibrium.max_steps or lower numerics.inertial_number "
                    f"in scene '{self.scene['name']}'")
            self.advance(10 * interval)

    def state_arrays(self) -> dict:
        arrays = self.engine.state_arrays()
        arrays["box"] = self.engine.box()
        return arrays

    def close(self) -> None:
        self.engine.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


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


def subc_confine(restart_file, scene: dict, sigma_c: float, density: float, log_path=None, progress=print, *,
                 types, dump_dir=None):
    """Replace the walls of a box-confined state by SUBC at sigma_c I and equilibrate.

    types: the model's dem.engine.AtomTypes, required: the pair model is issued again after
    the restart is read, without which a restart can come back with wrong contact forces
    (dem.engine.restart_commands).  dump_dir: folder of the scene's dump series (None: none).
    Returns (MicroRun still open, final history row).  The caller writes outputs and closes.
    """
    run = MicroRun(str(restart_file), scene, density, sigma_c, log_path, stress=isotropic(sigma_c),
                   progress=progress, types=types, dump_dir=dump_dir)
    run.record(unbalanced_force_ratio=math.nan, phase="start")
    final = run.equilibrate(label="SUBC confinement")
    return run, final
