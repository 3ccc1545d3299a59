"""Run health: the invariants every simulation checks about itself, and the stop when one fails.

Each run (confinement, micro-boundary run, finite-strain path) owns one :class:`RunHealth`.
At its progress points, at most every ``health.check_every`` steps and at every forced check
(stage ends, checkpoints), the run hands it the current mean stress, reference stress, volume
and cell; the monitor measures five invariants, keeps the worst value of each for the run's
summary, and stops the run with a :class:`HealthError` when one crosses its limit.  The limits
are the scene's ``health`` block (``workflow/schemas/scene.schema.yaml`` holds the defaults).

Invariants (one definition each, pure functions below, SI units):

* lost grains, :func:`lost_atoms`: grains expected minus grains in the model.  LAMMPS itself
  stops a run at the next thermo output when a grain leaves the box
  (``thermo_modify lost error``); :meth:`RunHealth.guard` turns that error into the same
  HealthError;
* overlap ratio, :func:`max_overlap_ratio`: max over touching pairs of
  (r_i + r_j - |x_i - x_j|) / min(r_i, r_j), minimum image on periodic axes.  An unstable
  integration pushes grains through each other (ratio of order 1 and more); Hertz contacts
  of Eglin grains reach about 0.05 at 5 MPa and 0.24 at 400 MPa (300-grain cells);
* kinetic-energy ratio, :func:`kinetic_energy_ratio`: translational kinetic energy of the
  grains over the work scale p_ref V of the cell, p_ref the larger of the current mean stress
  and the run's reference stress (target or confinement).  A quasi-static run at inertial
  number I has a ratio of order I^2 (times (L/d)^2 where the grains carry the affine motion of
  a free aggregate of size L); a blow-up reaches order 1.  Not checked while the packing is
  a gas (below ``gas_stress_fraction`` of the reference stress): a gas has no work scale;
* inertial number, :func:`inertial_number`: I = eps_dot d_mean sqrt(rho / p_ref), eps_dot the
  largest principal logarithmic strain rate of the cell between two progress points
  (:func:`cell_strain_rate`; the largest since the last check is checked), p_ref as above:
  the stress scale the run's rates are set for (a confinement ramps at the rate that gives
  the scene's I at its target, so at the lower stress of the ramp the inertial number is
  higher by design).  An interval from or to a point where the packing is a gas does not
  count.  Only runs that prescribe the deformation pass a cell (confinement servos, paths,
  KUBC); under tractions (SUBC) the rate is the aggregate's own response;
* time-step ratio, :func:`time_step_ratio`: dt over the Rayleigh time of the grain with the
  smallest Rayleigh time present (its inertial mass, so mass scaling counts, and its type's
  Young's modulus), :func:`dem.engine.rayleigh_time_step` with safety 1.

Last good state: every check that passes keeps the grains (ids, types, positions, velocities,
spins, radii, masses, images, box) in memory; the run's start state is the first one.  On a
failure that state is written, as a state file (:func:`dem.state.write_state`), to the
monitor's ``last_good_path`` before the error is raised, and the error names the path.

Cost of one check: a gather of the grains to every rank and a k-d tree search of their
centres, octave of radius by octave (O(N log N)), against check_every steps of O(N) force
evaluations; every rank computes the same values from the same gathered arrays, so all stop
together under MPI.
"""
from __future__ import annotations

import dataclasses
import math
import re
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from dem.engine import rayleigh_time_step
from dem.scene import Scene

# What each limit measures, how the value is printed, and what to change when it is crossed.
LIMITS = {
    "max_lost_atoms": ("lost grains", "{:.0f}",
                       "grains left the box: lower numerics.dt_safety or numerics.inertial_number, "
                       "and check the boundary of the scene"),
    "max_overlap_ratio": ("max overlap / smaller radius", "{:.3g}",
                          "grains are pushed through each other: lower numerics.dt_safety or "
                          "numerics.inertial_number; raise health.max_overlap_ratio only where the "
                          "load really calls for deep contacts (soft grains, very high stress)"),
    "max_kinetic_energy_ratio": ("kinetic energy / (p V)", "{:.3g}",
                                 "the run is not quasi-static: lower numerics.inertial_number "
                                 "(and numerics.gas_rate_factor in a confinement), raise numerics.damping "
                                 "or lower numerics.dt_safety"),
    "max_inertial_number": ("inertial number", "{:.3g}",
                            "the cell deforms too fast for a quasi-static run: lower "
                            "numerics.inertial_number (or the prescribed strain rate)"),
    "max_time_step_ratio": ("time step / Rayleigh time of the smallest grain", "{:.3g}",
                            "the integration is near its stability limit: lower numerics.dt_safety "
                            "(or raise numerics.mass_scaling_quantile where mass scaling is allowed)"),
}

