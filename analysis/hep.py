"""Simple Hybrid Elastic Plastic (HEP) continuum model and a single-element driver.

Dissertation ch. 3, "Hybrid-Elastic-Plastic Models" (eqs. 3.35-3.62), ch. 6 (Tables 6.1-6.3).

Conventions (SI inside: Pa, kg/m^3, J/kg):

* compression positive: pressure ``p`` > 0, principal stress ``sigma_i`` > 0 and principal
  (logarithmic) strain ``eps_i = -ln(lambda_i)`` > 0 when the element is squeezed.  These are
  scalars along fixed principal axes (the axial and lateral stresses the dissertation plots),
  never a Cauchy tensor: the model takes and returns no tensor, so the project's tension-
  positive tensors (:mod:`dem.measure`) meet it only through compression-positive scalar
  columns (``mean_stress_Pa``, ``q_Pa``, ``confinement_Pa``);
* compression ``mu = rho/rho0 - 1 = 1/J - 1`` (eq. 3.38), ``J = lambda_1 lambda_2 lambda_3``;
* volumetric strain reported as ``1 - J = 1 - V/V0`` (engineering, compression positive),
  so ``mu = eps_v / (1 - eps_v)``;
* ``q = sqrt(3 J2)`` (eq. 3.60); for triaxial states ``q = |sigma_a - sigma_r|``.

Volumetric law (energy-independent part ``P_h`` of eq. 3.35):

* Region 1 elastic toe ``P = K0 mu`` for ``mu <= mu1 = P1/K0`` (eq. 3.39, optional; when off,
  ``mu1 = 0`` and ``P1`` must be 0);
* Region 2 Type 1 (eqs. 3.40-3.42) or Type 2 (eqs. 3.43-3.47) power fits up to void closure
  ``mu_c``.  Each power segment from point a to point b is evaluated in the equivalent,
  overflow-free form ``P = P_a + K_a x + D (x/w)^alpha`` with ``x = mu - mu_a``,
  ``w = mu_b - mu_a``, ``D = P_b - P_a - K_a w`` (so ``K_alpha = D / w^alpha``);
* Region 3 quadratic ``P = Pc + Kc (mu-mu_c) + B (mu-mu_c)^2`` (eq. 3.48).

Segment ownership at a boundary follows the text: ``mu <= mu1`` is Region 1, ``mu1 < mu <= mu2``
the first power segment, ``mu2 < mu <= mu_c`` the second, ``mu > mu_c`` Region 3.  P and dP/dmu
are continuous at ``mu2`` and ``mu_c`` by construction of eqs. 3.44-3.47; at ``mu1`` P is
continuous and the slope jumps from K0 to K1 unless K0 = K1.

Unloading and reloading (eqs. 3.49-3.58), choices made where the text leaves them open
(all constants they need live in the library YAML, marked "chosen, not sourced"):

* the initial unloading slope is ``K_t = max(K_u0 + (Kc - K_u0) min(mu_max/mu_c, 1),
  dP_l/dmu(mu_max))`` so it is never below the virgin slope at ``mu_max`` (text after
  eq. 3.52) and equals Kc at void closure;
* ``unload_option = "toes"`` (parallel unloading toes, eq. 3.50): every unloading curve has the
  same toe slope ``K_s = min(K_toe, K_t)`` at zero pressure; the exponent ``beta`` is a chosen
  constant and the zero-pressure intercept follows from eq. 3.52 solved for it,
  ``mu_max - mu_s = beta P_max / (K_t + (beta-1) K_s)``.  Eq. 3.51 is used with
  ``(mu_max - mu_s)`` in the denominator (the printed ``mu_1`` would break
  ``P_u(mu_max) = P_max``);
* ``unload_option = "fan"`` (linear unloading fans): straight line of slope ``K_t``;
* ``reload_option = 1`` reloads along the unloading curve; ``reload_option = 2`` reloads on the
  chord from ``(mu_min, P_u(mu_min))`` to ``(mu_max, P_max)`` (eqs. 3.53-3.55), where
  ``mu_min`` is the smallest compression reached since ``mu_max`` was set;
* after full compaction (``mu_max >= mu_c``) unloading and reloading are non-hysteretic:
  the loading curve for ``mu >= mu_c`` and, below, the curve of eqs. 3.56-3.58, which is the
  Region 2 unloading curve from ``(mu_c, P_c)`` (``K_r = K_s``, ``gamma = beta``), so unloading
  from exactly ``mu_c`` is the same with either reading;
* below the zero-pressure intercept the pressure continues with the toe slope down to
  ``-tension_cutoff`` and stays there.

Energy-dependent term ``P_e = (a + S) rho e`` with ``S = b / (e/(e0 eta^2) + 1)``,
``eta = rho/rho0`` (eqs. 3.36-3.37), off by default; ``e`` is the specific internal energy
integrated from the stress power.

Deviatoric law: failure surface ``Y = A - C exp(B0 p)`` (eq. 3.59) with ``C = A - Y0``
(``Y0`` = Y at p = 0, a chosen constant), clipped at 0; shear modulus
``G = min(1.5 B (1-2 nu)/(1+nu), G_max)`` (eq. 3.61) with ``B = (1 - mu) dP/dmu`` as printed in
eq. 3.62 (``bulk_modulus_form = "one_minus_mu"``) or ``(1 + mu) dP/dmu = rho dP/drho``
(``"one_plus_mu"``); ``nu = nu_load`` when the increment makes q grow (the trial deviator with
the loading modulus is not smaller than the current one), ``nu_unload`` otherwise; G is taken from the state at the start
of each step (explicit, so the stress stays continuous in the strain increment where
dP/dmu jumps); hypoelastic trial deviator with radial return to the surface
(elastic-perfectly plastic).

Parameters may be floats or 1-D arrays of one common length ``n`` (a batch, e.g. a GA
population); every function broadcasts them, so a whole population runs in one call.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from decimal import Decimal
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from dem.state import atomic_path, json_ready

__all__ = [
    "MBAR_TO_PA",
    "HEPParams",
    "SOURCE_NAMES",
    "BULK_NAMES",
    "DEVIATORIC_NAMES",
    "to_si",
    "load_params",
    "save_params",
    "check_params",
    "constraint_violation",
    "stack_params",
    "region_boundaries",
    "power_segments",
    "loading_pressure",
    "hydrostatic_pressure",
    "compression_history",
    "unloading_curve",
    "yield_stress",
    "shear_modulus",
    "energy_pressure",
    "LoadPath",
    "isotropic_path",
    "ctc_path",
    "repeat_batch",
    "stack_paths",
    "stack_blocks",
    "single_element",
    "isotropic_response",
    "compression_from_reference",
    "invert_loading",
]

#: 1 Mbar = 1e11 Pa exactly (kept as a Decimal so conversions are correctly rounded).
MBAR_TO_PA = Decimal(10) ** 11

_UNIT_FACTORS: dict[str, Decimal] = {
    "Mbar": MBAR_TO_PA,
    "1/Mbar": Decimal(1) / MBAR_TO_PA,
    "MPa": Decimal(10) ** 6,
    "Pa": Decimal(1),
    "1/Pa": Decimal(1),
    "-": Decimal(1),
    "J/kg": Decimal(1),
    "kg/m^3": Decimal(1),
}

_UNIT_SI = {"Mbar": "Pa", "1/Mbar": "1/Pa", "MPa": "Pa", "Pa": "Pa", "1/Pa": "1/Pa",
            "-": "-", "J/kg": "J/kg", "kg/m^3": "kg/m^3"}


def to_si(value: float, unit: str) -> float:
    """Convert ``value`` given in ``unit`` (Mbar, 1/Mbar, MPa, Pa, 1/Pa, -, J/kg, kg/m^3) to SI.

    The product is formed in decimal arithmetic from the shortest decimal representation of
    ``value`` and rounded once to the nearest double, so e.g. 0.206 Mbar gives exactly the
    double nearest to 2.06e10 Pa.
    """
    if unit not in _UNIT_FACTORS:
        raise ValueError(f"unit must be one of {sorted(_UNIT_FACTORS)}, got {unit!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"value must be a number, got {value!r}")
    if not np.isfinite(value):
        raise ValueError(f"value must be finite, got {value!r}")
    return float(Decimal(repr(value)) * _UNIT_FACTORS[unit])


# ----------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class HEPParams:
    """Constants of the simple HEP model, SI units.

    Numeric fields are floats or 1-D arrays of one common length (a batch).

    Bulk (Region 1-3): ``K_0`` [Pa] ASUB0, ``P_1`` [Pa] PSUB1, ``K_1`` [Pa] ASUB1,
    ``mu_2`` [-] USUB2, ``P_2`` [Pa] PSUB2, ``K_2`` [Pa] ASUB2, ``mu_c`` [-] USUBC,
    ``P_c`` [Pa] PSUBC, ``K_c`` [Pa] ASUBC, ``B_3`` [Pa] quadratic coefficient of Region 3.
    Unloading: ``K_unload_0`` [Pa] initial unloading slope for mu_max -> 0, ``K_toe`` [Pa] toe
    slope of the parallel unloading toes, ``beta`` [-] exponent of eq. 3.50,
    ``tension_cutoff`` [Pa] (>= 0) largest tensile pressure magnitude.
    Deviatoric: ``A`` [Pa] maximum yield stress (eq. 3.59), ``B_0`` [1/Pa] BSUB0, ``Y_0`` [Pa]
    yield stress at p = 0 (C = A - Y_0), ``nu_load`` [-] VCURL, ``nu_unload`` [-],
    ``G_max`` [Pa] SHRMAX.
    Energy term: ``a_e`` [-], ``b_e`` [-], ``e_0`` [J/kg], ``rho_0`` [kg/m^3].
    Options: ``region1`` (bool), ``region2_type`` (1 or 2), ``unload_option`` ("toes" or
    "fan"), ``reload_option`` (1 or 2), ``bulk_modulus_form`` ("one_minus_mu" or
    "one_plus_mu"), ``energy`` (bool).
    """

    K_0: Any
    P_1: Any
    K_1: Any
    mu_2: Any
    P_2: Any
    K_2: Any
    mu_c: Any
    P_c: Any
    K_c: Any
    B_3: Any
    K_unload_0: Any
    K_toe: Any
    beta: Any
    tension_cutoff: Any
    A: Any
    B_0: Any
    Y_0: Any
    nu_load: Any
    nu_unload: Any
    G_max: Any
    a_e: Any = 0.0
    b_e: Any = 0.0
    e_0: Any = 1.0e6
    rho_0: Any = 2000.0
    region1: bool = True
    region2_type: int = 2
    unload_option: str = "toes"
    reload_option: int = 2
    bulk_modulus_form: str = "one_minus_mu"
    energy: bool = False
    name: str = field(default="", compare=False)

    def replace(self, **changes) -> "HEPParams":
        """Copy with fields changed (dataclasses.replace)."""
        return dataclasses.replace(self, **changes)

    @property
    def mu_1(self):
        """Compression at the end of Region 1, ``P_1/K_0`` (0 when Region 1 is off) [-]."""
        cached = self.__dict__.get("_mu_1_cache")
        if cached is not None:
            return cached
        if self.region1:
            value = np.asarray(self.P_1, float) / np.asarray(self.K_0, float)
        else:
            value = np.zeros_like(np.asarray(self.P_1, float))
        object.__setattr__(self, "_mu_1_cache", value)
        return value

    @property
    def C(self):
        """Constant C of eq. 3.59, ``A - Y_0`` [Pa]."""
        return np.asarray(self.A, float) - np.asarray(self.Y_0, float)

    @property
    def batch_size(self) -> int | None:
        """Common length of array-valued fields, or None when all are scalars."""
        sizes = {np.size(getattr(self, f)) for f in _NUMERIC_FIELDS if np.ndim(getattr(self, f)) > 0}
        if not sizes:
            return None
        if len(sizes) > 1:
            raise ValueError(f"array-valued parameters must share one length, got {sorted(sizes)}")
        return sizes.pop()


_NUMERIC_FIELDS = tuple(f.name for f in dataclasses.fields(HEPParams)
                        if f.name not in ("region1", "region2_type", "unload_option",
                                          "reload_option", "bulk_modulus_form", "energy", "name"))

#: Dissertation (Table 6.1) names -> HEPParams fields.  Table 6.1 labels the maximum yield
#: stress "ASUB1" as well; it is a different constant (A of eq. 3.59) and is called
#: ``ASUB1_YIELD`` here.
SOURCE_NAMES: dict[str, str] = {
    "ASUBC": "K_c", "ASUB0": "K_0", "ASUB1": "K_1", "PSUBC": "P_c", "PSUB1": "P_1",
    "USUBC": "mu_c", "ASUB2": "K_2", "PSUB2": "P_2", "USUB2": "mu_2",
    "VCURL": "nu_load", "SHRMAX": "G_max", "ASUB1_YIELD": "A", "BSUB0": "B_0",
}
#: The nine bulk constants calibrated by SOGA (Table 6.2), in the table's order.
BULK_NAMES = ("ASUBC", "ASUB0", "ASUB1", "PSUBC", "PSUB1", "USUBC", "ASUB2", "PSUB2", "USUB2")
#: The deviatoric constants calibrated by SOGA per confinement and by MOGA (Table 6.3).
DEVIATORIC_NAMES = ("ASUB1_YIELD", "BSUB0", "VCURL", "SHRMAX")

_OPTION_FIELDS = {
    "region1_enabled": ("region1", (True, False)),
    "region2_fit_type": ("region2_type", (1, 2)),
    "unload_option": ("unload_option", ("toes", "fan")),
    "reload_option": ("reload_option", (1, 2)),
    "local_bulk_modulus_form": ("bulk_modulus_form", ("one_minus_mu", "one_plus_mu")),
    "energy_term_enabled": ("energy", (True, False)),
}
_CHOSEN_NOTE = "chosen, not sourced"


def load_params(path: str | Path) -> HEPParams:
    """Read a HEP library file (e.g. ``inputs/hep/dsoil3.yaml``) and convert it to SI once.

    The file has three maps: ``options`` (model switches, each ``{value, note}``),
    ``parameters`` (sourced constants) and ``chosen`` (constants the dissertation does not
    give; each must carry a note containing "chosen, not sourced").  Every constant is
    ``{value, unit, field, ...}`` with ``unit`` one of Mbar, 1/Mbar, MPa, Pa, 1/Pa, -, J/kg,
    kg/m^3.  Raises ValueError for a missing or unknown field, a bad unit, or inconsistent
    constants (see :func:`check_params`).
    """
    path = Path(path)
    with path.open() as fh:
        doc = yaml.safe_load(fh)
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a mapping at top level")
    values: dict[str, Any] = {}
    for section in ("parameters", "chosen"):
        entries = doc.get(section)
        if not isinstance(entries, dict):
            raise ValueError(f"{path}: section {section!r} must be a mapping")
        for key, entry in entries.items():
            if not isinstance(entry, dict) or not {"value", "unit", "field"} <= set(entry):
                raise ValueError(f"{path}: {section}.{key} needs value, unit and field")
            fname = entry["field"]
            if fname not in _NUMERIC_FIELDS:
                raise ValueError(f"{path}: {section}.{key}.field {fname!r} is not one of {_NUMERIC_FIELDS}")
            if section == "chosen" and _CHOSEN_NOTE not in str(entry.get("note", "")):
                raise ValueError(f"{path}: chosen.{key} must carry the note '{_CHOSEN_NOTE}'")
            if fname in values:
                raise ValueError(f"{path}: field {fname!r} given twice")
            values[fname] = to_si(entry["value"], entry["unit"])
    for key, (fname, allowed) in _OPTION_FIELDS.items():
        opt = (doc.get("options") or {}).get(key)
        if opt is None:
            continue
        val = opt["value"] if isinstance(opt, dict) else opt
        if val not in allowed or type(val) is not type(allowed[0]):
            raise ValueError(f"{path}: options.{key} must be one of {allowed}, got {val!r}")
        values[fname] = val
    missing = [f for f in _NUMERIC_FIELDS if f not in values
               and dataclasses.fields(HEPParams)[_NUMERIC_FIELDS.index(f)].default is dataclasses.MISSING]
    if missing:
        raise ValueError(f"{path}: missing constants for fields {missing}")
    params = HEPParams(**values, name=str(doc.get("name", path.stem)))
    check_params(params)
    return params


def save_params(params: HEPParams, path: str | Path, *, name: str | None = None,
                extra: Mapping[str, Any] | None = None) -> Path:
    """Write scalar ``params`` as a library file readable by :func:`load_params` (SI units).

    Constants that are not in Table 6.1 go to ``chosen`` with the "chosen, not sourced" note;
    ``extra`` (e.g. loss, seed, settings) is stored under ``provenance``.
    """
    if params.batch_size is not None:
        raise ValueError("params must be scalar (not a batch) to be saved")
    field_to_source = {v: k for k, v in SOURCE_NAMES.items()}
    units = _field_units()
    doc: dict[str, Any] = {"name": name or params.name or "fit", "options": {}, "parameters": {}, "chosen": {}}
    for key, (fname, _allowed) in _OPTION_FIELDS.items():
        doc["options"][key] = {"value": getattr(params, fname)}
    for fname in _NUMERIC_FIELDS:
        val = float(getattr(params, fname))
        if fname in field_to_source:
            doc["parameters"][field_to_source[fname]] = {"value": val, "unit": units[fname], "field": fname}
        else:
            doc["chosen"][fname] = {"value": val, "unit": units[fname], "field": fname,
                                    "note": f"{_CHOSEN_NOTE} (carried over from the starting library fit)"}
    if extra:
        doc["provenance"] = json_ready(dict(extra))
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        yaml.safe_dump(doc, fh, sort_keys=False)
    return path


def _field_units() -> dict[str, str]:
    u = {f: "Pa" for f in _NUMERIC_FIELDS}
    u.update({"mu_2": "-", "mu_c": "-", "beta": "-", "nu_load": "-", "nu_unload": "-",
              "B_0": "1/Pa", "a_e": "-", "b_e": "-", "e_0": "J/kg", "rho_0": "kg/m^3"})
    return u


def stack_params(base: HEPParams, values: Mapping[str, np.ndarray]) -> HEPParams:
    """Batch of parameter sets: ``base`` with the fields named in ``values`` replaced.

    ``values`` maps Table 6.1 names (ASUBC, ..., BSUB0) or field names to 1-D arrays of one
    common length.
    """
    changes = {}
    for key, arr in values.items():
        fname = SOURCE_NAMES.get(key, key)
        if fname not in _NUMERIC_FIELDS:
            raise ValueError(f"values: {key!r} is not a parameter name")
        changes[fname] = np.asarray(arr, float)
    return base.replace(**changes)


def _f(params: HEPParams, name: str) -> np.ndarray:
    """Field ``name`` as a float array, cached on the (frozen) parameter object: the driver
    reads each constant many times per step, and the conversion is the cost of a small batch."""
    cache = params.__dict__.get("_float_cache")
    if cache is None:
        cache = {}
        object.__setattr__(params, "_float_cache", cache)
    value = cache.get(name)
    if value is None:
        if name in _DERIVED:   # a constant of the kernels, from the fields
            value = cache[name] = _DERIVED[name](params)
        else:
            value = cache[name] = np.asarray(getattr(params, name), dtype=float)
    return value


#: constants the kernels use in this exact form (the same operations as written out inline)
_LOADING_FIELDS = ("K_0", "P_1", "K_1", "mu_2", "P_2", "K_2", "mu_c", "P_c", "K_c", "B_3", "tension_cutoff")
_DERIVED = {
    "-tension_cutoff": lambda p: -_f(p, "tension_cutoff"),
    "2*B_3": lambda p: 2.0 * _f(p, "B_3"),
    # batch shapes of the constants the loading curve and the hydrostatic law read: the
    # shape of their results, whichever branches a call evaluates
    "loading_shape": lambda p: np.broadcast_shapes(*(np.shape(getattr(p, f)) for f in _LOADING_FIELDS)),
    "unloading_shape": lambda p: np.broadcast_shapes(_f(p, "loading_shape"), *(
        np.shape(getattr(p, f)) for f in ("K_unload_0", "K_toe", "beta"))),
}


def region_boundaries(params: HEPParams) -> dict[str, np.ndarray]:
    """Compressions mu1, mu2 (Type 2; equals mu1 for Type 1) and mu_c [-]."""
    mu1 = params.mu_1
    mu2 = _f(params, "mu_2") if params.region2_type == 2 else mu1
    return {"mu_1": mu1, "mu_2": mu2, "mu_c": _f(params, "mu_c")}


def power_segments(params: HEPParams) -> list[dict[str, np.ndarray]]:
    """Power-fit segments of Region 2: start/end points, exponent alpha and K_alpha.

    Type 1: one segment (mu1, P1, K1) -> (mu_c, P_c, K_c), eqs. 3.41-3.42.
    Type 2: (mu1, P1, K1) -> (mu2, P2, K2) and (mu2, P2, K2) -> (mu_c, P_c, K_c), eqs. 3.44-3.47.
    A zero-width segment gets alpha = 1 and K_alpha = 0 (it is never evaluated).
    The result is cached on the (frozen) parameter object; do not mutate its arrays.
    """
    cached = params.__dict__.get("_segments_cache")
    if cached is not None:
        return cached
    mu1 = params.mu_1
    P1, K1 = _f(params, "P_1"), _f(params, "K_1")
    muc, Pc, Kc = _f(params, "mu_c"), _f(params, "P_c"), _f(params, "K_c")
    if params.region2_type == 1:
        pts = [(mu1, P1, K1), (muc, Pc, Kc)]
    elif params.region2_type == 2:
        pts = [(mu1, P1, K1), (_f(params, "mu_2"), _f(params, "P_2"), _f(params, "K_2")), (muc, Pc, Kc)]
    else:
        raise ValueError(f"region2_type must be 1 or 2, got {params.region2_type!r}")
    segs = []
    for (ma, Pa, Ka), (mb, Pb, Kb) in zip(pts[:-1], pts[1:]):
        w = mb - ma
        D = Pb - Pa - Ka * w
        pos = (w > 0) & (D > 0)
        ws = np.where(pos, w, 1.0)
        Ds = np.where(pos, D, 1.0)
        alpha = np.where(pos, ws * (Kb - Ka) / Ds, 1.0)
        with np.errstate(over="ignore", under="ignore", divide="ignore"):
            K_alpha = np.where(pos, Ds / ws ** alpha, 0.0)
        segs.append(dict(mu_a=ma, P_a=Pa, K_a=Ka, mu_b=mb, P_b=Pb, K_b=Kb, w=w, D=D,
                         alpha=alpha, K_alpha=K_alpha, active=pos,
                         # what the evaluation divides by and adds (inactive: x = r = 0 there)
                         w_eval=np.where(pos, w, 1.0), D_eval=np.where(pos, D, 0.0)))
        seg = segs[-1]
        seg["slope_factor"] = seg["alpha"] * seg["D_eval"] / seg["w_eval"]   # alpha D / w of the slope
        seg["alpha_minus_1"] = seg["alpha"] - 1.0
    lo = mu1
    for seg in segs:   # a segment owns lo < mu <= mu_b (lo: the largest end before it)
        seg["lo"] = lo
        lo = np.maximum(lo, seg["mu_b"])
    object.__setattr__(params, "_segments_cache", segs)
    return segs


def constraint_violation(params: HEPParams) -> np.ndarray:
    """Total normalized violation (>= 0; 0 means admissible) of the bulk constants.

    Conditions: positive moduli K0, K1, K2 (Type 2), Kc and P_c; P1 >= 0; B_3 >= 0;
    mu1 <= mu2 <= mu_c, mu1 < mu_c; P1 <= P2 <= P_c; for each power segment of positive width,
    ``D = P_b - P_a - K_a w > 0`` and ``K_b > K_a`` (alpha > 0, increasing curve).  Pressures are
    normalized by |P_c|, moduli by |K_c|, compressions by mu_c.  Shape: scalar or (n,).
    """
    Pc = np.abs(_f(params, "P_c")) + 1e-30
    Kc = np.abs(_f(params, "K_c")) + 1e-30
    muc = np.abs(_f(params, "mu_c")) + 1e-30
    pos = lambda x: np.maximum(x, 0.0)  # noqa: E731
    v = 0.0
    for name in ("K_0", "K_1", "K_c", "P_c") + (("K_2",) if params.region2_type == 2 else ()):
        scale = Pc if name.startswith("P") else Kc
        v = v + pos(-_f(params, name)) / scale + (_f(params, name) == 0)
    v = v + pos(-_f(params, "P_1")) / Pc + pos(-_f(params, "B_3")) / Kc
    if not params.region1:
        v = v + np.abs(_f(params, "P_1")) / Pc
    with np.errstate(divide="ignore", invalid="ignore"):
        b = region_boundaries(params)
    mu1 = np.where(np.isfinite(b["mu_1"]), b["mu_1"], 0.0)
    # 1e-12 relative slack: mu1 = P1/K0 may land one rounding step beyond mu2 or mu_c when a
    # region is meant to have zero width
    slack = 1e-12 * muc
    v = v + pos(mu1 - b["mu_2"] - slack) / muc + pos(b["mu_2"] - b["mu_c"] - slack) / muc
    v = v + pos(mu1 - b["mu_c"] - slack) / muc + pos(-_f(params, "mu_c")) / muc + (_f(params, "mu_c") == 0)
    if params.region2_type == 2:
        v = v + pos(_f(params, "P_1") - _f(params, "P_2")) / Pc + pos(_f(params, "P_2") - _f(params, "P_c")) / Pc
    else:
        v = v + pos(_f(params, "P_1") - _f(params, "P_c")) / Pc
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        segs = power_segments(params)
    for s in segs:
        wide = s["w"] > 1e-12 * muc
        v = v + np.where(wide, pos(-s["D"]) / Pc + (s["D"] == 0) + pos(s["K_a"] - s["K_b"]) / Kc
                         + (s["K_b"] == s["K_a"]), 0.0)
        # a zero-width segment is admissible only without a pressure jump
        v = v + np.where(wide, 0.0, np.abs(s["P_b"] - s["P_a"]) / Pc * (np.abs(s["P_b"] - s["P_a"]) > 1e-12 * Pc))
    for name, lo in (("K_unload_0", 0.0), ("K_toe", 0.0)):
        v = v + pos(lo - _f(params, name)) / Kc + (_f(params, name) == lo)
    v = v + pos(1.0 - _f(params, "beta")) + pos(-_f(params, "tension_cutoff")) / Pc
    v = np.asarray(v, float)
    return np.where(np.isfinite(v), v, np.inf)


def check_params(params: HEPParams) -> None:
    """Raise ValueError naming the constants that make ``params`` inadmissible.

    Checks the bulk conditions of :func:`constraint_violation` plus the deviatoric ones
    (A >= Y_0 >= 0, B_0 <= 0, 0 <= nu < 0.5, G_max > 0) and the energy term (e_0 > 0,
    rho_0 > 0).
    """
    for fname in _NUMERIC_FIELDS:
        if not np.all(np.isfinite(_f(params, fname))):
            raise ValueError(f"params.{fname} must be finite")
    if params.region2_type not in (1, 2):
        raise ValueError(f"params.region2_type must be 1 or 2, got {params.region2_type!r}")
    if params.unload_option not in ("toes", "fan"):
        raise ValueError(f"params.unload_option must be 'toes' or 'fan', got {params.unload_option!r}")
    if params.reload_option not in (1, 2):
        raise ValueError(f"params.reload_option must be 1 or 2, got {params.reload_option!r}")
    if params.bulk_modulus_form not in ("one_minus_mu", "one_plus_mu"):
        raise ValueError("params.bulk_modulus_form must be 'one_minus_mu' or 'one_plus_mu'")
    viol = constraint_violation(params)
    if np.any(viol > 0):
        raise ValueError(
            "inadmissible bulk constants (need K0, K1, K2, Kc, Pc > 0, P1 >= 0, B_3 >= 0, "
            "mu1 <= mu2 <= mu_c, P1 <= P2 <= Pc, each power segment above its starting tangent "
            "with a steeper end slope, no pressure jump at a zero-width segment, K_unload_0 > 0, "
            f"K_toe > 0, beta >= 1, tension_cutoff >= 0); violation = {viol}")
    A, Y0 = _f(params, "A"), _f(params, "Y_0")
    if np.any(Y0 < 0) or np.any(A < Y0):
        raise ValueError("params.A and params.Y_0 must satisfy A >= Y_0 >= 0")
    if np.any(_f(params, "B_0") > 0):
        raise ValueError("params.B_0 must be <= 0 (the yield stress rises with pressure)")
    for nu in ("nu_load", "nu_unload"):
        if np.any(_f(params, nu) < 0) or np.any(_f(params, nu) >= 0.5):
            raise ValueError(f"params.{nu} must lie in [0, 0.5)")
    if np.any(_f(params, "G_max") <= 0):
        raise ValueError("params.G_max must be > 0")
    if np.any(_f(params, "e_0") <= 0) or np.any(_f(params, "rho_0") <= 0):
        raise ValueError("params.e_0 and params.rho_0 must be > 0")


# ----------------------------------------------------------------------------- volumetric law


#: floating-point conditions the model's kernels meet by design (powers of a clipped base,
#: divisions guarded by np.where); entered once per public entry point
_QUIET = dict(divide="ignore", over="ignore", under="ignore", invalid="ignore")


def _segment_eval(seg, mu):
    """Pressure and slope on one power segment, x clipped to [0, w] (run under ``_QUIET``)."""
    w = seg["w_eval"]
    x = np.minimum(np.maximum(mu - seg["mu_a"], 0.0), w)
    r = x / w
    alpha = seg["alpha"]
    D = seg["D_eval"]
    P = seg["P_a"] + seg["K_a"] * x + D * r ** alpha
    # slope floor: for alpha < 1 the slope is unbounded at x = 0; evaluating at
    # r >= 1e-12 keeps it finite (it only enters G, capped by G_max, and K_t)
    rs = np.maximum(r, 1e-12)
    dP = seg["K_a"] + seg["slope_factor"] * rs ** seg["alpha_minus_1"]
    dP = np.where(seg["active"], dP, seg["K_a"])
    return P, dP


def loading_pressure(params: HEPParams, mu) -> tuple[np.ndarray, np.ndarray]:
    """Virgin loading curve P_l(mu) [Pa] and its slope dP_l/dmu [Pa] (eqs. 3.39-3.48).

    ``mu`` broadcasts against the parameter batch.  For mu < 0 the Region 1 line continues
    into tension down to ``-tension_cutoff``.
    """
    with np.errstate(**_QUIET):
        return _loading_pressure(params, np.asarray(mu, float))


def _loading_pressure(params: HEPParams, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    K0 = _f(params, "K_0")
    muc, Pc, Kc, B3 = _f(params, "mu_c"), _f(params, "P_c"), _f(params, "K_c"), _f(params, "B_3")
    minus_T = _f(params, "-tension_cutoff")
    segs = power_segments(params)
    # Region 1 (and tension)
    K0_mu = K0 * mu
    P = np.maximum(K0_mu, minus_T) + 0.0
    dP = np.where((K0_mu > minus_T) | (mu >= 0), K0 * np.ones_like(mu), 0.0)
    # a branch no member is on is skipped (np.where would keep P and dP as they are)
    for seg in segs:
        inside = (mu > seg["lo"]) & (mu <= seg["mu_b"])
        if inside.any():
            Ps, dPs = _segment_eval(seg, mu)
            P = np.where(inside, Ps, P)
            dP = np.where(inside, dPs, dP)
    r3 = mu > muc
    if r3.any():
        x3 = np.maximum(mu - muc, 0.0)
        P = np.where(r3, Pc + Kc * x3 + B3 * x3 * x3, P)
        dP = np.where(r3, Kc + _f(params, "2*B_3") * x3, dP)
    shape = np.broadcast_shapes(mu.shape, _f(params, "loading_shape"))
    if P.shape != shape or dP.shape != shape:   # a skipped branch held the batch axis
        P, dP = np.broadcast_to(P, shape).copy(), np.broadcast_to(dP, shape).copy()
    return P, dP


def unloading_curve(params: HEPParams, mu_max) -> dict[str, np.ndarray]:
    """Constants of the unloading curve from ``mu_max`` (eqs. 3.50-3.52, 3.56-3.58).

    Returns ``mu_ref`` (mu_max, or mu_c after full compaction), ``P_ref``, ``K_virgin``
    (dP_l/dmu at mu_ref), ``K_t`` (initial unloading slope, >= K_virgin), ``K_s`` (slope at
    zero pressure), ``beta`` (1 for fans), ``d = mu_ref - mu_s`` and ``mu_s`` (zero-pressure
    intercept), ``K_beta = (P_ref - K_s d)/d^beta``.
    """
    with np.errstate(**_QUIET):
        return _unloading_curve(params, np.asarray(mu_max, float))


def _unloading_curve(params: HEPParams, mu_max: np.ndarray) -> dict[str, np.ndarray]:
    muc, Kc = _f(params, "mu_c"), _f(params, "K_c")
    mu_ref = np.minimum(mu_max, muc)
    P_ref, K_v = _loading_pressure(params, mu_ref)
    Ku0 = _f(params, "K_unload_0")
    K_t = np.maximum(Ku0 + (Kc - Ku0) * np.minimum(np.maximum(mu_ref / muc, 0.0), 1.0), K_v)
    if params.unload_option == "fan":
        K_s = K_t
        beta = np.ones_like(K_t)
    else:
        K_s = np.minimum(_f(params, "K_toe"), K_t)
        beta = _f(params, "beta") * np.ones_like(K_t)
    Pp = np.maximum(P_ref, 0.0)
    d = beta * Pp / (K_t + (beta - 1.0) * K_s)
    K_beta = np.where(d > 0, (Pp - K_s * d) / d ** beta, 0.0)
    u = dict(mu_ref=mu_ref, P_ref=P_ref, K_virgin=K_v, K_t=K_t, K_s=K_s, beta=beta, d=d,
             mu_s=mu_ref - d, K_beta=K_beta)
    # what every evaluation on this curve needs (_unload_eval), and the state flags of mu_max
    # (_hydrostatic_pressure)
    ds = np.where(d > 0, d, 1.0)
    c = Pp - K_s * d   # = K_beta d^beta, >= 0
    u.update(_ds=ds, _c=c, _slope_factor=beta * c / ds, _beta_minus_1=beta - 1.0, _positive=d > 0,
             _region1_state=mu_max <= params.mu_1, _compacted=mu_max >= muc)
    return u


def _unload_eval(params, u, mu):
    """Pressure and slope on the unloading curve ``u`` at ``mu`` (with tension cutoff; run
    under ``_QUIET``)."""
    x = mu - u["mu_s"]
    xc = np.minimum(np.maximum(x, 0.0), u["d"])
    r = xc / u["_ds"]
    P = u["K_s"] * xc + u["_c"] * r ** u["beta"]
    dP = u["K_s"] + u["_slope_factor"] * r ** u["_beta_minus_1"]
    P = np.where(u["_positive"], P, 0.0)
    # below the intercept: toe slope into tension, then the cutoff
    below = x < 0
    if below.any():
        minus_T = _f(params, "-tension_cutoff")
        Pt = u["K_s"] * x
        P = np.where(below, np.maximum(Pt, minus_T), P)
        dP = np.where(below, np.where(Pt > minus_T, u["K_s"], 0.0), dP)
    return P, dP


def hydrostatic_pressure(params: HEPParams, mu, mu_max, mu_min) -> tuple[np.ndarray, np.ndarray]:
    """Energy-independent pressure P_h [Pa] and the slope dP/dmu [Pa] of the current branch.

    ``mu`` is the current compression, ``mu_max`` the largest compression reached so far
    (including the current one), ``mu_min`` the smallest compression reached since ``mu_max``
    was set (including the current one); all broadcast against each other and the batch.
    """
    with np.errstate(**_QUIET):
        return _hydrostatic_pressure(params, np.asarray(mu, float), np.asarray(mu_max, float),
                                     np.asarray(mu_min, float))


def _hydrostatic_pressure(params, mu, mu_max, mu_min, u=None):
    """:func:`hydrostatic_pressure` (run under ``_QUIET``); ``u``: the unloading curve of
    ``mu_max`` when the caller has it already (:func:`unloading_curve`).  Where mu >= mu_max
    (virgin) the result is the loading curve whatever ``u`` holds, so a caller may pass the
    curve of an older mu_max for members that have become virgin since."""
    Pl, dPl = _loading_pressure(params, mu)
    virgin = mu >= mu_max
    if virgin.all() and Pl.shape == np.broadcast_shapes(virgin.shape, np.shape(mu_min), _f(params, "unloading_shape")):
        return Pl, dPl   # every member on its loading curve (what the final np.where gives)
    if u is None:
        u = _unloading_curve(params, mu_max)
    # the flags of u's mu_max: they differ from those of mu_max only where the member is
    # virgin, and there the loading curve is the answer
    region1_state, compacted = u["_region1_state"], u["_compacted"]
    Pu, dPu = _unload_eval(params, u, mu)
    P, dP = Pu, dPu
    if params.reload_option == 2:
        Pmin, _ = _unload_eval(params, u, mu_min)
        span = u["mu_ref"] - mu_min
        spans = np.where(span > 0, span, 1.0)
        Kr = (u["P_ref"] - Pmin) / spans
        on_chord = (mu > mu_min) & (span > 0) & ~compacted
        P = np.where(on_chord, Pmin + Kr * (mu - mu_min), P)
        dP = np.where(on_chord, Kr, dP)
    if region1_state.any():
        K0 = _f(params, "K_0")
        minus_T = _f(params, "-tension_cutoff")
        K0_mu = K0 * mu
        P = np.where(region1_state, np.maximum(K0_mu, minus_T), P)
        dP = np.where(region1_state, np.where(K0_mu > minus_T, K0, 0.0), dP)
    loading_curve = virgin | (compacted & (mu >= _f(params, "mu_c")))
    P = np.where(loading_curve, Pl, P)
    dP = np.where(loading_curve, dPl, dP)
    return P, dP


def compression_history(mu, mu_max0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Running ``mu_max`` and ``mu_min`` along a strain-driven compression sequence.

    ``mu`` : (T,) compressions in path order.  ``mu_max0`` : largest compression before the
    path (0 for a virgin element).  Returns two (T,) arrays as :func:`hydrostatic_pressure`
    expects them.  A point is virgin when ``mu >= mu_max`` of the previous point; ``mu_min``
    restarts at every virgin point.
    """
    mu = np.asarray(mu, float)
    if mu.ndim != 1:
        raise ValueError(f"mu must be 1-D, got shape {mu.shape}")
    if not np.all(np.isfinite(mu)):
        raise ValueError("mu must be finite")
    mu_max = np.maximum.accumulate(np.maximum(mu, mu_max0))
    prev = np.concatenate(([mu_max0], mu_max[:-1]))
    virgin = mu >= prev
    mu_min = mu.copy()
    # runs of non-virgin points: running minimum inside each run, seeded by mu_max of the run
    idx = np.flatnonzero(~virgin)
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 1) + 1
        for run in np.split(idx, breaks):
            seed = prev[run[0]]
            mu_min[run] = np.minimum.accumulate(np.minimum(mu[run], seed))
    return mu_max, mu_min


