"""Apparent moduli of a confined realization from small probes (dissertation ch. 2 and 5).

From the SUBC-confined state at sigma_c I (a LAMMPS restart), every probe starts afresh from
the same state and adds one small increment:

* KUBC (displacement boundary, upper bound): a strain increment Delta eps is prescribed on
  the boundary grains through a constant velocity gradient L = Delta eps / T over T =
  ramp steps x dt, then the boundary is held (L = 0) until the interior is in equilibrium.
  The stress is measured twice: the contact-based average over the grains (primary) and
  the Love-Weber sum of the boundary reactions; the strain from the ancillary grid's F.
  Least squares over the probes gives the apparent stiffness C^d (6x6 Voigt).
* SUBC (traction boundary, lower bound): a stress increment Delta sigma is added to
  -sigma_c I in a few equal sub-increments over the same ramp, then held until equilibrium;
  the strain is measured from F.  Least squares gives the apparent compliance S^t.

Probe set (``PROBES``): three normal probes, three shear probes and an isotropic one.
Directions: normal probe ii compresses along e_i (strain -eps_p e_i (x) e_i); shear probe
ij has engineering shear strain +eps_p (tensor components eps_ij = eps_ji = eps_p / 2);
the isotropic probe compresses by eps_p along every axis (volumetric strain -3 eps_p).
Compressive normal probes keep the loading direction of the confinement, so no contact
opens that the confinement closed.  SUBC stress increments are sized to give strains of
the same size: E eps_p (normal), G eps_p (shear), 3 K eps_p (isotropic), with E, G, K the
KUBC secant moduli of the same call (or an estimate the caller gives).

Each probe is done in two equal halves, each ending at equilibrium (the probe scene's
``equilibrium.unbalanced_force_tolerance``): the *secant* tensor is fitted from the
confined state to the probe end, the *tangent* tensor from the second half alone (the last
increment of the probe).  Strain increments are the symmetric part of F_b F_a^-1 - I
between two states a, b (small strains); stress increments are differences of Cauchy
stresses (tension positive, Pa).

Isotropic projection: Voigt-type from a stiffness, Reuss-type from a compliance
(:func:`dem.elasticity.isotropic_from_stiffness`, :func:`dem.elasticity.isotropic_from_compliance`;
formulas in that module), both exact for an isotropic tensor.

Resuming (dem.run.Ledger): given a ledger, :func:`run_probes` keeps the settled restart in the
job's work folder and commits the settle and every finished probe; a job killed and run again
takes those from the ledger and runs only the rest.  Every probe starts afresh from the settled
restart, so the resumed rows are the uninterrupted ones bit for bit except the wall-clock
columns (``wall_s``, ``settle_s``, ``probe_<name>_s``: each times the job that ran its piece).
The ledger's key is :func:`probe_fingerprint` of the inputs; a ProbeResult goes to and from a
ledger piece by :func:`probe_result_to_json` and :func:`probe_result_from_json`.

Scene numerics used (defaults in workflow/schemas/scene.schema.yaml): ``probe_strain``
(eps_p, default 1e-4), ``probe_ramp_steps`` (minimum steps of each half's ramp; the ramp is
lengthened when its strain rate would exceed the quasi-static rate
I sqrt(sigma_c / rho) / d_mean of the scene's inertial number I), ``probe_substeps`` (SUBC
sub-increments per half), ``probe_hold_steps`` (minimum steps held after each ramp before the
equilibrium checks start), ``probe_ramp_transits`` and ``probe_hold_transits`` (ramp and hold
of each half in wave transits of the window, :func:`probe_schedule`).

Probe length and the window's size.  A step count fixed whatever the size covers fewer wave
transits of a larger window (the transit time grows with its edge L), so the ramp would load
a large window faster than its interior can follow and the hold would end before the
increment's wave has crossed it.  Each half's ramp and hold are therefore at least a scene
number of transits t_transit = L / c_p (L = V^(1/3), c_p the packing's P-wave speed,
:func:`effective_medium_p_wave_speed`), and at least the scene's step counts, which rule at
the small sizes the step counts were tuned on.  Every row records c_p, t_transit, the ramp and
hold steps and each probe's length in transits (``probe_<name>_transits``).
"""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from dem.boundary import check_boundary
from dem.contact import hertz_effective_modulus, pair_youngs_modulus
from dem.elasticity import (compliance_from_stress_probes, isotropic_from_compliance, isotropic_from_stiffness,
                            stiffness_from_strain_probes)
from dem.engine import RestartMismatch, check_restart_read
from dem.micro_run import MicroRun, isotropic
from dem.run import Ledger, input_fingerprint, types_record
from dem.scene import Numerics, Scene, scene_dict
from dem.state import atomic_path, json_ready

