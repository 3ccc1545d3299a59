"""Grain crushing in a running LAMMPS model: the ``crushing`` effect (dissertation ch. 3,
"Brazilian Criterion of Grain Fracture"; ch. 5, "Comminution due to Grain Fragmentation").

Used only when a scene lists ``crushing`` (the engine emits no command for it; this module adds
its own two local computes).  Every ``crushing.check_interval`` steps:

1. contacts: ``compute pair/local fx fy fz p1 p2 p3 p10 p11 p12`` with ``compute property/local
   patom1 patom2`` (both ``cutoff radius``).  On granular pairs fx–fz is the normal and p1–p3 the
   tangential force on atom patom1, and p10–p12 is x_1 - x_2 (checked on a two-grain case in
   tests/physics/test_crushing_runs.py); the force on grain i is their sum and the branch
   x_j - x_i that :func:`dem.crushing.grain_stress` wants is -p10..p12.
2. cheap bound first: :func:`dem.crushing.find_broken` decomposes only grains whose bound
   2 (1/V) sum |f| R reaches their strength; no grain near its strength, no eigenproblem.
3. criterion: Love stress over the solid sphere, sigma_t = (sigma1 - 3 sigma3)/2 (eq. 3.34)
   against the grain strength.  Strength rule (scene ``crushing.strength_rule``):
   ``tensile`` (default) compares sigma_t with ``characteristic_to_tensile(sigma_q)`` =
   (3/pi) sigma_q, the sigma_t that the single-grain test force F = sigma_q D^2 produces, so a
   grain in diametral compression breaks at the force the Weibull statistics were measured
   with; ``characteristic`` compares sigma_t with sigma_q itself, as eq. 3.34 is written.
   sigma_q = weibull_strength(D, P_q) (eq. 3.33) with the realization's ``survival_draw`` P_q
   per grain (passed keyed by atom id: the restart does not carry it).  A grain smaller than
   d_min (1 + sqrt(3/2)) has no fragment of diameter >= d_min: it is at the comminution limit,
   treated by the scene's ``crushing.limit_rule`` (below, "Grains at the comminution limit").
4. replacement of every broken grain: its Apollonian packing down to fragment diameter d_min
   (:func:`dem.apollonian.apollonian_packing`, radius >= d_min / 2), rotated so that the fracture
   axis lies along the grain's major principal stress (random azimuth), created with new atom
   ids (one past the largest id ever used: ids are never reused), then the parent is deleted
   with ``delete_atoms ... compress no`` (its contact history goes with it; the fragments start
   without history).  Fragments are disjoint and inside the parent, so their overlaps with the
   neighbours are at most the parent's.  Velocity: the parent's rigid motion v + omega x r;
   spin: the parent's omega.  Type (E, friction): the parent's.
5. mass books (:func:`dem.apollonian.comminution_limit`, scene ``crushing.density_rule``):
   ``scale_density`` (default) gives the kept fragments density rho_parent / phi (phi the solid
   fraction of the kept fragments), so the parent's mass stays in the simulation;
   ``keep_density`` keeps rho_parent and books the rest as ``unresolved_mass_kg`` (fines and
   interstices, off the DEM).  Either way the books close: simulated book mass +
   unresolved mass = initial mass.  "Book" mass is the physical mass; the simulated (inertial)
   mass adds mass scaling.

   Internal porosity (scene ``crushing.internal_porosity`` phi_int, default 0; the
   double-porosity variants of dissertation Figs 5.37-5.38, "whether fragmentation of the
   sand grains results in any additional air voids being created"): phi_int is the
   intra-granular pore fraction of an initial grain's volume, which fracture releases into
   the pore space between grains.  A grain of radius R and apparent density rho_p (its book
   mass over its sphere volume; rho_s of the material card for an initial grain) holds the
   solid volume (1 - phi_int) 4/3 pi R^3; on fracture that solid is a sphere of radius
   R_s = R (1 - phi_int)^(1/3) about the grain's centre, packed as above (d_min applies to
   that packing), with the solid density rho_p / (1 - phi_int) for the density rule, so the
   parent's mass is conserved exactly (scale_density: fragments rho_p / ((1 - phi_int) phi);
   keep_density: rho_p / (1 - phi_int), the rest unresolved).  The fragments are pore-free
   (their own internal porosity is 0): the pores of an initial grain are released once, and a
   fragment that breaks again releases nothing more.  The released pore volume
   phi_int 4/3 pi R^3 per fracture is what makes the variants compress more: their
   fragments fill less of the space their parent held.  ``solid_volume_m3`` (sphere
   volumes times 1 - the grain's internal porosity) gives the total porosity (inter- plus
   intra-granular) of the cell.
6. mass scaling and time step: after every replacement the mass-scaling rule of the
   confinement (``dem.engine.mass_scaling``) is re-applied to the current grain set: grains
   below the ``numerics.mass_scaling_quantile`` radius R_q of the current radii get inertial
   density rho_book (R_q / R)^2.  The time step is the pair model's
   (:meth:`dem.contact.ContactModel.time_step` with ``numerics.dt_safety``; Hertz–Mindlin: the
   Rayleigh step of the grain with the smallest R sqrt(rho_inertial), stiffest type modulus).  As fragments appear R_q and the time step
   fall.  With quantile 0 the inertial mass is the book mass.
7. fragment strengths: a new survival draw per fragment, from a generator seeded by
   (seed, CRUSH_STREAM, parent id), so a run is reproducible whatever the order of events.

Grains at the comminution limit (scene ``crushing.limit_rule``).  ``dust`` (default): such a
grain keeps the Weibull strength of its own diameter (eq. 3.33 with its own draw, the same
size effect as every other grain) and, when the criterion is met, breaks into fragments that
are all below d_min: the whole grain becomes unresolved fines.  It is deleted, and its book
mass is added to ``unresolved_mass_kg`` and to ``dust_mass_kg`` (the part of the unresolved
mass that left the DEM as whole grains at the limit); the books close as before (book mass +
unresolved mass = initial mass, to round-off), the energy audit books the stored and kinetic
energy that leaves with it as crushing dissipation (as for any replacement), and the grain
counts as crushed in the crushed-mass fraction.  ``unbreakable``: such a grain never breaks
(strength +inf), the earlier rule, kept for comparison (benchmarks/crush_up.py --limit-rules).

Why.  Strength rising as size falls is the physics (Weibull size effect, McDowell & Bolton 1998;
McDowell & Amon 2000; used in DEM by McDowell & de Bono 2013): the small grains carry stresses
that break the large ones, and the strength of a grain below the limit follows from the same law
(an extrapolation below the sizes of the single-grain tests, as it is for the small fragments
above d_min).  A comminution limit is a numerical resolution, not a size below which grains stop
breaking (Ciantia et al. 2015 introduce one for cost; fragments below it are not simulated).
Making the grains at the limit unbreakable instead gives them an infinite strength, and what
bounds their load is then only the Hertz contact: the force at an overlap delta = x R of a
small grain on a large one is (4/3) E* R^2 x^(3/2), which falls as R^2, while the force the
neighbours can pass on does not; with two or three contacts along a force chain the small
grain is pressed deeper and deeper (0.3-0.36 R at 100 MPa in the demo-size crush-ups, 0.8 R in
an earlier demo run), outside the validity of any elastic contact law (the Hertz pressure there
is above the hardness of quartz).  With its own strength the same grain fails first: under two
diametral loads eq. 3.34 with the tensile rule is met at x^(3/2) (1 - x/2) = 3 sigma_q / E*,
x = 0.24 for a 0.05 mm grain of median draw (sigma_q 1.6 GPa, E* 49 GPa; the squeeze test in
tests/physics/test_crushing_runs.py sees 0.24).  Booking what falls below the resolved sizes
as fines off the DEM is what the ``keep_density`` rule already does for the fines of a resolved
replacement; the dust rule does it for the whole grain, so mass stays exact without giving a
grain's mass to others.  The dust is not in the DEM: its solid volume leaves the cell's solid
(``solid_volume_m3``), so the cell compacts as if the fines filled pores; the volumetric strain
is that of the cell, and ``dust_mass_kg`` says how much of the mass-passing curve sits below
d_min.  Grains far below d_min (a few microns) can still, in principle, be confined by many
contacts where sigma_t stays low; the run-health overlap limit stops such a run.

Measured, dust against unbreakable, same realization and seed, crush-up to 100 MPa (2-core
machine shared with other runs): the demo's n250 r0 (20/50/100 MPa, unloading at 20 and 50)
largest overlap of all checks 0.30 against 0.36 R (0.17 against 0.34 at the end), crushed mass
0.42 against 0.45, dust 3.7 % of the mass (120 grains), volumetric strain 0.42 against 0.40;
``benchmarks/crush_up.py --limit-rules dust unbreakable --n 250 --seed 53`` overlap 0.32
against 0.35, crushed mass 0.45 against 0.46, dust 7.9 % (228 grains), volumetric strain 0.50
against 0.41, d10/d50/d90 0.105/0.364/0.795 against 0.129/0.361/0.709 mm (dust at d_min), W1
3.8 % of the initial mass median.  The dust's removed solid is part of the volumetric strain
that a HEP calibration on these curves sees.

Tracked: grain count, crushed mass fraction (initial grains no longer present, by book mass),
unresolved mass (of which dust from grains at the limit), PSD snapshots (diameters and book
masses) on request.

Under MPI every rank reads all grains and all contacts (dem.engine.Engine.all_atoms,
``all_rows``), so every rank finds the same broken grains and plans the same fragments with
the same ids; each fragment is created on the rank that owns its position, which alone sets
its radius, mass, velocity and spin.  The books (masses, the mass-scaling quantile and time
step) are taken over all grains.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from dem.apollonian import apollonian_packing, comminution_limit, first_generation_radius, rotate_packing
from dem.crushing import characteristic_to_tensile, find_broken, weibull_strength
from dem.contact import AtomTypes, ContactModel, HertzMindlin
from dem.scene import Crushing, Numerics, Scene

CRUSH_STREAM = 5  # random stream of the fragment draws (see dem.cloud.rng_for's convention)
STRENGTH_RULES = ("tensile", "characteristic")
DENSITY_RULES = ("scale_density", "keep_density")
LIMIT_RULES = ("dust", "unbreakable")
UNBREAKABLE = np.inf

def crushing_settings(scene: Scene | dict) -> Crushing:
    """The scene's ``crushing`` block (:class:`dem.scene.Crushing`, the schema's defaults filled,
    ``internal_porosity`` a float); raises ValueError naming the field on a bad entry (a scene
    built in code: a scene file is refused by the schema first)."""
    scene = Scene.of(scene)
    out = scene.crushing or Crushing.of({})
    name = scene.name
    if out.d_min is None or not (float(out.d_min) > 0 and math.isfinite(float(out.d_min))):
        raise ValueError(f"scene '{name}' field 'crushing.d_min': the comminution limit must be a positive "
                         f"diameter in m, got {out.d_min!r}")
    if int(out.check_interval) < 1:
        raise ValueError(f"scene '{name}' field 'crushing.check_interval' must be >= 1 step")
    if out.strength_rule not in STRENGTH_RULES:
        raise ValueError(f"scene '{name}' field 'crushing.strength_rule': allowed {list(STRENGTH_RULES)}, "
                         f"got {out.strength_rule!r}")
    if out.density_rule not in DENSITY_RULES:
        raise ValueError(f"scene '{name}' field 'crushing.density_rule': allowed {list(DENSITY_RULES)}, "
                         f"got {out.density_rule!r}")
    if out.limit_rule not in LIMIT_RULES:
        raise ValueError(f"scene '{name}' field 'crushing.limit_rule': allowed {list(LIMIT_RULES)}, "
                         f"got {out.limit_rule!r}")
    phi = out.internal_porosity
    if isinstance(phi, bool) or not isinstance(phi, (int, float)) or not 0.0 <= float(phi) < 1.0:
        raise ValueError(f"scene '{name}' field 'crushing.internal_porosity': the intra-granular pore fraction "
                         f"must lie in [0, 1), got {phi!r}")
    return dataclasses.replace(out, internal_porosity=float(phi))


def crushed_mass_fraction(initial_ids, initial_diameters, current_ids, *,
                          initial_masses=None) -> float:
    """Fraction of the initial mass in grains that have broken.

    A grain counts as crushed when its id is no longer present in the current set (a broken
    grain is deleted and its fragments get new ids, never reused). Parameters:
    initial_ids (n,) ints; initial_diameters (n,) m (masses proportional to d^3 unless
    initial_masses, kg, are given); current_ids (k,) ints. Returns a number in [0, 1].
    """
    d0 = np.asarray(initial_diameters, dtype=float)
    if d0.ndim != 1 or d0.size == 0:
        raise ValueError("initial_diameters must be a non-empty 1-D array")
    if not np.all(np.isfinite(d0)) or np.any(d0 <= 0):
        raise ValueError("initial_diameters must be positive and finite")
    ids0 = np.asarray(initial_ids)
    if ids0.shape != d0.shape or not np.issubdtype(ids0.dtype, np.integer):
        raise ValueError("initial_ids must be an integer array of the shape of initial_diameters")
    if np.unique(ids0).size != ids0.size:
        raise ValueError("initial_ids must be unique")
    ids1 = np.asarray(current_ids)
    if ids1.ndim != 1 or (ids1.size and not np.issubdtype(ids1.dtype, np.integer)):
        raise ValueError("current_ids must be a 1-D integer array")
    if initial_masses is None:
        w = d0 ** 3
    else:
        w = np.asarray(initial_masses, dtype=float)
        if w.shape != d0.shape:
            raise ValueError(f"initial_masses must have the shape of the diameters {d0.shape}, got {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
            raise ValueError("initial_masses must be finite, >= 0 and not all zero")
    crushed = ~np.isin(ids0, ids1)
    return float(np.sum(w[crushed]) / np.sum(w))


def crush_contacts(engine):
    """Current contacts of every rank, from the ``crush_pairs`` and ``crush_ids`` local computes
    (:meth:`Fragmentation.attach`): (ids (nc,2) int, force on the first grain (nc,3) N, branch
    x_2 - x_1 (nc,3) m).  Collective under MPI: every rank calls it."""
    lmp = engine.lmp
    pairs = lmp.numpy.extract_compute("crush_pairs", 2, 2)
    tags = lmp.numpy.extract_compute("crush_ids", 2, 2)
    if pairs is None or tags is None or len(np.atleast_2d(pairs)) == 0:
        rows = np.zeros((0, 11))
    else:
        # ids (exact as floats) and the pair data in one array: one gather across ranks
        rows = np.column_stack([np.atleast_2d(np.array(tags, dtype=float)), np.atleast_2d(np.array(pairs, dtype=float))])
    rows = engine.all_rows(rows)
    if rows.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3))
    tags = rows[:, 0:2].astype(np.int64)
    force = rows[:, 2:5] + rows[:, 5:8]
    branch = -rows[:, 8:11]
    return tags, force, branch


def local_atoms(engine, name):
    """The local atoms' per-atom array ``name`` of ``engine`` (a LAMMPS view, first nlocal rows)."""
    nlocal = engine.lmp.extract_global("nlocal")
    return engine.lmp.numpy.extract_atom(name)[:nlocal]