def energy_pressure(params: HEPParams, e, mu) -> np.ndarray:
    """Energy-dependent pressure P_e = (a + S) rho e, S = b/(e/(e0 eta^2) + 1) [Pa] (eqs. 3.36-3.37).

    ``e`` specific internal energy [J/kg], ``mu`` compression; eta = rho/rho0 = 1 + mu.
    Returns zeros when the energy term is off.
    """
    e = np.asarray(e, float)
    mu = np.asarray(mu, float)
    if not params.energy:
        return np.zeros(np.broadcast_shapes(e.shape, mu.shape, np.shape(params.K_0)))
    eta = 1.0 + mu
    rho = _f(params, "rho_0") * eta
    S = _f(params, "b_e") / (e / (_f(params, "e_0") * eta * eta) + 1.0)
    return (_f(params, "a_e") + S) * rho * e


def invert_loading(params: HEPParams, pressure, n_iter: int = 200) -> np.ndarray:
    """Compression mu on the virgin loading curve at ``pressure`` [Pa] (>= 0), by bisection.

    Bisection to machine precision (the curve is continuous and strictly increasing for
    admissible constants); broadcasts against the batch.
    """
    p = np.asarray(pressure, float)
    if np.any(~np.isfinite(p)) or np.any(p < 0):
        raise ValueError("pressure must be finite and >= 0")
    muc, Pc, Kc = _f(params, "mu_c"), _f(params, "P_c"), _f(params, "K_c")
    lo = np.zeros(np.broadcast_shapes(p.shape, muc.shape))
    # on Region 3, P_l >= Pc + Kc (mu - mu_c), so this bracket contains the root
    hi = muc + np.maximum(p - Pc, 0.0) / Kc + 1e-9 + lo
    eps4 = 4 * np.finfo(float).eps
    with np.errstate(**_QUIET):
        for _ in range(n_iter):
            mid = 0.5 * (lo + hi)
            Pm, _ = _loading_pressure(params, mid)
            below = Pm < p
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
            if np.all(hi - lo <= eps4 * np.maximum(hi, 1e-300)):
                break
    return 0.5 * (lo + hi)