PROBES = ("11", "22", "33", "23", "13", "12", "iso")
VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
BOUNDARIES = ("kubc", "subc")


def strain_direction(name: str) -> np.ndarray:
    """Unit strain increment (3,3) of probe ``name`` (module docstring gives the convention)."""
    if name == "iso":
        return -np.eye(3)
    i, j = _pair(name)
    d = np.zeros((3, 3))
    if i == j:
        d[i, i] = -1.0
    else:
        d[i, j] = d[j, i] = 0.5
    return d


def stress_direction(name: str) -> tuple[np.ndarray, str]:
    """Unit stress increment (3,3) of probe ``name`` and the modulus ('E', 'G', 'K3') sizing it."""
    if name == "iso":
        return -np.eye(3), "K3"
    i, j = _pair(name)
    d = np.zeros((3, 3))
    if i == j:
        d[i, i] = -1.0
        return d, "E"
    d[i, j] = d[j, i] = 1.0
    return d, "G"


def _pair(name: str) -> tuple[int, int]:
    if name not in PROBES:
        raise ValueError(f"probe name must be one of {PROBES}, got '{name}'")
    return VOIGT[PROBES.index(name)]


def strain_increment(F_from, F_to) -> np.ndarray:
    """Small-strain increment (3,3) between two states: sym(F_to F_from^-1) - I."""
    G = np.asarray(F_to, dtype=float) @ np.linalg.inv(np.asarray(F_from, dtype=float))
    return 0.5 * (G + G.T) - np.eye(3)


@dataclass
class ProbeState:
    """Measures at one equilibrium state of a probe.

    contact, love_weber, applied: (3,3) Cauchy stresses (Pa, tension positive): contact-based
    average, Love-Weber sum of the boundary forces, and the applied SUBC stress (zeros
    under KUBC).  F: (3,3) deformation gradient from the ancillary grid (reference: the
    confined state).  volume: m^3; step; unbalanced: unbalanced-force ratio.
    """

    contact: np.ndarray
    love_weber: np.ndarray
    applied: np.ndarray
    F: np.ndarray
    volume: float
    step: int
    unbalanced: float


def _snapshot(run: MicroRun, unbalanced: float) -> ProbeState:
    return ProbeState(run.contact_stress(), run.love_weber_stress(), run.coupling.stress.copy(),
                      run.deformation_gradient(), run.volume(), run.step, float(unbalanced))


@dataclass
class ProbeResult:
    """One probe: its name, boundary, the three states (confined, half, end), the prescribed
    increment (strain for KUBC, stress in Pa for SUBC; (3,3), whole probe), steps, wall time (s).
    A ledger piece (dem.run.Ledger) by :func:`probe_result_to_json`, back by :func:`probe_result_from_json`."""

    name: str
    boundary: str
    states: list
    prescribed: np.ndarray
    steps: int
    wall_s: float
    n_grains: int = 0
    solid_volume: float = 0.0
    health: dict = field(default_factory=dict)   # RunHealth.summary() of the probe's run
    schedule: "ProbeSchedule | None" = None      # ramp and hold of each half (:func:`probe_schedule`)

    @property
    def transits(self) -> float:
        """The probe's length (both halves, equilibrium checks included) in wave transits of the
        window; NaN for a result without a schedule (one assembled by hand)."""
        if self.schedule is None:
            return math.nan
        return self.steps * self.schedule.time_step / self.schedule.transit_time

    def strain(self, a: int, b: int) -> np.ndarray:
        """Measured strain increment from state a to state b (indices into ``states``)."""
        return strain_increment(self.states[a].F, self.states[b].F)

    def stress(self, a: int, b: int, measure: str = "contact") -> np.ndarray:
        """Stress increment (Pa) from state a to b: 'contact', 'love_weber' or 'applied'."""
        return getattr(self.states[b], measure) - getattr(self.states[a], measure)


STATE_ARRAYS = ("contact", "love_weber", "applied", "F")


def probe_result_to_json(result: ProbeResult) -> dict:
    """``result`` as a JSON-ready dict (a ledger piece, :class:`dem.run.Ledger`); every float
    survives the round trip through :func:`probe_result_from_json` exactly (shortest repr;
    NaN, e.g. a periodic cell's Love-Weber stress, as JSON's NaN)."""
    states = [{**{k: np.asarray(getattr(s, k), dtype=float).tolist() for k in STATE_ARRAYS},
               "volume": float(s.volume), "step": int(s.step), "unbalanced": float(s.unbalanced)}
              for s in result.states]
    return {"name": result.name, "boundary": result.boundary, "states": states,
            "prescribed": np.asarray(result.prescribed, dtype=float).tolist(), "steps": int(result.steps),
            "wall_s": float(result.wall_s), "n_grains": int(result.n_grains),
            "solid_volume": float(result.solid_volume), "health": json_ready(result.health),
            "schedule": None if result.schedule is None else asdict(result.schedule)}