# limit name -> key of the measured value
MEASURE_OF = {"max_lost_atoms": "lost_atoms", "max_overlap_ratio": "overlap_ratio",
              "max_kinetic_energy_ratio": "kinetic_energy_ratio", "max_inertial_number": "inertial_number",
              "max_time_step_ratio": "time_step_ratio"}

MAX_OCTAVES = 6  # radius classes of the overlap search; smaller grains share the last one

_LOST = re.compile(r"Lost atoms: original (\d+) current (\d+)")


class HealthError(RuntimeError):
    """A run crossed a health limit.  Attributes: ``field`` (scene field, e.g.
    'health.max_overlap_ratio'), ``value``, ``limit``, ``step``, ``state_path`` (the last good
    state written), ``values`` (every invariant measured at the failing check)."""

    def __init__(self, message, field, value, limit, step, state_path, values):
        super().__init__(message)
        self.field, self.value, self.limit, self.step = field, value, limit, step
        self.state_path, self.values = state_path, values


def health_limits(scene) -> dict:
    """The scene's ``health`` block (:class:`dem.scene.Health`) as {limit name: value}, keyed as
    :data:`LIMITS` (scenes built in code get the schema's defaults, as a scene file)."""
    return dataclasses.asdict(Scene.of(scene).health)


# --------------------------------------------------------------------------------------
# The invariants
# --------------------------------------------------------------------------------------

def lost_atoms(expected: int, present: int) -> int:
    """Grains expected minus grains in the model (negative: grains appeared)."""
    return int(expected) - int(present)