def _invert_unloading(params, mu_max, pressure, n_iter=200):
    """Compression on the unloading curve from mu_max where P_u = pressure (bisection)."""
    mu_max = np.asarray(mu_max, float)
    with np.errstate(**_QUIET):
        u = _unloading_curve(params, mu_max)
        lo = u["mu_s"] + 0.0
        hi = mu_max + 0.0 * lo
        for _ in range(n_iter):
            mid = 0.5 * (lo + hi)
            Pm, _ = _hydrostatic_pressure(params, mid, mu_max, mid, u)
            below = Pm < pressure
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


# ----------------------------------------------------------------------------- deviatoric law


def yield_stress(params: HEPParams, p) -> np.ndarray:
    """Failure surface Y(p) = max(A - C exp(B0 p), 0) [Pa] (eq. 3.59), C = A - Y_0."""
    p = np.asarray(p, float)
    # Y = 0 long before exp(80); the clip keeps C exp() finite for any pressure
    arg = np.minimum(np.maximum(_f(params, "B_0") * p, -745.0), 80.0)
    return np.maximum(_f(params, "A") - params.C * np.exp(arg), 0.0)


def shear_modulus(params: HEPParams, dP_dmu, mu, loading) -> np.ndarray:
    """G = min(1.5 B (1-2nu)/(1+nu), G_max) [Pa] (eqs. 3.61-3.62), clipped at 0.

    ``dP_dmu`` slope of the current pressure branch [Pa]; ``loading`` bool (nu_load when
    True, nu_unload otherwise).
    """
    mu = np.asarray(mu, float)
    factor = (1.0 - mu) if params.bulk_modulus_form == "one_minus_mu" else (1.0 + mu)
    B = np.maximum(factor * np.asarray(dP_dmu, float), 0.0)
    nu = np.where(loading, _f(params, "nu_load"), _f(params, "nu_unload"))
    return np.minimum(1.5 * B * (1.0 - 2.0 * nu) / (1.0 + nu), _f(params, "G_max"))