def probe_result_from_json(piece: dict) -> ProbeResult:
    """The ProbeResult of a :func:`probe_result_to_json` dict."""
    states = [ProbeState(*(np.array(s[k], dtype=float) for k in STATE_ARRAYS), float(s["volume"]), int(s["step"]),
                         float(s["unbalanced"])) for s in piece["states"]]
    return ProbeResult(piece["name"], piece["boundary"], states, np.array(piece["prescribed"], dtype=float),
                       int(piece["steps"]), float(piece["wall_s"]), int(piece["n_grains"]),
                       float(piece["solid_volume"]), dict(piece["health"]),
                       None if piece["schedule"] is None else ProbeSchedule(**piece["schedule"]))


def probe_fingerprint(source, scenes, sigma_c: float, density: float, probes, types=None, moduli: dict | None = None,
                      settle: bool = True, restart_virial=None, extra=None) -> str:
    """Hash of everything a probe job's pieces depend on: the key of its ledger (dem.run.Ledger).

    source: the confined state, a LAMMPS restart path (its bytes are hashed) or a live run with
    an engine (its grains by id and contact virial); scenes: the probe scene(s), without their
    ``health`` and ``output`` sections (limits that watch a run do not change it); sigma_c: Pa;
    density: kg/m^3; probes: names, in order; types: AtomTypes; moduli: {'E', 'G', 'K'} Pa or
    None; settle: whether the state is settled first; restart_virial: (6,) J the restart was
    written with; extra: any further JSON-ready input (e.g. a periodic cell's radii).
    """
    live = hasattr(source, "engine")
    files = [] if live else [source]
    arrays = [source.engine.state_arrays(), source.engine.contact_virial()] if live else []
    scenes = [scenes] if isinstance(scenes, (dict, Scene)) else list(scenes)
    virial = None if restart_virial is None else np.asarray(restart_virial, dtype=float).tolist()
    return input_fingerprint(scenes, float(sigma_c), float(density), list(probes), types_record(types), moduli,
                             bool(settle), virial, extra, files=files, arrays=arrays)


def check_probe_scene(scene: Scene | dict, boundary: str) -> Numerics:
    """The numerics of a probe scene under ``boundary``; ValueError naming the scene and the
    field for another boundary or a probe strain that is not a small increment."""
    scene = Scene.of(scene)
    check_boundary(scene, (boundary,), f"a {boundary.upper()} probe needs")
    n = scene.numerics
    if not 0 < n.probe_strain < 0.01:
        raise ValueError(f"scene '{scene.name}' field 'numerics.probe_strain' must be in (0, 0.01) "
                         f"(a small increment), got {n.probe_strain}")
    return n


def ramp_steps(run: MicroRun, strain: float, sigma_c: float, density: float) -> int:
    """Steps of one half's ramp by the scene's step count and inertial number: the scene
    minimum, or longer if the strain rate would exceed the quasi-static rate of the scene's
    inertial number (:func:`probe_schedule` adds the window's transit time)."""
    n = run.scene.numerics
    rate_qs = n.inertial_number * math.sqrt(sigma_c / density) / run.d_mean
    return max(int(n.probe_ramp_steps), int(math.ceil(abs(strain) / (rate_qs * run.time_step))))