class CrushingBooks:
    """The books of a crushing run, one entry per atom id (ids are never reused): strength
    ``strength`` (Pa, compared with sigma_t; nan for deleted ids, +inf for unbreakable grains),
    physical mass ``book_mass`` (kg), intra-granular pore fraction ``internal_porosity``, and
    ``at_limit`` (no fragment of diameter >= d_min), each (max_id + 1,); the initial grains
    (``initial_ids`` (N,), ``initial_diameters`` (N,) m, ``initial_mass`` kg); the unresolved
    and dust masses (kg), the broken, dust and fragment counts and the replacement ``events``.
    Their rules (strength from the Weibull statistics, the comminution limit) are the scene's
    ``crushing`` settings (module docstring, steps 3 and 5).  What the books say of the model
    (masses, solid volume, crushed fraction, PSD) is read on :attr:`engine`, the model they
    describe (:class:`Fragmentation` holds it).
    """

    # What a checkpoint of a crushing run keeps besides the LAMMPS restart: the per-id books
    # (strengths from the survival draws, book masses, internal porosities, limit flags), the
    # next atom id, the mass, dust and fragment books, the event list, and the subclass's own
    # STEP_BOOKS.  The fragment draws need no generator state: each parent's come from a
    # generator seeded by (seed, CRUSH_STREAM, parent id), and the seed is part of the path's
    # fingerprint.
    ARRAY_BOOKS = ("strength", "book_mass", "internal_porosity", "at_limit", "initial_ids", "initial_diameters")
    SCALAR_BOOKS = ("max_id", "initial_mass", "unresolved_mass", "dust_mass", "n_dust", "n_broken", "n_fragments")
    STEP_BOOKS = ()

    def __init__(self, material, settings: Crushing, ids: np.ndarray, radius: np.ndarray, draw: np.ndarray):
        """Books of the grains ``ids`` (N,) of radius (N,) m and survival draw (N,) in (0, 1],
        all of the material card's density and the settings' internal porosity."""
        self._take_rules(material, settings)
        self.max_id = int(ids.max())
        size = self.max_id + 1
        self.strength = np.full(size, np.nan)       # Pa, in the units compared with sigma_t
        self.book_mass = np.zeros(size)              # kg, physical mass per id
        self.internal_porosity = np.zeros(size)      # intra-granular pore fraction per id
        self.internal_porosity[ids] = settings.internal_porosity
        self.at_limit = np.zeros(size, dtype=bool)    # no fragment of diameter >= d_min, per id
        self.at_limit[ids] = self._at_limit(2.0 * radius, self.internal_porosity[ids])
        self.strength[ids] = self._strength(2.0 * radius, draw, self.internal_porosity[ids])
        self.book_mass[ids] = material.density * 4.0 / 3.0 * math.pi * radius ** 3
        self.initial_ids, self.initial_diameters = ids.copy(), 2.0 * radius
        self.initial_mass = float(self.book_mass[ids].sum())
        self.unresolved_mass = 0.0
        self.dust_mass = 0.0    # kg, the part of unresolved_mass from grains at the limit
        self.n_dust = 0         # grains at the limit that broke into dust
        self.n_broken = 0
        self.n_fragments = 0
        self.events: list[dict] = []

    def _take_rules(self, material, settings: Crushing) -> None:
        self.material, self.settings = material, settings
        self.d_min = float(settings.d_min)
        cs = material.crush_strength
        self._weibull = (cs.sigma0, cs.reference_diameter, cs.weibull_modulus)

    def checkpoint_state(self) -> dict:
        """The Python-side state of the crushing (JSON-ready once dem.run.json_ready has passed
        over it; strengths hold nan for deleted ids and may hold inf): see :meth:`restore_books`."""
        out = {name: getattr(self, name) for name in self.ARRAY_BOOKS + self.SCALAR_BOOKS + self.STEP_BOOKS}
        out["events"] = list(self.events)
        return out

    def restore_books(self, material, settings: Crushing, saved: dict) -> None:
        """Take up the books of :meth:`checkpoint_state` as written (arrays from lists)."""
        self._take_rules(material, settings)
        dtypes = {"at_limit": bool, "initial_ids": np.int64}
        for name in self.ARRAY_BOOKS:
            setattr(self, name, np.array(saved[name], dtype=dtypes.get(name, float)))
        for name in self.SCALAR_BOOKS + self.STEP_BOOKS:
            setattr(self, name, saved[name])
        self.events = list(saved["events"])
        self._books = None

    def book_fragments(self, ids: np.ndarray, radius: np.ndarray, mass: np.ndarray, draw: np.ndarray) -> None:
        """Open the books of new fragments: ids (n,), radius (n,) m, book mass (n,) kg, survival
        draw (n,); pore-free solid, strength and limit flag from their own diameters."""
        self._grow(self.max_id)
        self.book_mass[ids] = mass
        self.internal_porosity[ids] = 0.0  # fragments are pore-free solid
        self.at_limit[ids] = self._at_limit(2.0 * radius)
        self.strength[ids] = self._strength(2.0 * radius, draw)

    # -- atom arrays ----------------------------------------------------------------------
    # Under MPI every rank reads every grain (_all, dem.engine.Engine.all_atoms) and every
    # contact (Engine.all_rows), so all ranks find the same broken grains and plan the same
    # fragments; create_atoms puts each fragment on the rank that owns its position, which
    # alone writes its radius, mass and velocities (_local: this rank's atoms).
    def _local(self, name):
        return local_atoms(self.engine, name)

    def _all(self, name):
        return self.engine.all_atoms(name)

    def _grow(self, max_id: int):
        if max_id + 1 > self.strength.size:
            extra = max_id + 1 - self.strength.size
            self.strength = np.concatenate([self.strength, np.full(extra, np.nan)])
            self.book_mass = np.concatenate([self.book_mass, np.zeros(extra)])
            self.internal_porosity = np.concatenate([self.internal_porosity, np.zeros(extra)])
            self.at_limit = np.concatenate([self.at_limit, np.zeros(extra, dtype=bool)])

    def _at_limit(self, diameter, internal_porosity=0.0) -> np.ndarray:
        """True where a grain of ``diameter`` (m, any shape) has no fragment of diameter >=
        d_min: the limit is judged on the packing of its solid sphere, diameter
        D (1 - internal porosity)^(1/3), whose largest fragment is D_s x (first-generation
        radius of a unit sphere)."""
        solid_diameter = np.asarray(diameter, dtype=float) * np.cbrt(1.0 - np.asarray(internal_porosity, dtype=float))
        return solid_diameter * first_generation_radius(1.0) < self.d_min

    def _strength(self, diameter, draw, internal_porosity=0.0) -> np.ndarray:
        """Strength compared with sigma_t (Pa): the Weibull strength of the grain's diameter;
        for grains at the comminution limit that strength under ``limit_rule`` 'dust', +inf
        under 'unbreakable'."""
        diameter = np.asarray(diameter, dtype=float)
        sigma_q = weibull_strength(diameter, draw, *self._weibull)
        out = characteristic_to_tensile(sigma_q) if self.settings.strength_rule == "tensile" else sigma_q
        if self.settings.limit_rule == "dust":
            return out
        return np.where(self._at_limit(diameter, internal_porosity), UNBREAKABLE, out)

    # -- books ----------------------------------------------------------------------------
    def book_total(self) -> float:
        """Physical mass of the grains in the model (kg)."""
        return float(self.book_mass[self._all("id").astype(np.int64)].sum())

    def solid_volume(self) -> float:
        """Solid volume of the grains in the model (m^3): sphere volumes times one minus each
        grain's internal porosity (the initial grains' phi_int until they break, 0 for fragments)."""
        ids = self._all("id").astype(np.int64)
        radius = np.array(self._all("radius"), dtype=float)
        return float(np.sum(4.0 / 3.0 * math.pi * radius ** 3 * (1.0 - self.internal_porosity[ids])))

    def crushed_mass_fraction(self) -> float:
        """Fraction of the initial mass in initial grains that have broken (book masses)."""
        return crushed_mass_fraction(self.initial_ids, self.initial_diameters, self._all("id").astype(np.int64),
                                     initial_masses=self.book_mass_initial())

    def book_mass_initial(self) -> np.ndarray:
        return self.material.density * math.pi / 6.0 * self.initial_diameters ** 3

    def books(self) -> dict:
        """Crushing columns of a history row.

        They change only when grains are replaced or masses rescaled (both reset the cache), so
        a history row between replacements reads them from the cache: the crushed-mass fraction
        is a set difference over all ids, the largest cost of a crushing run in which nothing
        breaks (benchmarks/crush_up.py --overhead)."""
        if self._books is None:
            self._books = {"crushed_mass_fraction": self.crushed_mass_fraction(), "n_broken": self.n_broken,
                           "simulated_mass_kg": float(np.sum(self._all("rmass"))),
                           "n_fragments": self.n_fragments, "book_mass_kg": self.book_total(),
                           "unresolved_mass_kg": self.unresolved_mass, "dust_mass_kg": self.dust_mass,
                           "n_dust": self.n_dust, "solid_volume_m3": self.solid_volume(),
                           "mass_closure": (self.book_total() + self.unresolved_mass - self.initial_mass)
                           / self.initial_mass}
        return dict(self._books)

    def psd_snapshot(self, stage: str, p_target: float, p: float) -> dict:
        """Diameters (m) and book masses (kg) of the current grains, (n,) each, with labels."""
        ids = self._all("id").astype(np.int64)
        return {"stage": stage, "target_pressure_Pa": float(p_target), "mean_stress_Pa": float(p),
                "id": ids.copy(), "diameter": 2.0 * np.array(self._all("radius"), dtype=float),
                "mass": self.book_mass[ids].copy(), "unresolved_mass_kg": self.unresolved_mass,
                "dust_mass_kg": self.dust_mass,
                "crushed_mass_fraction": self.crushed_mass_fraction()}