# ----------------------------------------------------------------------------- driver


@dataclass
class LoadPath:
    """Homogeneous principal-axis loading path of a single element.

    ``strain_controlled`` : (T, 3) bool, True where the principal stretch is prescribed.
    ``stretch`` : (T, 3) prescribed principal stretches lambda_i = L_i/L_i0 [-] (ignored where
    stress-controlled; may be NaN there).
    ``stress`` : (T, 3) prescribed principal stresses [Pa], compression positive (ignored
    where strain-controlled).
    ``reference_index`` : step whose state is the origin of ``axial_strain`` and
    ``relative_volumetric_strain`` in the output (e.g. the end of confinement for CTC).
    ``stretch`` may be batched (T, 3, n) when it depends on batched parameters.
    """

    strain_controlled: np.ndarray
    stretch: np.ndarray
    stress: np.ndarray
    reference_index: int = 0
    label: str = ""

    def __post_init__(self):
        self.strain_controlled = np.asarray(self.strain_controlled, bool)
        self.stretch = np.asarray(self.stretch, float)
        self.stress = np.asarray(self.stress, float)
        T = self.strain_controlled.shape[0]
        if self.strain_controlled.shape != (T, 3):
            raise ValueError(f"strain_controlled must have shape (T, 3), got {self.strain_controlled.shape}")
        if self.stretch.shape[:2] != (T, 3) or self.stress.shape[:2] != (T, 3):
            raise ValueError("stretch and stress must have shape (T, 3) or (T, 3, n) like strain_controlled")
        if T < 1:
            raise ValueError("a path needs at least one step")
        if not 0 <= self.reference_index < T:
            raise ValueError(f"reference_index must lie in [0, {T}), got {self.reference_index}")

    @property
    def is_isotropic_strain(self) -> bool:
        """All axes strain-controlled with equal stretches at every step."""
        s = self.stretch
        return bool(self.strain_controlled.all() and np.all(s[:, 0] == s[:, 1]) and np.all(s[:, 0] == s[:, 2]))