def effective_medium_p_wave_speed(mean_stress: float, density: float, solid_fraction: float, coordination: float,
                                  contact_modulus: float, poisson: float) -> float:
    """P-wave speed c_p (m/s) of a confined packing of Hertz-Mindlin spheres, affine effective medium.

    mean_stress: p, Pa (compression positive); density: grain density rho_s, kg/m^3;
    solid_fraction: 1 - porosity; coordination: contacts per grain Z; contact_modulus: the
    contacts' Hertz modulus E* (Pa, :func:`contact_modulus_of_packing`); poisson: the grains' nu.

    Walton / Digby (derivation in tests/physics/test_emt_periodic.py): the bulk modulus of
    Z (1 - phi) contacts per grain volume carrying p is K = [(Z (1 - phi) E*)^2 p / (18 pi^2)]^(1/3),
    the affine shear modulus of Mindlin contacts G = 3 (5 - 4 nu) / (5 (2 - nu)) K; the P-wave
    (constrained) modulus is M = K + 4 G / 3 and the packing's density rho_s (1 - phi), so

        c_p = sqrt(M / (rho_s (1 - phi))).

    The affine G is an upper bound (DEM shear moduli sit well below it, FACTS.md: 0.24 against
    0.91 GPa at 5 MPa), so this c_p is an upper bound too, about 1.4 times a probe's own: a
    transit of L / c_p is a lower bound of the real one, and the scene's transit counts are
    counted in it.  It depends on the size only through Z and phi, which barely change with
    n, so the probe length it gives grows with the window's edge as the real transit does.
    """
    if not (mean_stress > 0 and density > 0 and 0 < solid_fraction < 1 and coordination > 0 and contact_modulus > 0):
        raise ValueError("effective_medium_p_wave_speed needs a positive stress, density, coordination and "
                         f"contact modulus and a solid fraction in (0, 1); got p = {mean_stress} Pa, "
                         f"rho = {density}, 1 - phi = {solid_fraction}, Z = {coordination}, E* = {contact_modulus} Pa")
    bulk = ((coordination * solid_fraction * contact_modulus) ** 2 * mean_stress / (18.0 * math.pi ** 2)) ** (1.0 / 3.0)
    shear = 3.0 * (5.0 - 4.0 * poisson) / (5.0 * (2.0 - poisson)) * bulk
    return math.sqrt((bulk + 4.0 * shear / 3.0) / (density * solid_fraction))


def contact_modulus_of_packing(types, type_of_grain) -> float:
    """Hertz modulus E* (Pa) of a packing's contacts: <E*_IJ^(2/3)>^(3/2) over grain pairs drawn at
    random (contacts do not select types), E*_IJ of the engine's pair model over the types.

    types: dem.contact.AtomTypes; type_of_grain: (N,) LAMMPS types (1-based).  E* enters the
    effective-medium moduli as E*^(2/3) (:func:`effective_medium_p_wave_speed`), hence the mean.
    """
    e = np.asarray(types.youngs_modulus, dtype=float)
    fraction = np.bincount(np.asarray(type_of_grain, dtype=int) - 1, minlength=len(e)) / len(type_of_grain)
    pair = np.array([[pair_youngs_modulus(a, b) for b in e] for a in e])
    return float((fraction @ hertz_effective_modulus(pair, types.poisson_ratio) ** (2.0 / 3.0) @ fraction) ** 1.5)


@dataclass(frozen=True)
class ProbeSchedule:
    """Steps of each half of a probe and the transit time they follow (:func:`probe_schedule`).

    ramp, hold: steps of each half's ramp and of the hold after it (the equilibrium checks
    follow); time_step: s; p_wave_speed: m/s; transit_time: s, the window's edge over it."""

    ramp: int
    hold: int
    time_step: float
    p_wave_speed: float
    transit_time: float


def probe_schedule(run, strain: float, sigma_c: float, density: float) -> ProbeSchedule:
    """Ramp and hold of each half of a probe on ``run`` (a MicroRun or a periodic cell at its
    start state, with ``types``): each at least its scene step count (:func:`ramp_steps` for the
    ramp, ``numerics.probe_hold_steps`` for the hold) and at least ``numerics.probe_ramp_transits``
    / ``numerics.probe_hold_transits`` wave transits of the window, t_transit = V^(1/3) / c_p.

    c_p: :func:`effective_medium_p_wave_speed` at p = sigma_c (Pa, the probes' confinement),
    the run's coordination and solid fraction (grain volumes over the window's volume) and the
    grains' contact modulus; density: kg/m^3; strain: each half's strain (for the ramp's rate).
    A window whose grains' volume is not below its own (a few tens of grains) has no transit
    speed: its schedule is the scene's step counts, with c_p and t_transit NaN.
    """
    n = run.scene.numerics
    if run.types is None:
        raise ValueError(f"scene '{run.scene.name}': the probe length follows the window's transit time, "
                         "which needs the grains' moduli: start the run with its AtomTypes (types=...)")
    volume = run.volume()
    fraction = solid_volume(run) / volume
    if not 0.0 < fraction < 1.0:
        # A window of a few tens of grains (a partition's subdomain of ~30): nearly every grain
        # is on the boundary, and the alpha-shape surface through them encloses less than their
        # volume, so the window has no porosity and no effective medium.  Its transit is a few
        # steps; the scene's step counts govern, as they do at every size below ~1e4 grains.
        return ProbeSchedule(ramp_steps(run, strain, sigma_c, density), int(n.probe_hold_steps),
                             float(run.time_step), math.nan, math.nan)
    speed = effective_medium_p_wave_speed(sigma_c, density, fraction,
                                          run.engine.compute_scalar("coordination"),
                                          contact_modulus_of_packing(run.types, run.engine.gather("type", 1, int)),
                                          run.types.poisson_ratio)
    transit = float(np.cbrt(volume)) / speed
    per_transit = transit / run.time_step
    ramp = max(ramp_steps(run, strain, sigma_c, density), int(math.ceil(n.probe_ramp_transits * per_transit)))
    hold = max(int(n.probe_hold_steps), int(math.ceil(n.probe_hold_transits * per_transit)))
    return ProbeSchedule(ramp, hold, float(run.time_step), speed, transit)


