"""Apparent moduli of a periodic cell from small strain probes of the cell itself.

The periodic counterpart of the KUBC probes of :mod:`dem.probes`: from the confined periodic
state (its LAMMPS restart), every probe starts afresh from the same settled state and
prescribes one small strain increment on the *cell* (``fix deform`` with ``remap x``: the
grains are carried affinely with the cell, then relax), holds the cell fixed until the
interior is in equilibrium, and measures

* the stress: the contact virial of the cell, (1/V) sum_c f_c (x) l_c over every contact
  (:meth:`dem.engine.Engine.contact_stress`; tension positive, Pa).  A periodic cell has no
  boundary, so there is no boundary-force (Love-Weber) estimate;
* the strain: from the cell matrix h (columns: the cell's edge vectors, m),
  F = h h_ref^-1, exact for a periodic cell.

Probe set, directions, sizes (scene ``numerics.probe_strain``), ramp and hold lengths (the
scene's step counts, inertial-number bound and wave transits of the cell,
:func:`dem.probes.probe_schedule`; the cell's edge is V^(1/3)), the two halves (secant: confined state
to the probe end; tangent: second half) and the equilibrium test are those of the KUBC probe,
so the two are compared like with like.  A shear probe ij is applied as a tilt of the cell
(simple shear of engineering strain probe_strain: LAMMPS cells are upper-triangular), whose
symmetric part is the KUBC probe's pure shear; the measured strain is the symmetric part of
F_b F_a^-1 - I either way, so the difference is a rotation of order probe_strain.

Assembly (least-squares stiffness, Voigt-type isotropic projection, the isotropic probe's
bulk modulus) and the row format are those of :func:`dem.probes.probe_rows` with boundary
'periodic' (``tensor`` 'stiffness', no Love-Weber columns).

Resuming is that of :func:`dem.probes.run_probes`: given a dem.run.Ledger, the settled restart
stays in the job's work folder, the settle and each probe ('periodic <probe>') are committed as
they end, and a job run again computes only the probes missing.
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from dem.boundary import Periodic, check_boundary
from dem.boundary.periodic import CellMeasures
from dem.contact import contact_model
from dem.engine import AtomTypes, ClosedOnExit
from dem.probes import (PROBES, ProbeResult, ProbeState, check_probe_scene, checked_start, probe_fingerprint,
                        probe_result_from_json, probe_result_to_json, probe_rows, probe_schedule, solid_volume,
                        strain_direction)
from dem.run import Ledger, Run, clear_workdir
from dem.scene import Scene
from dem.state import atomic_path


def tilt_increment(strain: np.ndarray) -> np.ndarray:
    """Upper-triangular displacement gradient D (3,3) whose symmetric part is ``strain``.

    strain: symmetric small-strain increment (3,3).  The cell goes to (I + D) h, which stays
    upper-triangular (a LAMMPS cell) when h is: normal parts on the diagonal, each shear
    eps_ij (i < j) as a tilt D_ij = 2 eps_ij (simple shear of engineering strain 2 eps_ij).
    """
    e = np.asarray(strain, dtype=float)
    if e.shape != (3, 3) or not np.allclose(e, e.T, rtol=0, atol=1e-15 * max(1.0, np.abs(e).max())):
        raise ValueError(f"strain must be a symmetric (3,3) tensor, got {e.tolist()}")
    return np.diag(np.diag(e)) + 2.0 * np.triu(e, 1)


class PeriodicCell(ClosedOnExit):
    """A confined periodic state read from its restart, cell made triclinic, held or deformed:
    a driver of one :class:`dem.run.Run` (``run``).

    restart_file: LAMMPS restart of a periodic state; scene: validated scene with boundary
    'periodic' (numerics and equilibrium of the probes); types: the model's AtomTypes (the
    pair model is issued again after the restart, see dem.engine.restart_commands);
    radius: (N,) grain radii, m (neighbour skin and ghost cutoff); density: grain density,
    kg/m^3, and reference_stress: the confinement, Pa (default the mean stress read back), for
    the run health (:mod:`dem.health`), checked at every equilibrium check and snapshot, with
    the last good state written beside the log on a failure.
    """

    def __init__(self, restart_file, scene: Scene | dict, types: AtomTypes, radius, log_path=None,
                 density: float = math.nan, reference_stress: float | None = None):
        scene = Scene.of(scene)
        check_boundary(scene, Periodic.names, "a periodic-cell probe needs")
        self.scene, self.types = scene, types
        radius = np.asarray(radius, dtype=float)
        self.d_mean = float(2.0 * radius.mean())
        skin = scene.numerics.neighbor_skin * self.d_mean
        self.run = Run(scene, log_path)
        # the pair model issued again after read_restart is the scene's contact law over the types
        self.run.start_from_restart(restart_file, contact_model(scene, types), skin)
        # shear probes tilt the cell; a restart of a probe state is triclinic already
        if not self.run.triclinic:
            self.engine.command("change_box all triclinic")
        self.run.set_ghost_cutoff(float(radius.max()), skin)
        self.engine.run(0)
        self.start_virial = self.engine.contact_virial()  # the state as read (dem.probes.checked_start)
        self.run.needs_setup = False
        self.measures = CellMeasures(self.run)  # the cell as read in is F's reference
        self.sigma_ref = float(reference_stress) if reference_stress else max(self.mean_stress(), 0.0)
        self.run.watch(f"periodic probe ({scene.name})", density, self.d_mean, types)

    # the run's engine, step counter and health, as the probe drivers read them
    engine = property(lambda self: self.run.engine)
    step = property(lambda self: self.run.step)
    health = property(lambda self: self.run.health)
    time_step = property(lambda self: self.run.time_step)

    def mean_stress(self) -> float:
        """Contact mean stress, Pa, compression positive."""
        return -float(np.trace(self.contact_stress())) / 3.0

    def check_health(self, force: bool = False) -> None:
        """Run health now (when due, or ``force``); the cell's F gives the strain rate."""
        self.health.check(self.step, self.mean_stress(), self.sigma_ref, self.volume(),
                          self.deformation_gradient(), force=force)

    # the cell's measures (dem.boundary.periodic.CellMeasures): h, F = h h_ref^-1, |det h|, the
    # contact stress (3,3) Pa, tension positive
    cell = property(lambda self: self.measures.cell)
    deformation_gradient = property(lambda self: self.measures.deformation_gradient)
    volume = property(lambda self: self.measures.volume)
    contact_stress = property(lambda self: self.measures.stress)

    def unbalanced_ratio(self) -> float:
        return self.run.unbalanced_ratio()

    def advance(self, steps: int) -> None:
        self.run.advance(steps)

    def deform(self, displacement_gradient: np.ndarray, steps: int) -> None:
        """Take the cell from h to (I + D) h linearly over ``steps`` (D upper-triangular,
        :func:`tilt_increment`), grains carried affinely (``remap x``), then stop the cell."""
        D = np.asarray(displacement_gradient, dtype=float)
        if np.any(np.tril(D, -1) != 0.0):
            raise ValueError("the displacement gradient of a LAMMPS cell must be upper-triangular")
        lo, hi, *_ = self.engine.lmp.extract_box()
        h_end = (np.eye(3) + D) @ self.cell()
        centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
        spec = " ".join(f"{a} final {centre[i] - 0.5 * h_end[i, i]:.17g} {centre[i] + 0.5 * h_end[i, i]:.17g}"
                        for i, a in enumerate("xyz"))
        spec += f" xy final {h_end[0, 1]:.17g} xz final {h_end[0, 2]:.17g} yz final {h_end[1, 2]:.17g}"
        # fix deform changes the cell linearly from the run's first to its last step
        self.engine.command(f"fix probe_deform all deform 1 {spec} remap x")
        self.run.needs_setup = True
        self.advance(int(steps))
        self.engine.command("unfix probe_deform")
        self.run.needs_setup = True

    def equilibrate(self, tolerance: float | None = None, label: str = "", progress=None) -> float:
        """Hold the cell until the unbalanced-force ratio is below ``tolerance`` (default the
        scene's); returns the ratio.  Raises RuntimeError after equilibrium.max_steps."""
        report = None if progress is None else (
            lambda ratio, _: progress(f"[periodic {label}] step {self.step:>8d}  unbalanced {ratio:.2e}"))
        ratio, _ = self.run.equilibrate(lambda ratio: self.check_health(), tolerance=tolerance,
                                        what=f"periodic {label}", report=report)
        return ratio

    def snapshot(self, unbalanced: float) -> ProbeState:
        self.check_health(force=True)
        nan = np.full((3, 3), math.nan)  # no boundary forces in a periodic cell
        return ProbeState(self.contact_stress(), nan, np.zeros((3, 3)), self.deformation_gradient(), self.volume(),
                          self.step, float(unbalanced))

    def close(self) -> None:
        self.run.close()