def max_overlap_ratio(positions: np.ndarray, radii: np.ndarray, bounds: np.ndarray | None = None,
                      periodic=(False, False, False)) -> float:
    """max over touching pairs of (r_i + r_j - |x_i - x_j|) / min(r_i, r_j); 0 without contact.

    positions: (N,3) m; radii: (N,) m; bounds: (3,2) box lo/hi (m), needed on periodic axes,
    where distances are minimum-image (the box must be at least 4 max radii long there).
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    if len(r) < 2:
        return 0.0
    from scipy.spatial import cKDTree
    periodic = np.asarray(periodic, dtype=bool)
    r_max = float(r.max())
    span = np.zeros(3)
    shifted = np.empty_like(x)
    for axis in range(3):
        if periodic[axis]:
            lo, hi = bounds[axis]
            span[axis] = hi - lo
            v = np.mod(x[:, axis] - lo, span[axis])
            shifted[:, axis] = np.where(v >= span[axis], 0.0, v)  # mod may round up to the span
        else:
            # a torus wider than the grains plus twice the search radius: no pair across it
            v = x[:, axis] - x[:, axis].min()
            shifted[:, axis] = v
            span[axis] = float(v.max()) + 4.0 * r_max + 1.0e-12
    # radius octaves: a pair of octaves a, b is searched within r_max(a) + r_max(b) only, so
    # the many pairs of small grains are not searched at the reach of the largest ones
    octave = np.minimum(np.floor(np.log2(r_max / r)).astype(int), MAX_OCTAVES - 1)
    groups = []
    for k in np.unique(octave):
        index = np.flatnonzero(octave == k)
        groups.append((index, float(r[index].max()), cKDTree(shifted[index], boxsize=span)))
    best = 0.0
    for a, (ia, ra, ta) in enumerate(groups):
        for ib, rb, tb in groups[a:]:
            found = ta.sparse_distance_matrix(tb, ra + rb, output_type="ndarray")
            i, j, dist = ia[found["i"]], ib[found["j"]], found["v"]
            keep = i != j
            if not keep.any():
                continue
            i, j, dist = i[keep], j[keep], dist[keep]
            ratio = (r[i] + r[j] - dist) / np.minimum(r[i], r[j])
            best = max(best, float(ratio.max()))
    return best


def kinetic_energy_ratio(kinetic_energy: float, mean_stress: float, reference_stress: float,
                         volume: float) -> float:
    """KE / (p_ref V) with p_ref = max(p, reference stress) (J, Pa, Pa, m^3)."""
    return float(kinetic_energy) / (max(float(mean_stress), float(reference_stress)) * float(volume))


def cell_strain_rate(cell_from: np.ndarray, cell_to: np.ndarray, elapsed: float) -> float:
    """Largest principal logarithmic strain rate (1/s) of the increment F_to F_from^-1 over
    ``elapsed`` seconds; cells: (3,3) deformation gradients (or diag of cell lengths)."""
    increment = np.asarray(cell_to, dtype=float) @ np.linalg.inv(np.asarray(cell_from, dtype=float))
    stretch_sq = np.linalg.eigvalsh(increment.T @ increment)
    return float(np.max(np.abs(0.5 * np.log(stretch_sq)))) / float(elapsed)


def inertial_number(strain_rate: float, d_mean: float, mean_stress: float, density: float) -> float:
    """I = eps_dot d_mean sqrt(rho / p) (1/s, m, Pa, kg/m^3)."""
    return float(strain_rate) * float(d_mean) * math.sqrt(float(density) / float(mean_stress))


def time_step_ratio(time_step: float, radii: np.ndarray, masses: np.ndarray, youngs: np.ndarray,
                    poisson: float) -> float:
    """dt / T_R of the grain with the smallest Rayleigh time present.

    radii (N,) m; masses (N,) kg (inertial, with mass scaling); youngs (N,) Pa, each grain's
    type modulus.  T_R ~ R sqrt(rho / E) at equal Poisson ratio, so the smallest is found by
    that product and computed by :func:`dem.engine.rayleigh_time_step`.
    """
    r = np.asarray(radii, dtype=float)
    rho = np.asarray(masses, dtype=float) / (4.0 / 3.0 * math.pi * r ** 3)
    e = np.asarray(youngs, dtype=float)
    k = int(np.argmin(r * np.sqrt(rho / e)))
    return float(time_step) / rayleigh_time_step(float(r[k]), float(rho[k]), float(e[k]), poisson, 1.0)


def contact_time_step_ratio(time_step: float, radii: np.ndarray, masses: np.ndarray, contact) -> float:
    """dt over the critical time of a contact law other than Hertz's (e.g. the contact time
    pi sqrt(m*/k_n) of linear springs), at the grain that sets it: contact is a
    dem.contact.ContactModel; radii (N,) m, masses (N,) kg."""
    r = np.asarray(radii, dtype=float)
    rho = np.asarray(masses, dtype=float) / (4.0 / 3.0 * math.pi * r ** 3)
    k = contact.critical_grain(r, rho)
    return float(time_step) / contact.time_step(float(r[k]), float(rho[k]), 1.0)


# --------------------------------------------------------------------------------------
# The monitor
# --------------------------------------------------------------------------------------

def gather_grains(engine) -> dict:
    """Every grain of ``engine``'s model (any rank), ordered by id (gaps in the ids allowed):
    ``id``, ``type``, ``image`` (N,), ``position`` (N,3) m, ``velocity`` (N,3) m/s,
    ``angular_velocity`` (N,3) rad/s, ``radius`` (N,) m, ``mass`` (N,) kg, ``box`` (3,2) m."""
    def concat(name, kind, ncols):
        arr = np.ctypeslib.as_array(engine.lmp.gather_concat(name, kind, ncols)).copy()
        return arr.reshape(-1, ncols) if ncols > 1 else arr

    ids = concat("id", 0, 1).astype(np.int64)
    order = np.argsort(ids)
    out = {"id": ids[order]}
    for key, name, kind, n in (("type", "type", 0, 1), ("position", "x", 1, 3), ("velocity", "v", 1, 3),
                               ("angular_velocity", "omega", 1, 3), ("radius", "radius", 1, 1),
                               ("mass", "rmass", 1, 1), ("image", "image", 0, 1)):
        out[key] = concat(name, kind, n)[order]
    out["box"] = engine.box()
    return out


def simulated_time(engine) -> float:
    """Simulated time of ``engine``'s model (s), across changes of the time step."""
    g = engine.lmp.extract_global
    return float(g("atime")) + (int(g("ntimestep")) - int(g("atimestep"))) * float(g("dt"))