def hold_and_equilibrate(run: MicroRun, label: str, tolerance=None, hold: int | None = None) -> dict:
    """After a load increment: hold ``hold`` steps (default ``numerics.probe_hold_steps``), then
    equilibrate to ``tolerance`` (default the scene's); the equilibrium record (:meth:`MicroRun.equilibrate`)."""
    # a minimum hold lets the increment's wave cross the aggregate before the first check
    run.advance(int(run.scene.numerics.probe_hold_steps if hold is None else hold))
    return run.equilibrate(tolerance=tolerance, label=label)


def _finish_half(run: MicroRun, label: str, tolerance, hold: int) -> ProbeState:
    row = hold_and_equilibrate(run, label, tolerance, hold)
    return _snapshot(run, row["unbalanced_force_ratio"])


def _start_state(run: MicroRun) -> ProbeState:
    return _snapshot(run, run.unbalanced_ratio())


def kubc_probe(start, name: str, sigma_c: float, density: float, size: float | None = None,
               tolerance: float | None = None) -> ProbeResult:
    """One KUBC strain probe.

    start: callable returning a fresh MicroRun (boundary 'kubc') at the confined state;
    name: one of PROBES; sigma_c: confinement (Pa, for the ramp rate); density: kg/m^3;
    size: probe strain eps_p (default the scene's numerics.probe_strain); tolerance:
    unbalanced-force tolerance (default the scene's).
    """
    t0 = time.time()
    run = start()
    try:
        n = check_probe_scene(run.scene, "kubc")
        size = n.probe_strain if size is None else float(size)
        half = 0.5 * size * strain_direction(name)
        states = [_start_state(run)]
        steps0 = run.step
        schedule = probe_schedule(run, 0.5 * size, sigma_c, density)
        for k in (1, 2):
            run.set_load(velocity_gradient=half / (schedule.ramp * run.time_step))
            run.advance(schedule.ramp)
            run.set_load(velocity_gradient=np.zeros((3, 3)))
            states.append(_finish_half(run, f"KUBC probe {name} half {k}", tolerance, schedule.hold))
        return ProbeResult(name, "kubc", states, 2.0 * half, run.step - steps0, time.time() - t0,
                           run.engine.natoms, solid_volume(run), run.health.summary(), schedule)
    finally:
        run.close()