def periodic_probe(start, name: str, sigma_c: float, density: float, size: float | None = None,
                   tolerance: float | None = None) -> ProbeResult:
    """One strain probe of a periodic cell.

    start: callable returning a fresh :class:`PeriodicCell` at the settled confined state;
    name: one of dem.probes.PROBES; sigma_c: confinement (Pa, for the ramp rate); density:
    kg/m^3; size: probe strain eps_p (default the scene's numerics.probe_strain); tolerance:
    unbalanced-force tolerance (default the scene's).  Returns a ProbeResult (boundary
    'periodic'; ``applied`` zeros and ``love_weber`` NaN in its states).
    """
    t0 = time.time()
    run = start()
    try:
        n = check_probe_scene(run.scene, "periodic")
        size = n.probe_strain if size is None else float(size)
        half = 0.5 * size * strain_direction(name)
        states = [run.snapshot(run.unbalanced_ratio())]
        steps0 = run.step
        schedule = probe_schedule(run, 0.5 * size, sigma_c, density)
        for k in (1, 2):
            run.deform(tilt_increment(half), schedule.ramp)
            # a minimum hold lets the increment's wave cross the cell before the first check
            run.advance(schedule.hold)
            states.append(run.snapshot(run.equilibrate(tolerance, f"probe {name} half {k}")))
        return ProbeResult(name, "periodic", states, 2.0 * half, run.step - steps0, time.time() - t0,
                           run.engine.natoms, solid_volume(run), run.health.summary(), schedule)
    finally:
        run.close()