def isotropic_path(params: HEPParams, cycle_pressures_Pa=(5e6, 20e6, 50e6, 100e6, 200e6, 400e6),
                   final_pressure_Pa: float | None = None, unload_fraction: float = 0.0,
                   points_per_leg: int = 60) -> LoadPath:
    """Isotropic compression with an unload-reload cycle at each of ``cycle_pressures_Pa``.

    Loads on the virgin curve to each cycle pressure, unloads to ``unload_fraction`` times it
    (0 = to zero pressure), reloads to the same compression, then continues; ends at
    ``final_pressure_Pa`` (default: the last cycle pressure, after its cycle).  Strain-driven:
    the compressions come from inverting the curves of ``params`` (scalar params only).
    """
    if params.batch_size is not None:
        raise ValueError("params must be scalar to build a path")
    cp = np.asarray(cycle_pressures_Pa, float)
    if cp.ndim != 1 or np.any(~np.isfinite(cp)) or np.any(cp <= 0) or np.any(np.diff(cp) <= 0):
        raise ValueError("cycle_pressures_Pa must be a 1-D increasing sequence of positive pressures")
    if not 0.0 <= unload_fraction < 1.0:
        raise ValueError(f"unload_fraction must lie in [0, 1), got {unload_fraction}")
    if points_per_leg < 2:
        raise ValueError(f"points_per_leg must be >= 2, got {points_per_leg}")
    final = cp[-1] if final_pressure_Pa is None else float(final_pressure_Pa)
    if not np.isfinite(final) or final < cp[-1]:
        raise ValueError("final_pressure_Pa must be >= the last cycle pressure")
    mus = [np.zeros(1)]
    cur = 0.0
    for P_i in cp:
        m_i = float(invert_loading(params, P_i))
        m_lo = float(_invert_unloading(params, m_i, unload_fraction * P_i))
        mus += [np.linspace(cur, m_i, points_per_leg)[1:], np.linspace(m_i, m_lo, points_per_leg)[1:],
                np.linspace(m_lo, m_i, points_per_leg)[1:]]
        cur = m_i
    if final > cp[-1]:
        mus.append(np.linspace(cur, float(invert_loading(params, final)), points_per_leg)[1:])
    mu = np.concatenate(mus)
    lam = (1.0 + mu) ** (-1.0 / 3.0)
    T = mu.size
    return LoadPath(np.ones((T, 3), bool), np.repeat(lam[:, None], 3, axis=1), np.zeros((T, 3)),
                    label="isotropic")