class Fragmentation(CrushingBooks):
    """Breakage checks and grain replacement on a running periodic model, over its
    :class:`CrushingBooks`; the fragments of a replacement are a :class:`FragmentBatch`.

    engine: dem.engine.Engine holding the model (any number of MPI ranks); material: dem.material.Material;
    settings: :func:`crushing_settings`; state: arrays of the model's grains ordered by id with
    ``id`` (N,), ``radius`` (N,) m, ``survival_draw`` (N,) in (0, 1], ``type_youngs_modulus``;
    numerics: the scene's numerics (dt_safety, mass_scaling_quantile).
    """

    STEP_BOOKS = ("last_check", "n_checked_total", "time_step")  # the check phase and the time step (s)

    def __init__(self, engine, material, settings: Crushing, state: dict, numerics: Numerics, *, seed: int = 0,
                 progress=None, contact: ContactModel | None = None):
        self.engine = engine
        self.numerics, self.seed = Numerics.of(numerics), int(seed)
        self.progress = progress or (lambda msg: None)
        self.check_interval = int(settings.check_interval)
        if "survival_draw" not in state:
            raise ValueError("crushing needs the per-grain 'survival_draw' of the realization (state HDF5)")
        ids = np.asarray(state["id"], dtype=np.int64)
        radius = np.asarray(state["radius"], dtype=float)
        draw = np.asarray(state["survival_draw"], dtype=float)
        if ids.shape != radius.shape or ids.shape != draw.shape:
            raise ValueError("state arrays 'id', 'radius', 'survival_draw' must have equal length")
        live = self._all("id").astype(np.int64)
        if set(live.tolist()) != set(ids.tolist()):
            raise ValueError("state 'id' must list exactly the grains of the running model")
        # the pair model's time step (default Hertz-Mindlin over the state's types)
        self.contact = contact if contact is not None else HertzMindlin(
            AtomTypes.from_state(state, material.poisson_ratio, material.restitution))
        super().__init__(material, settings, ids, radius, draw)
        self.last_check, self.n_checked_total = -1, 0  # no check yet
        self.attach(engine)
        # the path scene's mass-scaling rule, on the book masses (the restart may come from a
        # confinement with another quantile); sets the time step
        self.apply_mass_scaling()

    @classmethod
    def from_checkpoint(cls, engine, material, settings: Crushing, numerics: Numerics, saved: dict, *, seed: int = 0,
                        progress=None, contact: ContactModel | None = None) -> "Fragmentation":
        """The crushing of a model continued from a checkpoint: ``saved`` is
        :meth:`checkpoint_state` as written; ``engine`` holds the model read from the
        checkpoint's restart (which carries the inertial masses and the time step, so nothing
        is rewritten); call :meth:`attach` before the next run.  The other arguments as
        :class:`Fragmentation`."""
        self = cls.__new__(cls)
        self.numerics, self.seed = Numerics.of(numerics), int(seed)
        self.progress = progress or (lambda msg: None)
        self.check_interval = int(settings.check_interval)
        self.contact = contact
        self.restore_books(material, settings, saved)
        self.engine = engine  # its computes are defined by attach(), once the caller's are
        if set(self._all("id").astype(np.int64).tolist()) != set(np.flatnonzero(self.book_mass > 0).tolist()):
            raise ValueError("crushing checkpoint: its books do not list the grains of the model read from "
                             "its restart")
        return self

    def attach(self, engine) -> None:
        """Work on ``engine`` (a new one after a checkpoint): define the two local computes."""
        self.engine = engine
        self._books = None
        self.engine.run_commands([
            "compute crush_pairs all pair/local fx fy fz p1 p2 p3 p10 p11 p12 cutoff radius",
            "compute crush_ids all property/local patom1 patom2 cutoff radius",
        ])

    def contacts(self):
        """Current contacts of every rank (:func:`crush_contacts`)."""
        return crush_contacts(self.engine)

    def broken_grains(self):
        """(ids of broken grains (nb,), major principal directions (nb,3), grains checked in full)."""
        ids_local = self._all("id").astype(np.int64)
        radius = np.array(self._all("radius"), dtype=float)
        tags, force, branch = self.contacts()
        if tags.shape[0] == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), 0
        index = np.full(self.strength.size, -1, dtype=np.int64)
        index[ids_local] = np.arange(ids_local.size)
        i, j = index[tags[:, 0]], index[tags[:, 1]]
        if np.any(i < 0) or np.any(j < 0):
            raise RuntimeError("a contact names a grain that is not in the model")
        strength = self.strength[ids_local]
        finite = np.where(np.isfinite(strength), strength, np.finfo(float).max)
        broken, direction, n_checked = find_broken(i, j, force, branch, radius, finite)
        return ids_local[broken], direction, n_checked

    # -- replacement ----------------------------------------------------------------------
    def due(self, step: int) -> bool:
        return self.last_check < 0 or step - self.last_check >= self.check_interval

    def check_and_replace(self, step: int) -> int:
        """Check all grains now; replace the broken ones. Returns how many grains broke."""
        # the contact list is that of the last force evaluation (end of the last run)
        self.last_check = step
        broken, direction, n_checked = self.broken_grains()
        self.n_checked_total += n_checked
        if broken.size == 0:
            return 0
        self.replace(broken, direction, step)
        return int(broken.size)

    def replace(self, parent_ids, directions, step: int = -1) -> None:
        """Replace grains ``parent_ids`` (nb,) by their fragments, fracture axes along ``directions`` (nb,3)."""
        box = self.engine.box()
        lo, length = box[:, 0], box[:, 1] - box[:, 0]
        ids_local = self._all("id").astype(np.int64)
        where = {int(t): k for k, t in enumerate(ids_local)}
        radius = self._all("radius")
        batch = FragmentBatch(self._all("x"), self._all("v"), self._all("omega"), self._all("type"),
                              lo, length, self.seed, self.d_min, self.settings.density_rule)
        mass_before = self.book_total()
        for parent, axis in zip(np.asarray(parent_ids, dtype=np.int64), np.asarray(directions, dtype=float)):
            k = where[int(parent)]
            r_parent = float(radius[k])
            m_parent = float(self.book_mass[parent])
            # the parent's solid: a sphere of its solid volume, at the solid density (see the
            # module docstring, internal porosity); phi_int = 0 gives the grain itself
            phi_int = float(self.internal_porosity[parent])
            r_solid = r_parent * math.cbrt(1.0 - phi_int)
            rho_solid = m_parent / (4.0 / 3.0 * math.pi * r_solid ** 3)
            event = {"step": step, "parent_id": int(parent), "parent_diameter_m": 2.0 * r_parent,
                     "internal_porosity": phi_int,
                     "released_pore_volume_m3": 4.0 / 3.0 * math.pi * (r_parent ** 3 - r_solid ** 3)}
            if self.at_limit[parent]:
                # every fragment is below d_min: the whole grain is booked as dust, off the DEM
                self.unresolved_mass += m_parent
                self.dust_mass += m_parent
                self.n_dust += 1
                self.events.append({**event, "n_fragments": 0, "solid_fraction": 0.0, "unresolved_mass_kg": m_parent,
                                    "dust": True})
                continue
            budget, n = batch.add(int(parent), k, axis, r_solid, rho_solid, first_id=self.max_id + 1)
            self.max_id += n
            self.unresolved_mass += budget.unresolved_mass
            self.events.append({**event, "n_fragments": n, "solid_fraction": budget.solid_fraction,
                                "unresolved_mass_kg": budget.unresolved_mass, "dust": False})
        natoms_before = self.engine.natoms
        n_new = batch.n
        fillers = []
        if n_new:
            fragments = batch.arrays()
            self.book_fragments(fragments["ids"], fragments["radius"], fragments["mass"], fragments["draw"])
            fillers = batch.create_atoms(self.engine, self.max_id)
        group = " ".join(str(int(p)) for p in [*parent_ids, *fillers])
        self.engine.run_commands([f"group crush_parents id {group}",
                                  "delete_atoms group crush_parents compress no",
                                  "group crush_parents delete"])
        self.book_mass[np.asarray(parent_ids, dtype=np.int64)] = 0.0
        self.strength[np.asarray(parent_ids, dtype=np.int64)] = np.nan
        self.n_broken += len(parent_ids)
        self.n_fragments += n_new
        expected = natoms_before + n_new - len(parent_ids)
        if self.engine.natoms != expected:
            raise RuntimeError(f"after replacement the model has {self.engine.natoms} grains, expected {expected}")
        closure = abs(self.book_total() + self.unresolved_mass - self.initial_mass) / self.initial_mass
        if closure > 1e-9:
            raise RuntimeError(f"mass books do not close after replacement (relative error {closure:.3g}); "
                               f"before: {mass_before:.6g} kg")
        self.apply_mass_scaling()
        self.progress(f"[crushing] {len(parent_ids)} grain(s) broke into {n_new} fragments; "
                      f"{self.engine.natoms} grains, dt = {self.time_step:.4g} s")

    def apply_mass_scaling(self) -> None:
        """Inertial masses from book masses by the mass-scaling rule on the current radii; new time step."""
        ids = self._all("id").astype(np.int64)
        radius = np.array(self._all("radius"), dtype=float)
        book = self.book_mass[ids]
        rho_book = book / (4.0 / 3.0 * math.pi * radius ** 3)
        q = float(self.numerics.mass_scaling_quantile)
        factor = np.ones_like(radius)
        r_q = None
        if q > 0:
            r_q = float(np.quantile(radius, q))
            factor = np.maximum(1.0, (r_q / radius) ** 2)
        # Only masses that the rule changes beyond rounding are written: the restart's masses come
        # from the same rule in another order of operations (last-bit differences), and the DEM is
        # chaotic, so rewriting them would send a run in which nothing breaks on another
        # trajectory than the same scene without crushing.
        self._books = None
        # each rank writes its own atoms' masses (on one rank: all, target = book * factor)
        rmass = self._local("rmass")
        radius_local = np.array(self._local("radius"), dtype=float)
        factor_local = np.ones_like(radius_local) if r_q is None else np.maximum(1.0, (r_q / radius_local) ** 2)
        target = self.book_mass[self._local("id").astype(np.int64)] * factor_local
        changed = np.abs(target - rmass) > 1e-12 * target
        rmass[changed] = target[changed]
        rho = rho_book * factor
        k = self.contact.critical_grain(radius, rho)
        self.time_step = self.contact.time_step(float(radius[k]), float(rho[k]), self.numerics.dt_safety)
        self.engine.command(f"timestep {self.time_step:.10g}")