def cell_start(restart_file, scene: dict, types: AtomTypes, radius, expected_virial=None,
               log_path=None, progress=print, density: float = math.nan, reference_stress: float | None = None,
               written_by: str = "the probe settle (dem.periodic_probe.run_periodic_probes)"):
    """Factory of fresh PeriodicCells read from ``restart_file``.  With ``expected_virial`` (the
    contact virial, (6,) J, the restart was written with) each start checks that it reads back
    the same contact forces and stops with dem.engine.RestartMismatch when it does not."""

    def start():
        return checked_start(PeriodicCell(restart_file, scene, types, radius, log_path, density, reference_stress),
                             expected_virial, restart_file, written_by)
    return start


def run_periodic_probes(restart_file, scene: dict, sigma_c: float, density: float, types: AtomTypes, radius,
                        log_path=None, progress=print, probes=PROBES, base: dict | None = None,
                        settle: bool = True, ledger: Ledger | None = None) -> tuple[list[dict], list[ProbeResult]]:
    """The probe set of a confined periodic cell.

    restart_file: LAMMPS restart of the confined cell (dem.confine); scene: the periodic probe
    scene (boundary 'periodic', numerics probe_*); sigma_c: Pa; density: kg/m^3; types:
    AtomTypes of the state; radius: (N,) m; probes: names (at least six spanning all Voigt
    components); base: columns copied into every row.  settle: first hold the cell fixed until
    the scene's equilibrium tolerance holds (the confinement stops at a looser one) and start
    every probe from that state; settle_steps, settle_s and the settled mean stress
    (``settled_mean_stress_Pa``) are then in every row.  ledger: a dem.run.Ledger keyed by
    :func:`periodic_fingerprint` of these inputs, or None (as in dem.probes.run_probes: the
    settled restart goes to its work folder, finished pieces are committed and taken from it).

    Returns (rows, results): one row per modulus kind (secant, tangent) in the format of
    dem.probes.run_probes (boundary 'periodic'), and the ProbeResults.
    """
    for p in probes:
        if p not in PROBES:
            raise ValueError(f"probes: unknown probe '{p}'; allowed: {PROBES}")
    check_probe_scene(scene, "periodic")
    base = dict(base or {})
    with tempfile.TemporaryDirectory(prefix="periodic_probes_") as tmp:
        # without a ledger the settled restart is temporary; with one it outlives a kill
        settled = ledger.file("settled.restart") if ledger is not None else Path(tmp) / "settled.restart"
        if settle:
            done = ledger.get("settle") if ledger is not None and settled.is_file() else None
            if done is None:
                t0 = time.time()
                with PeriodicCell(restart_file, scene, types, radius, f"{log_path}.settle" if log_path else None,
                                  density, sigma_c) as cell:
                    cell.equilibrate(label="settle before probes", progress=progress)
                    p_settled = cell.mean_stress()
                    with atomic_path(settled) as part:
                        virial = cell.run.write_restart(part)
                    done = {"virial": virial, "settle_steps": cell.step, "settle_s": time.time() - t0,
                            "settled_mean_stress_Pa": p_settled}
                if ledger is not None:
                    ledger.put("settle", done)
            else:
                progress(f"[periodic probes] settled state from the ledger: {settled}")
            expected = np.asarray(done["virial"], dtype=float)
            base.update(settle_steps=int(done["settle_steps"]), settle_s=float(done["settle_s"]),
                        settled_mean_stress_Pa=float(done["settled_mean_stress_Pa"]))
            restart_file = settled
        else:
            expected = None
        results = []
        for p in probes:
            piece = f"periodic {p}"
            if ledger is not None and piece in ledger:
                results.append(probe_result_from_json(ledger.get(piece)))
                progress(f"[periodic probe {p}] from the ledger")
                continue
            log = f"{log_path}.periodic_{p}" if log_path else None
            start = cell_start(restart_file, scene, types, radius, expected, log, progress, density, sigma_c)
            r = periodic_probe(start, p, sigma_c, density)
            if ledger is not None:
                ledger.put(piece, probe_result_to_json(r))
            progress(f"[periodic probe {p}] {r.steps} steps, {r.wall_s:.1f} s")
            results.append(r)
    return probe_rows("periodic", results, results[0].states[0], sigma_c, base), results