def ctc_path(params: HEPParams, confinement_Pa: float, axial_strain, confine_points: int = 20) -> LoadPath:
    """Conventional triaxial compression: isotropic confinement, then axial loading.

    Stage 1 (``confine_points`` steps): isotropic strain to the virgin compression at
    ``confinement_Pa``.  Stage 2: axial stretch ``lambda_a = lambda_conf (1 - eps_a)`` for each
    value of ``axial_strain`` (engineering, compression positive, from the start of axial
    loading; increasing, first value 0 allowed), lateral stresses held at ``confinement_Pa``.
    ``reference_index`` marks the end of confinement.  Batched params give a batched path.
    """
    if not np.isfinite(confinement_Pa) or confinement_Pa <= 0:
        raise ValueError(f"confinement_Pa must be > 0, got {confinement_Pa}")
    ea = np.asarray(axial_strain, float)
    if ea.ndim != 1 or ea.size < 1 or np.any(~np.isfinite(ea)) or np.any(ea < 0) or np.any(ea >= 1):
        raise ValueError("axial_strain must be a non-empty 1-D array with values in [0, 1)")
    if confine_points < 1:
        raise ValueError(f"confine_points must be >= 1, got {confine_points}")
    mu_c0 = invert_loading(params, confinement_Pa)
    frac = np.linspace(0.0, 1.0, confine_points + 1)[1:]
    shape_b = np.shape(mu_c0)
    mu1 = frac.reshape((-1,) + (1,) * len(shape_b)) * mu_c0
    lam_conf = (1.0 + mu1) ** (-1.0 / 3.0)                      # (Tc, [n])
    lam_end = lam_conf[-1]
    lam_ax = (1.0 - ea).reshape((-1,) + (1,) * len(shape_b)) * lam_end   # (Ta, [n])
    Tc, Ta = confine_points, ea.size
    stretch = np.empty((Tc + Ta, 3) + shape_b)
    stretch[:Tc] = lam_conf[:, None]
    stretch[Tc:, 0] = lam_ax
    stretch[Tc:, 1:] = lam_end  # initial guess only (stress-controlled)
    ctrl = np.ones((Tc + Ta, 3), bool)
    ctrl[Tc:, 1:] = False
    stress = np.zeros((Tc + Ta, 3))
    stress[Tc:, 1:] = confinement_Pa
    return LoadPath(ctrl, stretch, stress, reference_index=Tc - 1, label=f"ctc_{confinement_Pa:g}Pa")


def repeat_batch(params: HEPParams, reps: int) -> HEPParams:
    """The batch ``params`` (n members) repeated ``reps`` times: n * reps members, member
    i * n + j equal to member j (scalar fields stay scalar)."""
    if params.batch_size is None:
        raise ValueError("repeat_batch needs batched params")
    changes = {f: np.tile(np.asarray(getattr(params, f), float), reps) for f in _NUMERIC_FIELDS
               if np.ndim(getattr(params, f)) > 0}
    return params.replace(**changes)


def stack_paths(paths: list[LoadPath], batch_size: int) -> LoadPath:
    """Paths of one length and control pattern, each for a batch of ``batch_size`` members
    (stretch (T, 3) or (T, 3, batch_size)), as one path for the batch of len(paths) *
    batch_size (:func:`repeat_batch` of the parameters)."""
    return stack_blocks(paths, [int(batch_size)] * len(paths))


def stack_blocks(paths: list[LoadPath], sizes: list[int]) -> LoadPath:
    """Paths of one length and control pattern, path j for a batch of sizes[j] members
    (stretch (T, 3) or (T, 3, sizes[j])), as one path for the batch of sum(sizes) members
    (the parameter batches concatenated in the same order): stretches and stress targets side
    by side along the batch axis, (T, 3, sum(sizes))."""
    first = paths[0]
    T = first.strain_controlled.shape[0]
    if len(sizes) != len(paths) or any(not np.array_equal(p.strain_controlled, first.strain_controlled)
                                       or p.reference_index != first.reference_index for p in paths):
        raise ValueError("stack_blocks: the paths need one length, control pattern and reference index, "
                         "and one size each")

    def wide(a, n):
        return np.broadcast_to(a if a.ndim == 3 else a[:, :, None], (T, 3, n))
    return LoadPath(first.strain_controlled, np.concatenate([wide(p.stretch, n) for p, n in zip(paths, sizes)], axis=2),
                    np.concatenate([wide(p.stress, n) for p, n in zip(paths, sizes)], axis=2),
                    reference_index=first.reference_index, label="+".join(p.label for p in paths))


