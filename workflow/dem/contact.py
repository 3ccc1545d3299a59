"""The contact model: one object that knows a contact law and the grains' types.

A :class:`ContactModel` is built from the scene (its ``contact`` block and ``effects``) and the
grain properties binned into atom types (:class:`AtomTypes`).  It gives

* the LAMMPS arguments of every ``pair_coeff I J`` and of the granular walls
  (:meth:`ContactModel.pair_arguments`, :meth:`ContactModel.wall_arguments`);
* the mixing rules of a type pair (:func:`pair_youngs_modulus`, :func:`pair_friction`) and the
  tables that follow from them (effective moduli, stiffnesses, friction, shape (n_types, n_types));
* the elastic normal force, the stored normal and tangential energies and the damping
  coefficients of a contact, which the energy audit (:class:`dem.paths.EnergyAudit`) books;
* the time step of the law (:meth:`ContactModel.time_step`).

Two laws (scene field ``contact.normal``):

``hertz`` (:class:`HertzMindlin`, the default; a scene without a ``contact`` block is Hertz)
    Hertz normal force (4/3) E* sqrt(R*) delta^{3/2} (``hertz/material``, dissertation
    eqs. 3.13-3.15), Mindlin tangential stiffness 8 G* a (``tangential mindlin NULL``, eq. 3.18),
    restitution-based damping.  With the ``cohesion`` effect the normal law is DMT
    (``dmt``: Hertz plus the surface energy) with viscoelastic damping.  Time step: the Rayleigh
    estimate of the smallest, stiffest grain.
``linear`` (:class:`Linear`, the Cundall–Strack spring)
    Linear normal force k_n delta (``hooke``) and linear tangential spring k_t (``tangential
    linear_history``), Coulomb friction, the same restitution-based damping (for ``hooke`` LAMMPS
    uses eta_n = 2 beta sqrt(m* k_n), the exact restitution of a linear spring-dashpot).  The
    springs are those of the Hertz–Mindlin contact of the same type pair at a reference state:
    k_n = 2 E* a_ref and k_t = 8 G* a_ref (eqs. 3.17, 3.18) with a_ref = R_ref sqrt(delta_ref / R_ref)
    from the scene's ``contact.reference_radius_m`` and ``contact.reference_overlap``
    (delta_ref / R_ref).  So the grains' Young's modulus distribution (binned into types) keeps its
    meaning, both laws have the same contact stiffness at the reference state, and swapping the
    law changes only the shape of the force-overlap curve.  Time step: the contact duration
    pi sqrt(m* / k_n) of the lightest pair on the stiffest spring.

Both laws use tangential damping eta_t = :data:`TANGENTIAL_DAMPING_RATIO` eta_n (the ``1.0``
after the tangential stiffness in the pair arguments).  Without the ``friction`` effect the
tangential model is a zero-stiffness no-history one (frictionless; LAMMPS needs one).

Pure Python and numpy (no LAMMPS); SI units (Pa, m, N, N/m, kg, s, J).
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from dem.scene import Cohesion, Rolling, Scene

#: eta_t / eta_n of every pair model: x_gamma,t of LAMMPS' tangential models
TANGENTIAL_DAMPING_RATIO = 1.0


@dataclass(frozen=True)
class AtomTypes:
    """Grain properties binned into LAMMPS atom types.

    youngs_modulus, friction_coefficient: (n_types,) per-type values (Pa, -).
    poisson_ratio, restitution: scalars shared by all grains.
    """

    youngs_modulus: np.ndarray
    friction_coefficient: np.ndarray
    poisson_ratio: float
    restitution: float

    @property
    def n_types(self) -> int:
        return len(self.youngs_modulus)

    @classmethod
    def from_state(cls, arrays: dict, poisson_ratio: float, restitution: float) -> "AtomTypes":
        """The types of a saved state (its ``type_youngs_modulus`` and ``type_friction`` tables)."""
        return cls(np.asarray(arrays["type_youngs_modulus"], dtype=float),
                   np.asarray(arrays["type_friction"], dtype=float), poisson_ratio, restitution)


# ------------------------------------------------------------------ mixing rules

def pair_youngs_modulus(e_i: float, e_j: float) -> float:
    """Young's modulus to give ``pair_coeff I J hertz/material`` for grains of moduli e_i, e_j (Pa).

    With explicit I J coefficients LAMMPS forms E* = E_IJ / (2 (1 - nu^2)).  The Hertz
    effective modulus of two grains with equal Poisson ratio is
    E* = 1 / ((1 - nu^2)/e_i + (1 - nu^2)/e_j), so E_IJ is the harmonic mean 2 e_i e_j/(e_i+e_j).
    """
    return 2.0 * e_i * e_j / (e_i + e_j)


def pair_friction(mu_i: float, mu_j: float) -> float:
    """Contact friction coefficient of two grains: the smaller one (the rule Yade's FrictMat uses)."""
    return min(mu_i, mu_j)


# ------------------------------------------------------------------ closed forms

def hertz_effective_modulus(pair_youngs: np.ndarray, poisson: float) -> np.ndarray:
    """E* (Pa) of a contact whose pair model was given Young's modulus ``pair_youngs`` (the
    ``pair_coeff I J hertz/material`` value, Pa) and Poisson ratio ``poisson``:
    E* = E_IJ / (2 (1 - nu^2)), the convention of the engine's pair model."""
    return np.asarray(pair_youngs, float) / (2.0 * (1.0 - poisson ** 2))


def mindlin_effective_shear_modulus(pair_youngs: np.ndarray, poisson: float) -> np.ndarray:
    """G* (Pa) of the Mindlin tangential model with k_t = NULL for the same pair coefficients:
    G = E_IJ / (2 (1 + nu)), G* = G / (2 (2 - nu))."""
    g = np.asarray(pair_youngs, float) / (2.0 * (1.0 + poisson))
    return g / (2.0 * (2.0 - poisson))


def effective_radius(r_i: np.ndarray, r_j: np.ndarray) -> np.ndarray:
    """R* = R_i R_j / (R_i + R_j), m."""
    r_i, r_j = np.asarray(r_i, float), np.asarray(r_j, float)
    return r_i * r_j / (r_i + r_j)


def hertz_force(overlap: np.ndarray, e_star: np.ndarray, r_star: np.ndarray) -> np.ndarray:
    """Elastic Hertz normal force (4/3) E* sqrt(R*) delta^{3/2} (N); zero for delta <= 0."""
    d = np.clip(np.asarray(overlap, float), 0.0, None)
    return 4.0 / 3.0 * np.asarray(e_star, float) * np.sqrt(r_star) * d ** 1.5


def hertz_normal_energy(overlap: np.ndarray, e_star: np.ndarray, r_star: np.ndarray) -> np.ndarray:
    """Elastic energy of Hertz contacts, (8/15) E* sqrt(R*) delta^{5/2} (J, (M,)), the integral
    of :func:`hertz_force` over the overlap; zero for delta <= 0."""
    d = np.clip(np.asarray(overlap, float), 0.0, None)
    return 8.0 / 15.0 * np.asarray(e_star, float) * np.sqrt(r_star) * d ** 2.5


def mindlin_tangential_stiffness(overlap: np.ndarray, g_star: np.ndarray, r_star: np.ndarray) -> np.ndarray:
    """Mindlin tangential stiffness k_t = 8 G* a with contact radius a = sqrt(R* delta) (N/m)."""
    d = np.clip(np.asarray(overlap, float), 0.0, None)
    return 8.0 * np.asarray(g_star, float) * np.sqrt(np.asarray(r_star, float) * d)


def linear_force(overlap: np.ndarray, k_n: np.ndarray) -> np.ndarray:
    """Elastic force of a linear normal spring k_n delta (N); zero for delta <= 0."""
    return np.asarray(k_n, float) * np.clip(np.asarray(overlap, float), 0.0, None)


def linear_normal_energy(overlap: np.ndarray, k_n: np.ndarray) -> np.ndarray:
    """Elastic energy k_n delta^2 / 2 of linear normal springs (J, (M,)); zero for delta <= 0."""
    return 0.5 * np.asarray(k_n, float) * np.clip(np.asarray(overlap, float), 0.0, None) ** 2


def tangential_elastic_energy(tangential_force: np.ndarray, k_t: np.ndarray) -> np.ndarray:
    """|F_t|^2 / (2 k_t) per contact (J, (M,)); tangential_force (M,3) N, k_t (M,) N/m.
    Contacts with k_t = 0 (no overlap) store nothing."""
    ft2 = np.sum(np.asarray(tangential_force, float) ** 2, axis=-1)
    k_t = np.asarray(k_t, float)
    out = np.zeros_like(ft2)
    ok = k_t > 0
    out[ok] = ft2[ok] / (2.0 * k_t[ok])
    return out


def restitution_damping_ratio(restitution: float) -> float:
    """beta = -ln e / sqrt(ln^2 e + pi^2), the damping ratio of restitution-based damping."""
    if not 0.0 < restitution <= 1.0:
        raise ValueError(f"restitution must lie in (0, 1], got {restitution!r}")
    log_e = np.log(restitution)
    return -log_e / np.sqrt(log_e ** 2 + np.pi ** 2)


def restitution_damping_coefficient(restitution: float, m_star: np.ndarray, e_star: np.ndarray,
                                    r_star: np.ndarray, overlap: np.ndarray) -> np.ndarray:
    """Normal viscous damping coefficient eta_n (N s/m) of the restitution-based damping of a
    Hertz contact: eta_n = 2 sqrt(5/6) beta sqrt(m* k_n), beta = -ln e / sqrt(ln^2 e + pi^2),
    with the contact stiffness k_n = 2 E* a, a = sqrt(R* delta), and m* the effective mass
    m_i m_j / (m_i + m_j) (kg).  The damping force is -eta_n times the normal relative velocity."""
    beta = restitution_damping_ratio(restitution)
    a = np.sqrt(np.asarray(r_star, float) * np.clip(np.asarray(overlap, float), 0.0, None))
    k_n = 2.0 * np.asarray(e_star, float) * a
    return 2.0 * np.sqrt(5.0 / 6.0) * beta * np.sqrt(np.asarray(m_star, float) * k_n)


def linear_damping_coefficient(restitution: float, m_star: np.ndarray, k_n: np.ndarray) -> np.ndarray:
    """Normal viscous damping coefficient eta_n = 2 beta sqrt(m* k_n) (N s/m) of a linear spring
    k_n (N/m) with restitution-based damping (LAMMPS ``hooke ... damping coeff_restitution``):
    the spring-dashpot whose restitution coefficient is exactly e."""
    beta = restitution_damping_ratio(restitution)
    return 2.0 * beta * np.sqrt(np.asarray(m_star, float) * np.asarray(k_n, float))


# ------------------------------------------------------------------ time steps

def rayleigh_time_step(radius_min: float, density: float, youngs_max: float, poisson: float,
                       safety: float) -> float:
    """Time step (s): Rayleigh-wave transit time of the smallest, stiffest grain times ``safety``.

    T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)).
    """
    if radius_min <= 0 or density <= 0 or youngs_max <= 0:
        raise ValueError("rayleigh_time_step: radius, density and modulus must be positive")
    shear = youngs_max / (2.0 * (1.0 + poisson))
    t_r = math.pi * radius_min * math.sqrt(density / shear) / (0.1631 * poisson + 0.8766)
    return safety * t_r


def linear_contact_time_step(radius_min: float, density: float, stiffness_max: float, safety: float) -> float:
    """Time step (s): ``safety`` times the contact duration pi sqrt(m* / k_n) of two of the
    smallest grains (m* = m_min / 2, m_min = 4/3 pi R^3 rho) on the stiffest normal spring
    k_n (N/m): the shortest undamped half-period a linear contact can have."""
    if radius_min <= 0 or density <= 0 or stiffness_max <= 0:
        raise ValueError("linear_contact_time_step: radius, density and stiffness must be positive")
    m_star = 0.5 * 4.0 / 3.0 * math.pi * radius_min ** 3 * density
    return safety * math.pi * math.sqrt(m_star / stiffness_max)


# ------------------------------------------------------------------ contact models

def _type_table(values, fn) -> np.ndarray:
    """(n, n) table fn(v_i, v_j) over the per-type ``values``."""
    n = len(values)
    return np.array([[fn(values[i], values[j]) for j in range(n)] for i in range(n)])


class ContactModel(ABC):
    """A contact law over the grains' atom types.

    types: the atom types; effects: the scene's effect list (``friction``, ``rolling``,
    ``cohesion`` change the pair arguments); cohesion, rolling: the scene's blocks of those
    effects.  Per-pair tables have shape (n_types, n_types), indexed by type - 1.
    """

    #: value of the scene field ``contact.normal`` that selects this law
    law: ClassVar[str]

    def __init__(self, types: AtomTypes, effects=("friction",), cohesion: Cohesion | dict | None = None,
                 rolling: Rolling | dict | None = None):
        self.types, self.effects = types, tuple(effects)
        self.cohesion, self.rolling = Cohesion.of(cohesion), Rolling.of(rolling)
        e, mu = types.youngs_modulus, types.friction_coefficient
        #: pair Young's modulus E_IJ (Pa) of every type pair (:func:`pair_youngs_modulus`)
        self.pair_youngs = _type_table(e, pair_youngs_modulus)
        #: pair friction coefficient of every type pair (:func:`pair_friction`)
        self.friction = _type_table(mu, pair_friction)
        nu = types.poisson_ratio
        #: Hertz effective modulus E* and Mindlin effective shear modulus G* (Pa) of every pair
        self.e_star = hertz_effective_modulus(self.pair_youngs, nu)
        self.g_star = mindlin_effective_shear_modulus(self.pair_youngs, nu)

    # -- LAMMPS arguments ------------------------------------------------------------------
    def pair_arguments(self, i: int, j: int) -> str:
        """Arguments of ``pair_coeff`` for types i + 1, j + 1 (0-based i, j)."""
        e_ij = pair_youngs_modulus(self.types.youngs_modulus[i], self.types.youngs_modulus[j])
        mu_ij = pair_friction(self.types.friction_coefficient[i], self.types.friction_coefficient[j])
        return self.arguments(e_ij, mu_ij, self.effects, self.cohesion, self.rolling)

    def wall_arguments(self, wall_friction: float) -> str:
        """Arguments of a ``fix wall/gran granular``: walls of the stiffest grain material (E of the
        stiffest type), with the scene's wall friction, no cohesion and no rolling."""
        e_wall = float(np.max(self.types.youngs_modulus))
        wall_effects = tuple(e for e in self.effects if e in ("friction",))
        return self.arguments(e_wall, wall_friction, wall_effects, None, None)

    def arguments(self, youngs: float, friction: float, effects, cohesion: Cohesion | None,
                  rolling: Rolling | None) -> str:
        """Arguments of one contact model (pair or wall) of pair Young's modulus ``youngs`` (Pa)
        and friction coefficient ``friction``: normal and damping (the law's), tangential (Coulomb
        friction when ``friction`` is listed and positive, otherwise frictionless), rolling."""
        normal, damping = self.normal_arguments(youngs, effects, cohesion)
        if "friction" in effects and friction > 0.0:
            tangential = self.tangential_arguments(youngs, friction)
        else:
            tangential = "tangential linear_nohistory 0.0 0.0"
        parts = [normal, damping, tangential]
        if "rolling" in effects:
            parts.append(
                f"rolling sds {rolling.stiffness:.10g} {rolling.damping:.10g} {rolling.friction:.10g}")
        return " ".join(parts)

    @abstractmethod
    def normal_arguments(self, youngs: float, effects, cohesion: Cohesion | None) -> tuple[str, str]:
        """(normal model, damping model) arguments for pair Young's modulus ``youngs``."""

    @abstractmethod
    def tangential_arguments(self, youngs: float, friction: float) -> str:
        """Frictional tangential model arguments for pair Young's modulus ``youngs``."""

    # -- contact physics (per contact: arrays (M,), ti/tj 0-based types) ---------------------
    @abstractmethod
    def normal_force(self, overlap, ti, tj, r_star) -> np.ndarray:
        """Elastic normal force (N) of contacts of overlap delta (m) and effective radius R* (m)."""

    @abstractmethod
    def normal_energy(self, overlap, ti, tj, r_star) -> np.ndarray:
        """Elastic energy (J) stored in the normal springs, the integral of :meth:`normal_force`."""

    @abstractmethod
    def tangential_stiffness(self, overlap, ti, tj, r_star) -> np.ndarray:
        """Tangential spring stiffness k_t (N/m) of the contacts (0 where delta <= 0)."""

    @abstractmethod
    def normal_damping(self, m_star, overlap, ti, tj, r_star) -> np.ndarray:
        """Normal viscous damping coefficient eta_n (N s/m); m_star: effective masses (kg)."""

    def tangential_damping(self, m_star, overlap, ti, tj, r_star) -> np.ndarray:
        """Tangential viscous damping coefficient eta_t = x_gamma,t eta_n (N s/m)."""
        return TANGENTIAL_DAMPING_RATIO * self.normal_damping(m_star, overlap, ti, tj, r_star)

    @abstractmethod
    def time_step(self, radius_min: float, density: float, safety: float) -> float:
        """Time step (s) for grains down to radius ``radius_min`` (m) of density ``density``
        (kg/m^3, the inertial one where mass scaling applies), times ``safety``."""

    @abstractmethod
    def critical_grain(self, radius: np.ndarray, density: np.ndarray) -> int:
        """Index of the grain (radii (N,) m, inertial densities (N,) kg/m^3) that sets the time step."""


class HertzMindlin(ContactModel):
    """Hertz normal, Mindlin tangential contacts (``hertz/material``, ``tangential mindlin NULL``);
    DMT normal with the ``cohesion`` effect."""

    law = "hertz"

    def normal_arguments(self, youngs, effects, cohesion):
        poisson, restitution = self.types.poisson_ratio, self.types.restitution
        if "cohesion" in effects:
            # LAMMPS refuses restitution-based damping with a cohesive normal model, so cohesion
            # scenes give a viscoelastic damping coefficient (eta_n0, 1/(s m)) of their own
            return (f"dmt {youngs:.10g} {cohesion.viscoelastic_damping:.10g} {poisson:.10g} "
                    f"{cohesion.surface_energy:.10g}"), "damping viscoelastic"
        return f"hertz/material {youngs:.10g} {restitution:.10g} {poisson:.10g}", "damping coeff_restitution"

    def tangential_arguments(self, youngs, friction):
        # NULL: k_t from the material (8 G* a, Mindlin's no-slip stiffness)
        return f"tangential mindlin NULL {TANGENTIAL_DAMPING_RATIO:.1f} {friction:.10g}"

    def normal_force(self, overlap, ti, tj, r_star):
        return hertz_force(overlap, self.e_star[ti, tj], r_star)

    def normal_energy(self, overlap, ti, tj, r_star):
        return hertz_normal_energy(overlap, self.e_star[ti, tj], r_star)

    def tangential_stiffness(self, overlap, ti, tj, r_star):
        return mindlin_tangential_stiffness(overlap, self.g_star[ti, tj], r_star)

    def normal_damping(self, m_star, overlap, ti, tj, r_star):
        return restitution_damping_coefficient(self.types.restitution, m_star, self.e_star[ti, tj], r_star, overlap)

    def time_step(self, radius_min, density, safety):
        return rayleigh_time_step(radius_min, density, float(self.types.youngs_modulus.max()),
                                  self.types.poisson_ratio, safety)

    def critical_grain(self, radius, density):
        return int(np.argmin(radius * np.sqrt(density)))  # the Rayleigh time is proportional to R sqrt(rho)


class Linear(ContactModel):
    """Cundall–Strack linear springs (``hooke``, ``tangential linear_history``) matched to the
    Hertz–Mindlin stiffnesses of each type pair at the reference state (module docstring).

    reference_radius: R_ref (m); reference_overlap: delta_ref / R_ref (-).
    """

    law = "linear"

    def __init__(self, types: AtomTypes, effects=("friction",), cohesion: Cohesion | dict | None = None,
                 rolling: Rolling | dict | None = None, *, reference_radius: float, reference_overlap: float):
        if "cohesion" in effects:
            raise ValueError("scene field 'contact.normal': the 'linear' law has no cohesive form "
                             "(DMT cohesion is Hertzian); use 'hertz' with the 'cohesion' effect")
        if not (reference_radius > 0 and math.isfinite(reference_radius)):
            raise ValueError(f"scene field 'contact.reference_radius_m' must be a positive radius in m, "
                             f"got {reference_radius!r}")
        if not (reference_overlap > 0 and math.isfinite(reference_overlap)):
            raise ValueError(f"scene field 'contact.reference_overlap' must be a positive overlap ratio "
                             f"delta/R, got {reference_overlap!r}")
        super().__init__(types, effects, cohesion, rolling)
        self.reference_radius, self.reference_overlap = float(reference_radius), float(reference_overlap)
        #: contact radius a_ref = sqrt(R_ref delta_ref) (m) of the reference state
        self.contact_radius = self.reference_radius * math.sqrt(self.reference_overlap)
        #: normal and tangential spring stiffness (N/m) of every type pair
        self.k_n = self.normal_stiffness(self.pair_youngs)
        self.k_t = self.shear_stiffness(self.pair_youngs)

    def normal_stiffness(self, youngs) -> np.ndarray:
        """k_n = 2 E* a_ref (N/m) for pair Young's modulus ``youngs`` (Pa; eq. 3.17 at the reference)."""
        return 2.0 * hertz_effective_modulus(youngs, self.types.poisson_ratio) * self.contact_radius

    def shear_stiffness(self, youngs) -> np.ndarray:
        """k_t = 8 G* a_ref (N/m) for pair Young's modulus ``youngs`` (Pa; eq. 3.18 at the reference)."""
        return 8.0 * mindlin_effective_shear_modulus(youngs, self.types.poisson_ratio) * self.contact_radius

    def normal_arguments(self, youngs, effects, cohesion):
        k_n = float(self.normal_stiffness(youngs))
        return f"hooke {k_n:.10g} {self.types.restitution:.10g}", "damping coeff_restitution"

    def tangential_arguments(self, youngs, friction):
        k_t = float(self.shear_stiffness(youngs))
        return f"tangential linear_history {k_t:.10g} {TANGENTIAL_DAMPING_RATIO:.1f} {friction:.10g}"

    def normal_force(self, overlap, ti, tj, r_star):
        return linear_force(overlap, self.k_n[ti, tj])

    def normal_energy(self, overlap, ti, tj, r_star):
        return linear_normal_energy(overlap, self.k_n[ti, tj])

    def tangential_stiffness(self, overlap, ti, tj, r_star):
        return np.where(np.asarray(overlap, float) > 0, self.k_t[ti, tj], 0.0)

    def normal_damping(self, m_star, overlap, ti, tj, r_star):
        return linear_damping_coefficient(self.types.restitution, m_star, self.k_n[ti, tj])

    def time_step(self, radius_min, density, safety):
        return linear_contact_time_step(radius_min, density, float(np.max(self.k_n)), safety)

    def critical_grain(self, radius, density):
        return int(np.argmin(radius ** 3 * density))  # the contact time is proportional to sqrt(m)


#: the laws a scene can name in ``contact.normal``
CONTACT_LAWS = {cls.law: cls for cls in (HertzMindlin, Linear)}


def contact_model(scene: Scene | dict, types: AtomTypes) -> ContactModel:
    """The contact model of a scene: its ``contact`` block (absent: Hertz–Mindlin), ``effects``,
    ``cohesion`` and ``rolling`` over ``types``.  Raises ValueError naming the scene field."""
    scene = Scene.of(scene)
    block = scene.contact
    law = HertzMindlin.law if block is None else block.normal
    if law not in CONTACT_LAWS:
        raise ValueError(f"scene field 'contact.normal': unknown contact law {law!r}; allowed: {list(CONTACT_LAWS)}")
    args = (types, scene.effects, scene.cohesion, scene.rolling)
    if law == Linear.law:
        if scene.numerics.mass_scaling_quantile > 0:
            raise ValueError("scene field 'numerics.mass_scaling_quantile': mass scaling equalises R sqrt(rho) "
                             "(the Rayleigh time); the linear law's contact time follows sqrt(m): use 0")
        missing = [k for k in ("reference_radius_m", "reference_overlap") if getattr(block, k) is None]
        if missing:
            raise ValueError(f"scene field 'contact': the 'linear' law needs {missing} (its springs are the "
                             "Hertz-Mindlin stiffnesses at that reference state)")
        return Linear(*args, reference_radius=float(block.reference_radius_m),
                      reference_overlap=float(block.reference_overlap))
    return HertzMindlin(*args)