def periodic_fingerprint(restart_file, scene: dict, sigma_c: float, density: float, types: AtomTypes, radius,
                         probes=PROBES, settle: bool = True) -> str:
    """The ledger key of :func:`run_periodic_probes` on these inputs (dem.probes.probe_fingerprint,
    the radii, (N,) m, included: they set the skin, ghost cutoff and the time-scale checks)."""
    return probe_fingerprint(restart_file, scene, sigma_c, density, probes, types, settle=settle,
                             extra=np.asarray(radius, dtype=float).tolist())


def run_periodic_probes_rule(state_path, restart_path, study: dict, material_path, scene: dict, sigma_c: float,
                             realization: int, output, log_path, base: dict | None = None) -> list[dict]:
    """Rule entry point: the probe set of one confined periodic cell (dem.confine's state HDF5
    and restart) to a CSV of probe rows (columns ``study``, ``realization``, ``sve`` 'periodic'
    plus ``base``).  The LAMMPS logs go to ``<log>.lammps.*``; finished probes are committed to
    ``<output>.work/`` (dem.run.Ledger), removed once the CSV is written."""
    from dem.material import Material
    from dem.provenance import logging_to
    from dem.tables import write_table
    from dem.state import read_state

    with logging_to(log_path):
        state, _ = read_state(state_path)
        material = Material.from_yaml(material_path)
        types = AtomTypes.from_state(state, material.poisson_ratio, material.restitution)
        workdir = Path(output).with_suffix(".work")
        ledger = Ledger(workdir, periodic_fingerprint(restart_path, scene, sigma_c, material.density, types,
                                                      state["radius"]))
        rows, _ = run_periodic_probes(restart_path, scene, sigma_c, material.density, types, state["radius"],
                                      log_path=f"{log_path}.lammps",
                                      base={"study": study["study"], "realization": int(realization),
                                            "sve": "periodic", **(base or {})}, ledger=ledger)
        write_table(output, rows)
        clear_workdir(workdir)
        print(f"periodic cell r{realization}: {rows[0]['n_grains']} grains, "
              + ", ".join(f"{r['modulus_kind']} K = {r['K_Pa'] / 1e6:.1f} MPa G = {r['G_Pa'] / 1e6:.1f} MPa" for r in rows))
    return rows