def compression_from_reference(params: HEPParams, mu, reference_pressure_Pa: float) -> np.ndarray:
    """Compressions relative to rho0 from compressions relative to a confined reference state.

    ``mu`` : (T,) compressions rho/rho_ref - 1 measured from a state on the virgin loading
    curve at ``reference_pressure_Pa`` [Pa] (a DEM realization confined at sigma_c: its
    unconfined density is not known, the confined one is).  Densities compose,
    rho/rho0 = (rho/rho_ref)(rho_ref/rho0), so mu_total = (1 + mu_ref)(1 + mu) - 1 with
    mu_ref the virgin compression of ``params`` at the reference pressure.  Returns (T,) for
    scalar params, (T, n) for a batch of n (mu_ref differs per member).
    """
    mu = np.asarray(mu, float)
    p_ref = float(reference_pressure_Pa)
    if not np.isfinite(p_ref) or p_ref < 0:
        raise ValueError(f"reference_pressure_Pa must be finite and >= 0, got {reference_pressure_Pa!r}")
    return _compose_compression(params, invert_loading(params, p_ref), mu)


def _compose_compression(params: HEPParams, mu_ref, mu: np.ndarray) -> np.ndarray:
    """(1 + mu_ref)(1 + mu) - 1: (T,) or (T, n) (see :func:`compression_from_reference`)."""
    if params.batch_size is not None:
        return (1.0 + mu_ref[None, :]) * (1.0 + mu[:, None]) - 1.0
    return (1.0 + float(mu_ref)) * (1.0 + mu) - 1.0