def subc_probe(start, name: str, sigma_c: float, density: float, moduli: dict, size: float | None = None,
               tolerance: float | None = None) -> ProbeResult:
    """One SUBC stress probe from -sigma_c I.

    start: callable returning a fresh MicroRun (boundary 'subc') loaded at -sigma_c I;
    moduli: {'E', 'G', 'K'} estimates (Pa) that size the stress increment (module docstring).
    Other arguments as :func:`kubc_probe`.
    """
    for key in ("E", "G", "K"):
        if not (key in moduli and np.isfinite(moduli[key]) and moduli[key] > 0):
            raise ValueError(f"moduli must give positive finite 'E', 'G', 'K' (Pa) to size SUBC probes, got {moduli}")
    t0 = time.time()
    run = start()
    try:
        n = check_probe_scene(run.scene, "subc")
        size = n.probe_strain if size is None else float(size)
        direction, which = stress_direction(name)
        modulus = 3.0 * moduli["K"] if which == "K3" else moduli[which]
        half = 0.5 * size * modulus * direction
        base = run.coupling.stress.copy()
        states = [_start_state(run)]
        steps0 = run.step
        subs = int(n.probe_substeps)
        schedule = probe_schedule(run, 0.5 * size, sigma_c, density)
        for k in (1, 2):
            for j in range(1, subs + 1):
                run.set_load(stress=base + (k - 1 + j / subs) * half)
                run.advance(max(1, schedule.ramp // subs))
            states.append(_finish_half(run, f"SUBC probe {name} half {k}", tolerance, schedule.hold))
        return ProbeResult(name, "subc", states, 2.0 * half, run.step - steps0, time.time() - t0,
                           run.engine.natoms, solid_volume(run), run.health.summary(), schedule)
    finally:
        run.close()


def solid_volume(run) -> float:
    """Sum of the grain volumes (m^3) of a run on an engine (MicroRun, periodic cell)."""
    r = run.engine.gather("radius", 1)
    return float(np.sum(4.0 / 3.0 * np.pi * r ** 3))


# --------------------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------------------

SPANS = {"secant": (0, 2), "tangent": (1, 2)}


def stiffness(results: list[ProbeResult], kind: str = "secant", measure: str = "contact") -> np.ndarray:
    """Apparent stiffness C^d (6x6 Voigt, Pa) from KUBC probe results.

    kind: 'secant' (confined state to probe end) or 'tangent' (second half);
    measure: 'contact' or 'love_weber' stress.
    """
    a, b = _span(kind)
    eps = np.array([r.strain(a, b) for r in results])
    sig = np.array([r.stress(a, b, measure) for r in results])
    return stiffness_from_strain_probes(eps, sig)


def compliance(results: list[ProbeResult], kind: str = "secant") -> np.ndarray:
    """Apparent compliance S^t (6x6 Voigt, 1/Pa, engineering shears) from SUBC probe results."""
    a, b = _span(kind)
    sig = np.array([r.stress(a, b, "applied") for r in results])
    eps = np.array([r.strain(a, b) for r in results])
    return compliance_from_stress_probes(sig, eps)


def _span(kind: str) -> tuple[int, int]:
    if kind not in SPANS:
        raise ValueError(f"modulus kind must be one of {tuple(SPANS)}, got '{kind}'")
    return SPANS[kind]


def bulk_modulus_from_isotropic(result: ProbeResult, kind: str = "secant", measure: str | None = None) -> float:
    """K = Delta p / (-Delta eps_v) of an isotropic probe alone (Pa), p = -tr(sigma)/3.

    measure: stress measure (default 'applied' for SUBC, 'contact' otherwise: KUBC and
    periodic cells, dem.periodic_probe).
    """
    if result.name != "iso":
        raise ValueError(f"bulk_modulus_from_isotropic needs the 'iso' probe, got '{result.name}'")
    a, b = _span(kind)
    measure = measure or ("applied" if result.boundary == "subc" else "contact")
    dp = -np.trace(result.stress(a, b, measure)) / 3.0
    dev = np.trace(result.strain(a, b))
    if dev == 0.0:
        raise ValueError("the isotropic probe produced no volumetric strain")
    return float(dp / -dev)


def probe_rows(boundary: str, results: list[ProbeResult], confined: ProbeState, sigma_c: float, base: dict) -> list[dict]:
    rows = []
    volume = confined.volume
    common = {**base, "boundary": boundary, "sigma_c_Pa": float(sigma_c), "n_grains": results[0].n_grains,
              "volume_m3": volume, "window_size_m": float(np.cbrt(volume)),
              "porosity": 1.0 - results[0].solid_volume / volume,
              "steps": int(sum(r.steps for r in results)), "wall_s": float(sum(r.wall_s for r in results)),
              "max_unbalanced_ratio": float(max(s.unbalanced for r in results for s in r.states[1:]))}
    for r in results:
        common[f"probe_{r.name}_s"] = r.wall_s
        common[f"probe_{r.name}_steps"] = r.steps
    # every probe starts from the same state, so the first one's schedule is that of all
    schedule = results[0].schedule
    if schedule is not None:
        common.update(p_wave_speed_m_s=schedule.p_wave_speed, transit_time_s=schedule.transit_time,
                      probe_ramp_steps=schedule.ramp, probe_hold_steps=schedule.hold)
    common["min_probe_transits"] = float(min(r.transits for r in results))
    for r in results:
        common[f"probe_{r.name}_transits"] = r.transits
    # run health: the worst value of each invariant over the probes (checks are summed)
    for key in sorted({k for r in results for k in r.health}):
        values = np.array([r.health[key] for r in results if key in r.health], float)
        if key == "health_checks":
            common[key] = float(values.sum())
        else:  # nan: not measured by that kind of run (e.g. the inertial number under SUBC)
            common[key] = float(np.nanmax(values)) if np.isfinite(values).any() else math.nan
    for kind in SPANS:
        if boundary == "periodic":  # strain probes of a periodic cell (dem.periodic_probe): no boundary forces
            tensor = stiffness(results, kind)
            iso = isotropic_from_stiffness(tensor)
            extra = {"tensor": "stiffness"}
        elif boundary == "kubc":
            tensor = stiffness(results, kind)
            iso = isotropic_from_stiffness(tensor)
            lw = isotropic_from_stiffness(stiffness(results, kind, "love_weber"))
            extra = {"tensor": "stiffness", "E_love_weber_Pa": lw.E, "G_love_weber_Pa": lw.G,
                     "K_love_weber_Pa": lw.K}
        else:
            tensor = compliance(results, kind)
            iso = isotropic_from_compliance(tensor)
            extra = {"tensor": "compliance"}
        row = {**common, "modulus_kind": kind, "E_Pa": iso.E, "G_Pa": iso.G, "K_Pa": iso.K, "nu": iso.nu, **extra}
        iso_probe = [r for r in results if r.name == "iso"]
        if iso_probe:
            row["K_isotropic_probe_Pa"] = bulk_modulus_from_isotropic(iso_probe[0], kind)
        for i in range(6):
            for j in range(6):
                row[f"T{i + 1}{j + 1}"] = float(tensor[i, j])
        rows.append(row)
    return rows


def restart_start(restart_file, scene: Scene | dict, sigma_c: float, density: float, log_path=None, progress=print,
                  types=None, expected_virial=None, written_by: str = "the rule that wrote it"):
    """Factory of fresh MicroRuns at the confined state of ``restart_file`` under ``scene``'s
    boundary (SUBC loaded at -sigma_c I, KUBC held).  types: the model's AtomTypes (the pair
    model is issued again after the restart is read, see dem.engine.restart_commands).
    expected_virial: the contact virial ((6,) J) the restart was written with; each start then
    checks that it reads back the same contact forces and stops with
    dem.engine.RestartMismatch, naming the file and ``written_by``, when it does not."""
    scene = Scene.of(scene)
    stress = isotropic(sigma_c) if scene.boundary == "subc" else np.zeros((3, 3))

    def start():
        return checked_start(MicroRun(str(restart_file), scene, density, sigma_c, log_path, stress=stress,
                                      progress=progress, types=types), expected_virial, restart_file, written_by)
    return start


def checked_start(model, expected_virial, restart_file, written_by: str):
    """``model`` (a run just read from ``restart_file``, with its ``start_virial``) when its contact
    virial matches ``expected_virial`` ((6,) J; None: not checked); otherwise the model is closed
    and dem.engine.RestartMismatch names the file and ``written_by``."""
    if expected_virial is not None:
        try:
            check_restart_read(model.start_virial, expected_virial, restart_file, written_by)
        except RestartMismatch:
            model.close()
            raise
    return model


def settle_confined(restart_file, scene: dict, sigma_c: float, density: float, out_restart, log_path=None,
                    progress=print, types=None, expected_virial=None,
                    written_by: str = "the rule that wrote it") -> tuple[dict, np.ndarray]:
    """Hold the confined state of ``restart_file`` under SUBC at -sigma_c I until the probe
    scene's equilibrium tolerance holds and write it to ``out_restart``; return the final
    history row and the contact virial ((6,) J) the restart was written with.  The confinement stage stops at a looser tolerance than a probe needs: the
    residual relaxation would otherwise be measured as part of every increment.
    """
    sc = dict(scene_dict(scene), boundary="subc")
    with restart_start(restart_file, sc, sigma_c, density, log_path, progress, types, expected_virial,
                       written_by)() as run:
        row = run.equilibrate(label="settle before probes")
        virial = run.write_restart(out_restart)
    return row, virial


def run_probes(restart_file, scene, sigma_c: float, density: float, log_path=None, progress=print,
               moduli: dict | None = None, probes=PROBES, base: dict | None = None,
               settle: bool = True, types=None, restart_virial=None,
               written_by: str = "the rule that wrote it", ledger: Ledger | None = None) -> tuple[list[dict], dict]:
    """The full probe set from the SUBC-confined state in ``restart_file`` (a LAMMPS restart
    path, or a live MicroRun after :func:`dem.micro_run.subc_confine`, left open).

    scene: one probe scene (boundary 'kubc' or 'subc') or a list of them; KUBC runs first
    and its secant moduli size the SUBC stress increments unless ``moduli``
    ({'E', 'G', 'K'} in Pa) is given.  sigma_c: Pa; density: kg/m^3; log_path: LAMMPS log
    prefix (one file per probe, '<log_path>.<boundary>_<probe>') or None.  probes: names
    (at least six spanning all Voigt components for the tensors).  base: columns copied
    into every row (study, realization, ...).

    Returns (rows, results): one row per boundary x modulus kind (secant, tangent) with E,
    G, K (Pa), nu, the 36 tensor entries T11..T66 (stiffness in Pa for KUBC, compliance in
    1/Pa for SUBC; 'tensor' names which), n_grains, porosity, window size (m), steps, wall
    time (s) and per-probe time/steps; results maps boundary -> list of ProbeResult.
    settle: first hold the confined state to the probe tolerance (:func:`settle_confined`)
    and start every probe from that state; settle_steps and settle_s are in every row.
    types: the model's dem.engine.AtomTypes; every restart read issues the pair model again
    (see dem.engine.restart_commands).  restart_virial: the contact virial ((6,) J) that
    ``restart_file`` was written with (its state's ``contact_virial_J``), written_by: the rule
    that writes it; every start of a restart is checked against the virial it was written with
    and stops loudly on a mismatch (dem.engine.check_restart_read).
    ledger: a dem.run.Ledger keyed by :func:`probe_fingerprint` of these inputs, or None: the
    settled restart (and a live run's confined state) go to its work folder, the settle and
    every probe are committed as they end ('settle', '<boundary> <probe>'), and what it holds
    already is taken from it instead of run again (the caller removes the folder with
    dem.run.clear_workdir once the rows are written).
    """
    scenes = [Scene.of(sc) for sc in ([scene] if isinstance(scene, (dict, Scene)) else scene)]
    by_boundary = {}
    for sc in scenes:
        check_boundary(sc, BOUNDARIES, "probes need")
        if sc.boundary in by_boundary:
            raise ValueError(f"two probe scenes with boundary '{sc.boundary}'")
        by_boundary[sc.boundary] = sc
    for p in probes:
        if p not in PROBES:
            raise ValueError(f"probes: unknown probe '{p}'; allowed: {PROBES}")
    base = dict(base or {})
    with tempfile.TemporaryDirectory(prefix="probes_") as tmp:
        # without a ledger the job's files are temporary; with one they outlive a kill
        place = ledger.file if ledger is not None else (lambda name: Path(tmp) / name)
        if isinstance(restart_file, MicroRun):
            # a live confined run (e.g. from subc_confine): its state becomes the probes' start
            live = str(place("confined.restart"))
            with atomic_path(live) as part:
                restart_virial = restart_file.write_restart(part)
            restart_file, written_by = live, "the live confined run"
        if settle:
            settled = place("settled.restart")
            done = ledger.get("settle") if ledger is not None and settled.is_file() else None
            if done is None:
                t0 = time.time()
                with atomic_path(settled) as part:
                    row, restart_virial = settle_confined(restart_file, scenes[0], sigma_c, density, part,
                                                          f"{log_path}.settle" if log_path else None, progress,
                                                          types=types, expected_virial=restart_virial,
                                                          written_by=written_by)
                done = {"virial": restart_virial, "settle_steps": int(row["step"]), "settle_s": time.time() - t0}
                if ledger is not None:
                    ledger.put("settle", done)
            else:
                progress(f"[probes] settled state from the ledger: {settled}")
            written_by = "the probe settle (dem.probes.settle_confined)"
            restart_virial = np.asarray(done["virial"], dtype=float)
            base.update(settle_steps=int(done["settle_steps"]), settle_s=float(done["settle_s"]))
            restart_file = str(settled)
        return _run_all(restart_file, by_boundary, sigma_c, density, log_path, progress, moduli, probes, base, types,
                        restart_virial, written_by, ledger)


def _run_all(restart_file, by_boundary, sigma_c, density, log_path, progress, moduli, probes, base, types=None,
             restart_virial=None, written_by="the rule that wrote it", ledger: Ledger | None = None):
    rows, results = [], {}
    for boundary in BOUNDARIES:
        if boundary not in by_boundary:
            continue
        sc = by_boundary[boundary]
        out = []
        for p in probes:
            piece = f"{boundary} {p}"
            if ledger is not None and piece in ledger:
                r = probe_result_from_json(ledger.get(piece))
                progress(f"[{boundary} probe {p}] from the ledger")
                out.append(r)
                continue
            log = f"{log_path}.{boundary}_{p}" if log_path else None
            start = restart_start(restart_file, sc, sigma_c, density, log, progress, types, restart_virial, written_by)
            if boundary == "kubc":
                r = kubc_probe(start, p, sigma_c, density)
            else:
                if moduli is None:
                    if "kubc" not in results:
                        raise ValueError("SUBC probes need modulus estimates: run KUBC in the same call "
                                         "or pass moduli={'E': ..., 'G': ..., 'K': ...} (Pa)")
                    # on a resumed job the KUBC results came from the ledger, bit for bit
                    iso = isotropic_from_stiffness(stiffness(results["kubc"], "secant"))
                    moduli = {"E": iso.E, "G": iso.G, "K": iso.K}
                r = subc_probe(start, p, sigma_c, density, moduli)
            if ledger is not None:
                ledger.put(piece, probe_result_to_json(r))
            progress(f"[{boundary} probe {p}] {r.steps} steps, {r.wall_s:.1f} s")
            out.append(r)
        results[boundary] = out
        rows += probe_rows(boundary, out, out[0].states[0], sigma_c, base)
    return rows, results