class RunHealth:
    """Health checks of one run on one :class:`dem.engine.Engine`.

    scene: the run's scene (its ``health`` block, name); label: the run, for messages;
    density: grain material density (kg/m^3, for the inertial number); d_mean: mean grain
    diameter (m); types: the model's dem.engine.AtomTypes or its dem.contact.ContactModel (needed
    for a law other than Hertz's), or None (then the time step is not checked: the type moduli
    are unknown); last_good_path: where a failure writes the last good
    state (default: a new file in the system's temporary folder); expected_atoms: grain count
    the model must keep (default: the count at the start; set it after a deliberate change,
    e.g. crushing); start_step: the run's step counter at the start (the start state is the
    first good state).  ``d_mean`` may be updated as the grains change size.
    """

    def __init__(self, engine, scene, label: str, density: float, d_mean: float, types=None,
                 last_good_path=None, expected_atoms: int | None = None, start_step: int = 0):
        self.engine, self.scene, self.label = engine, Scene.of(scene), label
        self.limits = self.scene.health  # typed limits; the checked ones by name (LIMITS)
        self.density, self.d_mean, self.types = float(density), float(d_mean), types
        if last_good_path is None:
            last_good_path = Path(tempfile.mkdtemp(prefix="run_health_")) / "last_good.h5"
        self.last_good_path = Path(last_good_path)
        self.expected_atoms = engine.natoms if expected_atoms is None else int(expected_atoms)
        self.worst = {key: math.nan for key in MEASURE_OF.values()}
        self.n_checks = 0
        self._last_step = None
        self._last_cell = None  # (simulated time s, cell (3,3), loaded) at the last progress point
        self._inertial_pending = math.nan  # largest inertial number since the last check
        self.good = self._snapshot(start_step, {})
        self.notes: dict[str, str] = {}

    @staticmethod
    def path_beside(log_path):
        """A last-good-state path next to a run's log, '<log less its last suffix>.last_good.h5',
        or None without a log."""
        if not log_path:
            return None
        p = Path(log_path)
        return p.with_name(f"{p.stem}.last_good.h5")

    def _snapshot(self, step, values, grains=None) -> dict:
        return {"step": int(step), "values": dict(values),
                "grains": grains if grains is not None else gather_grains(self.engine)}

    # -- checking ----------------------------------------------------------------------
    def track_rate(self, mean_stress: float, reference_stress: float, cell) -> None:
        """Follow the cell between two progress points (cheap: no gather); the inertial number
        of the next check is the largest over the intervals since the last one.

        An interval counts only when the packing is loaded at both ends (mean stress at least
        ``gas_stress_fraction`` of the reference stress): a confinement servo drives a gas
        faster, by design, and decides so at the start of each interval.
        """
        now = simulated_time(self.engine)
        cell = np.asarray(cell, dtype=float)
        if cell.ndim == 1:
            cell = np.diag(cell)
        loaded = mean_stress >= self.limits.gas_stress_fraction * reference_stress
        last = self._last_cell
        if last is not None and last[2] and loaded and now > last[0]:
            rate = cell_strain_rate(last[1], cell, now - last[0])
            value = inertial_number(rate, self.d_mean, max(mean_stress, reference_stress), self.density)
            if not (value <= self._inertial_pending):  # nan pending: first interval
                self._inertial_pending = value
        self._last_cell = (now, cell, loaded)

    def measure(self, mean_stress: float, reference_stress: float, volume: float,
                grains: dict | None = None) -> dict:
        """The five invariants now (see the module docstring); nan where not defined.  The
        inertial number is the largest since the last measure (:meth:`track_rate`)."""
        grains = gather_grains(self.engine) if grains is None else grains
        periodic = tuple(bool(p) for p in self.engine.lmp.extract_box()[5])
        values = {"lost_atoms": lost_atoms(self.expected_atoms, self.engine.natoms),
                  "overlap_ratio": max_overlap_ratio(grains["position"], grains["radius"], grains["box"], periodic),
                  "kinetic_energy_ratio": math.nan,
                  "inertial_number": self._inertial_pending, "time_step_ratio": math.nan}
        if mean_stress >= self.limits.gas_stress_fraction * reference_stress:
            # a gas has no work scale: its kinetic energy grows with the box (v ~ rate x size)
            values["kinetic_energy_ratio"] = kinetic_energy_ratio(self.engine.compute_scalar("kinetic"),
                                                                  mean_stress, reference_stress, volume)
        self._inertial_pending = math.nan
        if self.types is not None:
            dt = float(self.engine.lmp.extract_global("dt"))
            law = getattr(self.types, "law", "hertz")
            if law == "hertz":
                types = getattr(self.types, "types", self.types)  # a ContactModel's AtomTypes
                youngs = np.asarray(types.youngs_modulus, dtype=float)[grains["type"] - 1]
                values["time_step_ratio"] = time_step_ratio(dt, grains["radius"], grains["mass"], youngs,
                                                            types.poisson_ratio)
            else:
                values["time_step_ratio"] = contact_time_step_ratio(dt, grains["radius"], grains["mass"],
                                                                    self.types)
        return values

    def check(self, step: int, mean_stress: float, reference_stress: float, volume: float, cell=None,
              force: bool = False) -> dict | None:
        """Follow the cell (:meth:`track_rate`, every call) and, when due (``check_every`` steps
        since the last check, the first call, or ``force``), measure and compare with the limits;
        returns the values measured, or None when not due.

        mean_stress, reference_stress: Pa, compression positive; volume: m^3 of the cell or
        aggregate; cell: (3,3) deformation gradient or (3,) cell lengths, for the strain rate
        (None: no inertial number).  Call it at every progress point (chunk, record).
        Raises HealthError (after writing the last good state) when a limit is crossed.
        """
        if cell is not None:
            self.track_rate(mean_stress, reference_stress, cell)
        if self._last_step is not None and (step == self._last_step or (
                not force and step - self._last_step < self.limits.check_every)):
            return None  # checked at this step already, or not due
        grains = gather_grains(self.engine)
        values = self.measure(mean_stress, reference_stress, volume, grains)
        self._last_step = step
        self.n_checks += 1
        for key, value in values.items():
            if not math.isnan(value) and not (value <= self.worst[key]):  # nan worst: first value
                self.worst[key] = float(value)
        for name, key in MEASURE_OF.items():
            if values[key] > getattr(self.limits, name):  # nan compares False: not checked
                raise self.failure(name, values[key], step, values)
        self.good = self._snapshot(step, values, grains)
        return values

    def books(self) -> dict:
        """What a checkpoint keeps of the monitor (JSON-ready): the worst values, the number of
        checks and the step of the last one, so a resumed run reports the whole run, and the
        interval tracking of the inertial number (the last progress point and the largest value
        since the last check), so that a resumed run measures the interval it was killed in."""
        last = self._last_cell
        return {"worst": dict(self.worst), "n_checks": self.n_checks, "last_step": self._last_step,
                "last_cell": None if last is None else [float(last[0]), np.asarray(last[1]).tolist(), bool(last[2])],
                "inertial_pending": self._inertial_pending}

    def restore(self, books: dict) -> None:
        """Take up the monitor's books from a checkpoint (:meth:`books`)."""
        self.worst.update({k: float(v) for k, v in books["worst"].items()})
        self.n_checks = int(books["n_checks"])
        self._last_step = books["last_step"]
        last = books.get("last_cell")
        self._last_cell = None if last is None else (float(last[0]), np.asarray(last[1], dtype=float), bool(last[2]))
        self._inertial_pending = float(books.get("inertial_pending", math.nan))

    def summary(self) -> dict:
        """Worst value of each invariant over the run's checks, and the number of checks."""
        out = {"health_checks": self.n_checks}
        for key, value in self.worst.items():
            out[f"health_max_{key}"] = value
        return out

    def note(self, key: str, text: str) -> None:
        """A line added to a failure message (e.g. where the last checkpoint is); a later note
        of the same key replaces it."""
        self.notes[key] = text

    def failure(self, name: str, value: float, step: int, values: dict) -> HealthError:
        """Write the last good state and return the HealthError for limit ``name`` crossed by ``value``."""
        from dem.state import write_state
        what, fmt, hint = LIMITS[name]
        limit = getattr(self.limits, name)
        field = f"health.{name}"
        scene = self.scene.name or "?"
        good = self.good
        attrs = {"scene": scene, "run": self.label, "step": good["step"], "failed_step": int(step),
                 "failed_field": field, "failed_value": float(value), "limit": float(limit),
                 "values": good["values"], "failed_values": values}
        message = (f"run health [{self.label}] at step {step}: {what} {fmt.format(value)} > {fmt.format(limit)} "
                   f"(scene '{scene}' field '{field}'): {hint}. Last good state (step {good['step']}) written to "
                   f"{self.last_good_path}")
        attrs["message"] = message
        write_state(self.last_good_path, good["grains"], attrs)
        if self.notes:
            message += "; " + "; ".join(self.notes.values())
        return HealthError(message, field, float(value), float(limit), int(step), str(self.last_good_path), values)

    @contextmanager
    def guard(self):
        """Turn LAMMPS' own lost-atom stop (``thermo_modify lost error``) inside the block into
        a HealthError on ``health.max_lost_atoms``, with the last good state written."""
        try:
            yield
        except HealthError:
            raise
        except Exception as err:  # LAMMPS raises plain Exception
            found = _LOST.search(str(err))
            if not found:
                raise
            lost = int(found.group(1)) - int(found.group(2))
            step = int(self.engine.lmp.extract_global("ntimestep"))
            raise self.failure("max_lost_atoms", lost, step, {"lost_atoms": lost}) from err