def isotropic_response(params: HEPParams, mu, mu_max0: float = 0.0,
                       reference_pressure_Pa: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Pressure [Pa] and branch slope [Pa] along a strain-driven compression sequence.

    ``mu`` : (T,) compressions in path order (the same for every member of a batch), relative
    to rho0, or, with ``reference_pressure_Pa`` > 0, relative to the state on the virgin
    loading curve at that pressure (:func:`compression_from_reference`; the element has been
    loaded to that state, so ``mu_max0`` counts from it as well).
    Returns (T,) arrays for scalar params, (T, n) for a batch of n.  Fully vectorized; the
    energy term (when on) is integrated explicitly along the sequence (from rho0, through
    the virgin loading up to the reference state when there is one).
    """
    mu = np.asarray(mu, float)
    rel_max, rel_min = compression_history(mu, mu_max0)
    b = params.batch_size
    if reference_pressure_Pa:
        # the map from the reference measure to rho0's is increasing, so running maxima and
        # minima map onto running maxima and minima
        # (one inversion of the loading curve serves the three)
        p_ref = float(reference_pressure_Pa)
        if not np.isfinite(p_ref) or p_ref < 0:
            raise ValueError(f"reference_pressure_Pa must be finite and >= 0, got {reference_pressure_Pa!r}")
        mu_ref = invert_loading(params, p_ref)
        mu_, mmax, mmin = (_compose_compression(params, mu_ref, m) for m in (mu, rel_max, rel_min))
    elif b is not None:
        mu_, mmax, mmin = mu[:, None], rel_max[:, None], rel_min[:, None]
    else:
        mu_, mmax, mmin = mu, rel_max, rel_min
    P, dP = hydrostatic_pressure(params, mu_, mmax, mmin)
    if params.energy:
        e = np.zeros(np.shape(P)[1:])
        if reference_pressure_Pa:
            # internal energy gathered on the virgin loading from rho0 to the reference state
            prefix = np.linspace(0.0, 1.0, 201).reshape((-1,) + (1,) * np.ndim(mu_ref)) * mu_ref
            P_pre, _ = hydrostatic_pressure(params, prefix, prefix, prefix)
            e = _integrate_energy(params, prefix, P_pre.copy(), e)[1]
        P = P.copy()
        P, _ = _integrate_energy(params, mu_, P, e, first=True)
    return P, dP


def _integrate_energy(params: HEPParams, mu, P, e, first: bool = False):
    """Add the energy pressure along a compression sequence in place (explicit: de = -P dv
    with the previous step's pressure, v = 1/(rho0 (1 + mu))).  ``mu``, ``P`` : (T[, n]);
    ``e`` : internal energy per unit mass before the first point.  With ``first`` the first
    point gets the energy pressure of ``e`` as well.  Returns (P, e at the last point)."""
    if first:
        P[0] = P[0] + energy_pressure(params, e, mu[0])
    for k in range(1, mu.shape[0]):
        dv = (1.0 / (1.0 + mu[k]) - 1.0 / (1.0 + mu[k - 1])) / _f(params, "rho_0")
        e = e - P[k - 1] * dv
        P[k] = P[k] + energy_pressure(params, e, mu[k])
    return P, e


def _step_constants(params, s_old, mu_max_old, G_l, G_u) -> dict:
    """What :func:`_principal_update` computes from the state at the start of a step alone:
    the unloading curve of mu_max_old, the virgin threshold, |s_old|^2, 2 G_l and 2 G_u.  The
    stress solve of a step tries many stretches from one start state; these are made once."""
    return {"unload": _unloading_curve(params, mu_max_old),
            "virgin_from": mu_max_old - 1e-12 * np.maximum(np.abs(mu_max_old), 1e-3),
            "s_old_squared": (s_old * s_old).sum(axis=0), "2G_l": 2.0 * G_l, "2G_u": 2.0 * G_u}


def _principal_update(params, lam_old, lam_new, s_old, mu_max_old, mu_min_old, e_old, G_l, G_u, step=None):
    """One hypoelastic-plastic step in principal axes; arrays (3, n) and (n,) (run under
    ``_QUIET``).

    ``G_l``/``G_u``: loading/unloading shear moduli of the state at the start of the step
    (explicit in G, as hydrocodes update it), which keeps the stress continuous in the
    strain increment where dP/dmu jumps (mu1, virgin/unloading switch).  ``step``: the
    :func:`_step_constants` of (s_old, mu_max_old, G_l, G_u) when the caller has them (the
    same numbers either way).
    """
    if step is None:
        step = _step_constants(params, s_old, mu_max_old, G_l, G_u)
    J = lam_new[0] * lam_new[1] * lam_new[2]
    mu = 1.0 / J - 1.0
    deps = -np.log(lam_new / lam_old)                 # compressive log-strain increments
    dev = deps - deps.sum(axis=0) / 3.0
    # a compression equal to mu_max up to round-off (isochoric steps) stays on the virgin
    # branch, so the branch slope, and with it G, does not flip on rounding noise
    virgin = mu >= step["virgin_from"]
    mu_max_eval = np.where(virgin, mu, mu_max_old)
    mu_max = np.maximum(mu_max_old, mu)
    mu_min = np.where(virgin, mu, np.minimum(mu_min_old, mu))
    # mu_max_eval is mu_max_old where the member is not virgin and the loading curve wins
    # where it is, so the curve of mu_max_old serves every member
    P, dP = _hydrostatic_pressure(params, mu, mu_max_eval, mu_min, step["unload"])
    e = e_old
    if params.energy:
        # sigma_i deps_i per unit current volume, with the energy pressure of e_old
        s_work = (P + energy_pressure(params, e_old, mu) + s_old) * deps
        e = e_old + s_work.sum(axis=0) / (_f(params, "rho_0") * (1.0 + mu))
        P = P + energy_pressure(params, e, mu)
    # loading when the loading-modulus trial deviator is not smaller than the current one
    # (q grows); round-off deviators of isotropic states thus stay on the loading branch
    s_l = s_old + step["2G_l"] * dev
    loading = (s_l * s_l).sum(axis=0) >= step["s_old_squared"]
    s_tr = s_old + np.where(loading, step["2G_l"], step["2G_u"]) * dev
    q_tr = np.sqrt(1.5 * (s_tr * s_tr).sum(axis=0))
    Y = yield_stress(params, P)
    scale = np.where(q_tr > Y, Y / np.where(q_tr > 0, q_tr, 1.0), 1.0)
    s = s_tr * scale
    s = s - s.sum(axis=0) / 3.0                       # keep the deviator traceless
    return s, P, mu, mu_max, mu_min, e, dP


def single_element(params: HEPParams, path: LoadPath, *, tol_Pa: float = 1e-3,
                   max_iter: int = 30) -> dict[str, np.ndarray]:
    """Drive one homogeneous stress point (element) along ``path``.

    ``path.stress`` may be (T, 3, n): a stress target per member (e.g. several CTC
    confinements driven as one batch, :func:`stack_paths`); each member's result is the one
    it gets alone (the stress solve iterates every member on its own values).

    Strain-controlled axes follow the prescribed stretch; stress-controlled axes are solved
    by Newton iterations (finite-difference slope on ln lambda) so that their principal
    stress matches the target within ``tol_Pa`` [Pa]; stress-controlled axes with equal
    targets are driven together (one unknown), as in CTC.  Isotropic strain paths take a fully
    vectorized branch.

    Returns a dict of arrays, shape (T,) or (T, n) for a batch (axis quantities (T, 3[, n])):
    ``stretch``, ``strain`` (compressive log strain), ``stress`` [Pa], ``p`` [Pa], ``q`` [Pa],
    ``mu``, ``volumetric_strain`` (1 - J), ``relative_volumetric_strain`` (1 - J/J_ref),
    ``axial_strain`` (1 - lambda_1/lambda_1,ref), ``yield_stress`` [Pa], ``mu_max``,
    ``converged`` (bool per step; False where the stress target was not met).
    """
    with np.errstate(**_QUIET):
        return _single_element(params, path, tol_Pa, max_iter)


def _single_element(params: HEPParams, path: LoadPath, tol_Pa: float, max_iter: int) -> dict[str, np.ndarray]:
    n = params.batch_size
    nb = 1 if n is None else n
    T = path.strain_controlled.shape[0]
    target_lam = path.stretch
    if target_lam.ndim == 2:
        target_lam = np.repeat(target_lam[:, :, None], nb, axis=2)
    elif target_lam.shape[2] != nb:
        raise ValueError(f"path.stretch batch size {target_lam.shape[2]} does not match params ({nb})")
    if path.is_isotropic_strain and (path.stretch.ndim == 2):
        lam = path.stretch[:, 0]
        mu = lam ** -3.0 - 1.0
        P, _ = isotropic_response(params, mu)
        P = P.reshape(T, nb)
        mu_max, _ = compression_history(mu)
        stretch = np.repeat(target_lam[:, :1], 3, axis=1)
        out = dict(stretch=stretch, stress=np.repeat(P[:, None, :], 3, axis=1), p=P,
                   q=np.zeros((T, nb)), mu=np.repeat(mu[:, None], nb, 1),
                   mu_max=np.repeat(mu_max[:, None], nb, 1), converged=np.ones((T, nb), bool))
        return _finish(params, path, out, n)

    lam = np.ones((3, nb))
    s = np.zeros((3, nb))
    mu_max = np.zeros(nb)
    mu_min = np.zeros(nb)
    e = np.zeros(nb)
    stretch = np.empty((T, 3, nb))
    stress = np.empty((T, 3, nb))
    p_out = np.empty((T, nb))
    mu_out = np.empty((T, nb))
    mm_out = np.empty((T, nb))
    conv = np.ones((T, nb), bool)
    prev_dln = np.zeros((3, nb))
    _, dP0 = _loading_pressure(params, np.zeros(nb))
    G_l = shear_modulus(params, dP0, 0.0, True)
    G_u = shear_modulus(params, dP0, 0.0, False)
    for k in range(T):
        ctrl = path.strain_controlled[k]
        lam_new = target_lam[k].copy()
        # what the start state of the step fixes, shared by the trial stretches of its solve
        step = _step_constants(params, s, mu_max, G_l, G_u)
        free = np.flatnonzero(~ctrl)
        if free.size:
            # group stress-controlled axes with equal targets and equal current state
            groups: list[list[int]] = []
            for i in free:
                for g in groups:
                    j = g[0]
                    if (np.array_equal(path.stress[k, i], path.stress[k, j]) and np.array_equal(lam[i], lam[j])
                            and np.array_equal(s[i], s[j])):
                        g.append(i)
                        break
                else:
                    groups.append([i])
            target = np.abs(path.stress[k, [g[0] for g in groups]])       # (m,) or (m, n)
            tol = tol_Pa + 1e-10 * (target[:, None] if target.ndim == 1 else target)

            def residual(xv):
                ln = lam_new.copy()
                for gi, g in enumerate(groups):
                    ln[g] = np.exp(xv[gi])
                st = _principal_update(params, lam, ln, s, mu_max, mu_min, e, G_l, G_u, step)
                sig = st[1] + st[0]
                r = np.stack([sig[g[0]] - path.stress[k, g[0]] for g in groups])
                return r, ln, st

            # predictor: repeat the previous log-stretch increment of each free axis
            x = np.stack([np.log(lam[g[0]]) + prev_dln[g[0]] for g in groups])   # (m, n)
            if len(groups) == 1:
                x, ok = _solve_monotone(residual, x, tol, max_iter)
            else:
                x, ok = _solve_newton(residual, x, tol, max_iter, nb)
            r, ln, st = residual(x)
            conv[k] = ok & np.all(np.abs(r) <= tol, axis=0)
            lam_new = ln
        else:
            st = _principal_update(params, lam, lam_new, s, mu_max, mu_min, e, G_l, G_u, step)
        s, P, mu, mu_max, mu_min, e, dP = st
        G_l = shear_modulus(params, dP, mu, True)
        G_u = shear_modulus(params, dP, mu, False)
        prev_dln = np.log(lam_new / lam)
        lam = lam_new
        stretch[k] = lam
        stress[k] = P + s
        p_out[k] = P
        mu_out[k] = mu
        mm_out[k] = mu_max
    q = np.sqrt(1.5 * ((stress - stress.mean(axis=1, keepdims=True)) ** 2).sum(axis=1))
    out = dict(stretch=stretch, stress=stress, p=stress.mean(axis=1), q=q, mu=mu_out,
               mu_max=mm_out, converged=conv)
    return _finish(params, path, out, n)



def _solve_monotone(residual, x, tol, max_iter):
    """Bracketing (Illinois regula falsi) root of a residual decreasing in x; x (1, n).

    The lateral stress falls as the lateral stretch grows, so r(x) is monotone; bracketing
    is robust at the kinks of the pressure law (virgin/unloading switch) where Newton cycles.
    """
    r0 = residual(x)[0]
    done = np.abs(r0[0]) <= tol[0]
    a, ra = x[0].copy(), r0[0].copy()
    # expand a bracket: step along the sign, doubling, starting from 1e-4 in ln(lambda)
    step = np.full_like(a, 1e-4)
    b, rb = a.copy(), ra.copy()
    for _ in range(60):
        need = ~done & (np.sign(rb) == np.sign(ra)) & (ra != 0)
        if not need.any():
            break
        b = np.where(need, b + np.sign(ra) * step, b)
        rb = np.where(need, residual(b[None])[0][0], rb)
        step = np.where(need, 2.0 * step, step)
    # Illinois iterations; b is the newest point, a the retained end of the bracket
    xs = a.copy()
    ok = done.copy()
    for _ in range(4 * max_iter):
        denom = rb - ra
        c = b - rb * (b - a) / np.where(denom != 0, denom, 1.0)
        c = np.where((denom != 0) & (c >= np.minimum(a, b)) & (c <= np.maximum(a, b)), c, 0.5 * (a + b))
        c = np.where(ok, xs, c)
        fc = residual(c[None])[0][0]
        xs = c
        ok = ok | (np.abs(fc) <= tol[0]) | (np.abs(b - a) <= 1e-15 * np.maximum(1.0, np.abs(b)))
        if ok.all():
            break
        same = np.sign(fc) == np.sign(rb)
        ra_new = np.where(same, 0.5 * ra, rb)
        a_new = np.where(same, a, b)
        a, ra = np.where(ok, a, a_new), np.where(ok, ra, ra_new)
        b, rb = np.where(ok, b, c), np.where(ok, rb, fc)
    return xs[None], ok


def _solve_newton(residual, x, tol, max_iter, nb):
    """Newton iterations with a finite-difference Jacobian for several stress-controlled groups."""
    m = x.shape[0]
    ok = np.zeros(nb, bool)
    for _it in range(max_iter):
        r = residual(x)[0]
        ok = np.all(np.abs(r) <= tol, axis=0)
        if ok.all():
            break
        h = 1e-7
        Jm = np.empty((m, m, nb))
        for gj in range(m):
            xp = x.copy()
            xp[gj] += h
            Jm[:, gj] = (residual(xp)[0] - r) / h
        Jm_t = np.moveaxis(Jm, 2, 0)
        bad = ~(np.abs(np.linalg.det(Jm_t)) > 0)
        Jm_t[bad] = -np.eye(m)
        dx = np.linalg.solve(Jm_t, -np.moveaxis(r, 1, 0)[..., None])[..., 0].T
        x = np.where(ok, x, x + np.clip(dx, -0.02, 0.02))
    return x, ok


def _finish(params, path, out, n):
    stretch = out["stretch"]
    J = stretch.prod(axis=1)
    ref = path.reference_index
    out["strain"] = -np.log(stretch)
    out["volumetric_strain"] = 1.0 - J
    out["relative_volumetric_strain"] = 1.0 - J / J[ref]
    out["axial_strain"] = 1.0 - stretch[:, 0] / stretch[ref, 0]
    out["yield_stress"] = yield_stress(params, out["p"])
    for key, val in out.items():
        if key != "converged" and not np.all(np.isfinite(val)):
            raise FloatingPointError(f"single_element produced non-finite {key}; check the parameters")
    if n is None:
        out = {k: v[..., 0] for k, v in out.items()}
    return out
