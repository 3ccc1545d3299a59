"""Material cards: grain property distributions, sampling, and binning into atom types.

A material card (``inputs/materials/*.yaml``, schema ``workflow/schemas/material.schema.yaml``)
gives each micromechanical property of a sand as a distribution or a constant, in SI units,
with its source.  This module turns the card into seeded samples and into LAMMPS atom types.

Conventions (documented here once):

* particle size is the grain *diameter* (m), Weibull distributed;
* Young's modulus of the grain material (Pa), Weibull distributed;
* friction angle (degrees) normal distributed and truncated to the card's physical range
  ``[low, high]`` (a negative or near-90 degree angle has no meaning); the contact friction
  coefficient is ``tan(angle)``;
* the crush survival draw ``P_q`` is uniform on (0, 1), one per grain, fixed at sampling time
  so that a realization's strengths (eq. 3.33) are reproducible;
* the diameter distribution of a comminuted sand (ensembles drawn from a crushed state) is an
  :class:`EmpiricalPSD` in place of the card's Weibull: ``dataclasses.replace(material,
  diameter=EmpiricalPSD.from_book_masses(...))``; the other properties keep the card's
  distributions, independent of size as for the virgin sand.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from dem.config import load_config


@dataclass(frozen=True)
class Weibull:
    """Two-parameter Weibull distribution: shape k, scale lambda (units of the variable)."""

    shape: float
    scale: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return self.scale * rng.weibull(self.shape, n)

    def cdf(self, x):
        return stats.weibull_min.cdf(x, self.shape, scale=self.scale)


@dataclass(frozen=True)
class TruncatedNormal:
    """Normal distribution (mean, std) truncated to [low, high]."""

    mean: float
    std: float
    low: float
    high: float

    def _dist(self):
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return stats.truncnorm(a, b, loc=self.mean, scale=self.std)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return self._dist().rvs(size=n, random_state=rng)

    def cdf(self, x):
        return self._dist().cdf(x)


@dataclass(frozen=True, eq=False)
class EmpiricalPSD:
    """Number distribution of grain diameters given by weighted observed grains.

    ``diameters`` (k,) m, sorted ascending, and ``cumulative`` (k,) the number-weighted CDF at
    them (right-continuous step function, last value 1).  Sampling is inverse-CDF sampling of
    that step function: u ~ U(0, 1], d = the smallest observed diameter with F(d) >= u, so a
    draw only ever returns an observed diameter (the Apollonian fragment sizes are discrete;
    interpolating between them would invent sizes the crushing never made, some below the
    comminution limit).
    """

    diameters: np.ndarray
    cumulative: np.ndarray

    @classmethod
    def from_weights(cls, diameters, weights) -> "EmpiricalPSD":
        """From observed ``diameters`` (k,) m and their number ``weights`` (k,) >= 0, not all 0."""
        d = np.asarray(diameters, dtype=float)
        w = np.asarray(weights, dtype=float)
        if d.ndim != 1 or d.size == 0 or w.shape != d.shape:
            raise ValueError(f"diameters and weights must be non-empty 1-D arrays of one length, got shapes "
                             f"{d.shape} and {w.shape}")
        if not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ValueError("diameters must be positive and finite (m)")
        if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
            raise ValueError("weights must be finite, >= 0 and not all zero")
        order = np.argsort(d, kind="stable")
        d, w = d[order], w[order]
        keep = w > 0
        d, w = d[keep], w[keep]
        cum = np.cumsum(w)
        cum /= cum[-1]
        cum[-1] = 1.0  # exact, so that u = 1 finds the largest diameter
        return cls(d, cum)

    @classmethod
    def from_book_masses(cls, diameters, masses, density: float) -> "EmpiricalPSD":
        """The number distribution whose mass-passing curve, at grain density ``density``
        (kg/m^3), is that of grains with ``diameters`` (k,) m and book masses ``masses`` (k,) kg.

        Weight of grain i: w_i = m_i / (rho pi d_i^3 / 6), the number of grains of the material
        density that its book mass stands for.  A fragment whose density the ``scale_density``
        rule raised to rho / phi (the fines' mass of its parent given to the kept fragments) so
        counts 1 / phi times: the drawn ensembles keep the fines' mass at the sizes the crushing
        gave it to.  With ``keep_density`` every weight is 1 and the unresolved mass stays off
        the DEM, as in the crushing run.
        """
        d = np.asarray(diameters, dtype=float)
        m = np.asarray(masses, dtype=float)
        if m.shape != d.shape:
            raise ValueError(f"masses must have the shape of the diameters {d.shape}, got {m.shape}")
        if not (np.isfinite(density) and density > 0):
            raise ValueError(f"density must be a positive number (kg/m^3), got {density!r}")
        if not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ValueError("diameters must be positive and finite (m)")
        return cls.from_weights(d, m / (density * np.pi / 6.0 * d ** 3))

    def quantile(self, u) -> np.ndarray:
        """Generalized inverse of the CDF at ``u`` (array in (0, 1]): diameters, m."""
        u = np.asarray(u, dtype=float)
        if np.any(u <= 0) or np.any(u > 1) or not np.all(np.isfinite(u)):
            raise ValueError("u must lie in (0, 1]")
        return self.diameters[np.searchsorted(self.cumulative, u, side="left")]

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        # 1 - U[0, 1) is U(0, 1]: u = 0 has no quantile
        return self.quantile(1.0 - rng.random(n))

    def cdf(self, x):
        """Number fraction of grains with d <= x."""
        k = np.searchsorted(self.diameters, np.asarray(x, dtype=float), side="right")
        return np.where(k > 0, self.cumulative[np.maximum(k - 1, 0)], 0.0)


@dataclass(frozen=True)
class CrushStrength:
    """Weibull grain strength with size effect (eq. 3.33): sigma0 (Pa) at reference diameter d0 (m)."""

    sigma0: float
    reference_diameter: float
    weibull_modulus: float


@dataclass(frozen=True)
class Material:
    """A sand's micromechanical statistics (SI units)."""

    name: str
    diameter: Weibull | EmpiricalPSD
    youngs_modulus: Weibull
    friction_angle_deg: TruncatedNormal
    density: float
    poisson_ratio: float
    restitution: float
    crush_strength: CrushStrength

    @classmethod
    def from_yaml(cls, path) -> "Material":
        card = load_config(path, "material")
        fa = card["friction_angle"]
        cs = card["crush_strength"]
        return cls(
            name=card["name"],
            diameter=Weibull(card["particle_diameter"]["shape"], card["particle_diameter"]["scale"]),
            youngs_modulus=Weibull(card["youngs_modulus"]["shape"], card["youngs_modulus"]["scale"]),
            friction_angle_deg=TruncatedNormal(fa["mean"], fa["std"], fa["truncate"][0], fa["truncate"][1]),
            density=card["density"]["value"],
            poisson_ratio=card["poisson_ratio"]["value"],
            restitution=card["restitution"]["value"],
            crush_strength=CrushStrength(cs["sigma0"], cs["reference_diameter"], cs["weibull_modulus"]),
        )


GRAIN_FIELDS = ("diameter", "youngs_modulus", "friction_angle_deg", "survival_draw")


def sample_grains(material: Material, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Draw ``n`` independent grains: dict of (n,) arrays named as in GRAIN_FIELDS (SI, degrees)."""
    return {
        "diameter": material.diameter.sample(rng, n),
        "youngs_modulus": material.youngs_modulus.sample(rng, n),
        "friction_angle_deg": material.friction_angle_deg.sample(rng, n),
        # open interval: -ln(P) must be finite and positive in eq. 3.33
        "survival_draw": rng.uniform(np.nextafter(0.0, 1.0), 1.0, n),
    }


def quantile_bins(values: np.ndarray, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Bin ``values`` (N,) into ``n_bins`` equal-count bins.

    Returns (bin index per value (N,) in 0..n_bins-1, representative value per bin (n_bins,) =
    the mean of the values in the bin).  Equal-count bins put type resolution where the grains
    are; the bin mean keeps the ensemble mean of the property unchanged.
    """
    values = np.asarray(values, dtype=float)
    if n_bins < 1:
        raise ValueError(f"quantile_bins: n_bins must be >= 1, got {n_bins}")
    n_bins = min(n_bins, len(values))
    ranks = np.argsort(np.argsort(values, kind="stable"), kind="stable")
    index = (ranks * n_bins) // len(values)
    representative = np.array([values[index == b].mean() for b in range(n_bins)])
    return index, representative


def bin_atom_types(youngs_modulus: np.ndarray, friction_angle_deg: np.ndarray,
                   n_modulus_bins: int, n_friction_bins: int):
    """Atom type (1-based, (N,)) per grain and per-type (E, mu) tables from quantile bins.

    Type = i_E * n_friction_bins + i_mu + 1.  Returns (types, youngs_per_type, friction_per_type),
    with friction as a coefficient tan(angle).
    """
    i_e, e_rep = quantile_bins(youngs_modulus, n_modulus_bins)
    i_mu, angle_rep = quantile_bins(friction_angle_deg, n_friction_bins)
    n_mu = len(angle_rep)
    types = i_e * n_mu + i_mu + 1
    youngs = np.repeat(e_rep, n_mu)
    friction = np.tile(np.tan(np.radians(angle_rep)), len(e_rep))
    return types.astype(np.int64), youngs, friction