class FragmentBatch:
    """The fragments of one replacement, planned parent by parent (:meth:`add`), then created
    as LAMMPS atoms at once (:meth:`create_atoms`).

    x, v, omega (n,3) in m, m/s, rad/s and types (n,): every grain (all ranks) before the
    replacement; lo, length (3,) m: the periodic cell; seed: the run's fragment seed; d_min: the
    comminution limit (m); density_rule: ``crushing.density_rule``.  Per parent, arrays of the
    fragments' ``ids``, ``types``, positions ``x`` (m), velocities ``v`` (m/s), spins ``omega``
    (rad/s), ``radius`` (m), book ``mass`` (kg) and survival ``draw``.
    """

    FIELDS = ("ids", "types", "x", "v", "omega", "radius", "mass", "draw")

    def __init__(self, x, v, omega, types, lo, length, seed: int, d_min: float, density_rule: str):
        self.x, self.v, self.omega, self.types = x, v, omega, types
        self.lo, self.length = lo, length
        self.seed, self.d_min, self.density_rule = seed, d_min, density_rule
        self.parts = {name: [] for name in self.FIELDS}

    def add(self, parent: int, k: int, axis, r_solid: float, rho_solid: float, first_id: int):
        """Plan the fragments of grain ``parent`` (local row ``k``): the Apollonian packing of its
        solid sphere (radius ``r_solid`` m, density ``rho_solid`` kg/m^3) down to d_min, fracture
        axis along ``axis`` (3,) with a random azimuth, ids from ``first_id`` on; the parent's
        rigid motion and spin.  Returns (mass budget, dem.apollonian.comminution_limit; count)."""
        centres, radii = apollonian_packing(r_solid, 0.5 * self.d_min)
        budget = comminution_limit(radii, r_solid, rho_solid, self.d_min, rule=self.density_rule)
        rng = np.random.default_rng([self.seed, CRUSH_STREAM, int(parent)])
        offsets = rotate_packing(centres[budget.keep], axis, spin=float(rng.uniform(0.0, 2.0 * math.pi)))
        radii = radii[budget.keep]
        n = radii.size
        part = self.parts
        part["ids"].append(first_id + np.arange(n, dtype=np.int64))
        part["types"].append(np.full(n, int(self.types[k])))
        part["x"].append(self.lo + np.mod(self.x[k] + offsets - self.lo, self.length))  # wrapped into the cell
        part["v"].append(self.v[k] + np.cross(self.omega[k], offsets))
        part["omega"].append(np.repeat(self.omega[k][None, :], n, axis=0))
        part["radius"].append(radii)
        part["mass"].append(budget.masses)
        # open interval (0, 1]: -ln(P) finite in eq. 3.33
        part["draw"].append(1.0 - rng.random(n))
        return budget, n

    @property
    def n(self) -> int:
        """Fragments planned."""
        return sum(len(a) for a in self.parts["ids"])

    def arrays(self) -> dict:
        """The planned fragments, each field concatenated over the parents ((n,) or (n,3))."""
        return {name: np.concatenate(self.parts[name]) for name in self.FIELDS}

    def create_atoms(self, engine, max_id: int) -> list[int]:
        """Create the planned fragments in ``engine`` and set their radius, mass (the book mass),
        velocity and spin; ``max_id``: the last fragment's id.  Returns the ids of the filler
        atoms that took the numbers of deleted dust grains (to be deleted with the parents)."""
        new = self.arrays()
        ids, x_new, lo, length = new["ids"], new["x"], self.lo, self.length
        n_new = ids.size
        natoms_before = engine.natoms
        # The create_atoms command numbers new atoms from the largest id present; the parents
        # are still present (deleted below), so that is the largest id ever used and ids run
        # on as planned.  (The library call lammps_create_atoms with explicit ids leaves the
        # atom map short of the new ids in this build and crashes.)
        # A dust grain deleted with the largest id ever used leaves that number free, and
        # create_atoms would hand it out again: filler atoms take the free numbers first (created
        # and deleted before any force evaluation), so ids are still never reused.
        first = int(ids[0])
        present = int(engine.all_atoms("id").max())
        fillers = list(range(present + 1, first))
        engine.run_commands([f"create_atoms 1 single {lo[0]:.17g} {lo[1]:.17g} {lo[2]:.17g} units box remap yes"
                             for _ in fillers])
        engine.run_commands([f"create_atoms {int(t)} single {p[0]:.17g} {p[1]:.17g} {p[2]:.17g} units box remap yes"
                             for t, p in zip(new["types"], x_new)])
        # radius, mass, velocity and spin of the new atoms (create_atoms gives defaults), each
        # set by the rank that owns it; every fragment id must be on exactly one rank
        all_ids = engine.all_atoms("id").astype(np.int64)
        if engine.natoms != natoms_before + len(fillers) + n_new or all_ids.max() != max_id:
            raise RuntimeError(f"LAMMPS did not create the {n_new} fragments with ids up to {max_id}")
        if np.count_nonzero(np.isin(all_ids, ids)) != n_new:
            raise RuntimeError("a fragment id is missing or held twice after create_atoms")
        ids_local = local_atoms(engine, "id").astype(np.int64)
        pos_new = np.full(max_id + 1, -1, dtype=np.int64)
        pos_new[ids_local] = np.arange(ids_local.size)
        rows = pos_new[ids]
        mine = rows >= 0
        rows = rows[mine]
        gap = local_atoms(engine, "x")[rows] - x_new[mine]
        gap -= length * np.round(gap / length)
        if gap.size and np.max(np.abs(gap)) > 1e-9 * float(length.min()):
            raise RuntimeError("fragments were not numbered in the order they were created")
        local_atoms(engine, "radius")[rows] = new["radius"][mine]
        local_atoms(engine, "rmass")[rows] = new["mass"][mine]
        local_atoms(engine, "v")[rows] = new["v"][mine]
        local_atoms(engine, "omega")[rows] = new["omega"][mine]
        return fillers
