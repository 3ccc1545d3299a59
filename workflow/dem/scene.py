"""The typed scene: what is simulated, built once from the scene's YAML mapping.

A scene file is validated against ``workflow/schemas/scene.schema.yaml`` and its defaults are
filled by :mod:`dem.config` (the one home of the defaults: the schema's ``default`` values);
:meth:`Scene.of` turns that mapping into a :class:`Scene`, one frozen dataclass per schema
block, so that a driver reads ``scene.numerics.dt_safety`` instead of a nested dict.  The
dataclasses repeat no default: a field the schema gives a default always arrives filled, and
a block the schema leaves optional (``contact``, ``cohesion``, ``rolling``, ``crushing``) is
None when the scene has none.  A field without a schema default that a block may lack (e.g.
``contact.reference_radius_m`` of a Hertz scene) is None when absent.

The mapping the scene was built from stays what is serialised: :meth:`Scene.as_dict` gives it
back unchanged (the input fingerprint of :func:`dem.run.input_fingerprint`, the scene hash of
the provenance and the JSON text handed to :mod:`dem.cli` are computed from it, so they are
those of the mapping).

Scenes built in code (tests, the accuracy knobs) go through the same :meth:`Scene.of`: the
schema's defaults are filled into a copy; the caller's mapping is never changed.  Lists of the
mapping are tuples here (a Scene is immutable).
"""
from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping


def _frozen(value):
    """``value`` with every list made a tuple (recursively): the fields of a frozen scene."""
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


class SceneBlock:
    """One block of a scene (a schema section); ``section`` is its key in the scene mapping."""
    section: ClassVar[str]

    @classmethod
    def of(cls, block, where: str = "scene"):
        """The block ``block``: itself when it is one, None for None, else a mapping (a block
        built in code, e.g. a test's ``numerics``) with the schema's defaults of this section
        filled into a copy.  ValueError naming ``where`` and the key for a key the block does
        not have (a scene file is refused by the schema first)."""
        if block is None or isinstance(block, cls):
            return block
        from dem.config import schema_defaults
        filled = schema_defaults(copy.deepcopy(dict(block)), "scene", cls.section)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(filled) - known)
        if unknown:
            raise ValueError(f"{where} field '{cls.section}': unknown key '{unknown[0]}'; "
                             f"valid keys here: {sorted(known)}")
        return cls(**{k: _frozen(v) for k, v in filled.items()})


@dataclass(frozen=True)
class BoundarySettings(SceneBlock):
    """The micro-boundary's knobs (boundary subc, kubc, mubc; :mod:`dem.boundary.micro`).

    kinematic_axes: MUBC's kinematic directions, names out of x, y, z (() for SUBC and KUBC);
    alpha_radius_factor: alpha-shape probe radius in mean grain radii (dimensionless),
    alpha = (alpha_radius_factor rbar)^2 in m^2.
    """
    section: ClassVar[str] = "boundary_settings"
    kinematic_axes: tuple[str, ...]
    alpha_radius_factor: float


@dataclass(frozen=True)
class Contact(SceneBlock):
    """The contact law (:mod:`dem.contact`): normal 'hertz' or 'linear'; the linear law's
    reference state reference_radius_m (m) and reference_overlap (delta_ref / R_ref,
    dimensionless), None for the Hertz law."""
    section: ClassVar[str] = "contact"
    normal: str
    reference_radius_m: float | None = None
    reference_overlap: float | None = None


@dataclass(frozen=True)
class Cohesion(SceneBlock):
    """DMT cohesion: surface_energy (J/m^2), viscoelastic_damping eta_n0 (1/(s m))."""
    section: ClassVar[str] = "cohesion"
    surface_energy: float
    viscoelastic_damping: float


@dataclass(frozen=True)
class Rolling(SceneBlock):
    """Rolling resistance (LAMMPS 'rolling sds'): stiffness (N/m), damping (N s/m), friction
    (dimensionless coefficient)."""
    section: ClassVar[str] = "rolling"
    stiffness: float
    damping: float
    friction: float


@dataclass(frozen=True)
class Numerics(SceneBlock):
    """Numerical knobs of every run (the scene schema says what each does).

    dt_safety: time step / Rayleigh time; inertial_number: target I of the servo;
    gas_rate_factor: rate multiplier below the gas stress; damping, damping_min: Cundall
    coefficients (dimensionless); adaptive_damping: damping follows the boundary speed;
    mass_scaling_quantile: radius quantile below which grains are mass-scaled;
    neighbor_skin, boundary_skin: in mean grain diameters; check_interval, boundary_every,
    probe_ramp_steps, probe_substeps, probe_hold_steps: time steps (counts);
    initial_solid_fraction, target_solid_fraction: dimensionless; servo_band: relative
    stress error of full servo rate; checkpoint_seconds: s of nominal wall time;
    checkpoint_throughput: atom-steps per s per rank; probe_strain: strain (dimensionless);
    probe_ramp_transits, probe_hold_transits: wave transits of the window;
    mubc_stress_increment: fraction of sigma_c.
    """
    section: ClassVar[str] = "numerics"
    dt_safety: float
    inertial_number: float
    gas_rate_factor: float
    damping: float
    adaptive_damping: bool
    damping_min: float
    mass_scaling_quantile: float
    neighbor_skin: float
    check_interval: int
    initial_solid_fraction: float
    target_solid_fraction: float
    servo_band: float
    checkpoint_seconds: float
    checkpoint_throughput: float
    boundary_skin: float
    boundary_every: int
    probe_strain: float
    probe_ramp_steps: int
    probe_substeps: int
    probe_hold_steps: int
    probe_ramp_transits: float
    probe_hold_transits: float
    mubc_stress_increment: float


@dataclass(frozen=True)
class Equilibrium(SceneBlock):
    """When a state counts as equilibrated: stress_tolerance (relative), unbalanced_force_tolerance
    (unbalanced-force ratio), max_steps (time steps), hold_drift_tolerance (relative change of
    the mean stress over one probe_hold_steps window)."""
    section: ClassVar[str] = "equilibrium"
    stress_tolerance: float
    unbalanced_force_tolerance: float
    max_steps: int
    hold_drift_tolerance: float


@dataclass(frozen=True)
class Health(SceneBlock):
    """Run-health limits (:mod:`dem.health`): check_every (time steps), max_lost_atoms (grains),
    max_overlap_ratio, max_kinetic_energy_ratio, max_inertial_number, max_time_step_ratio,
    gas_stress_fraction (dimensionless)."""
    section: ClassVar[str] = "health"
    check_every: int
    max_lost_atoms: int
    max_overlap_ratio: float
    max_kinetic_energy_ratio: float
    max_inertial_number: float
    max_time_step_ratio: float
    gas_stress_fraction: float


@dataclass(frozen=True)
class Output(SceneBlock):
    """What a run writes besides its outputs: dump_every (time steps between dump files; 0: none)."""
    section: ClassVar[str] = "output"
    dump_every: int


@dataclass(frozen=True)
class PathSettings(SceneBlock):
    """The periodic isotropic and CTC paths (:mod:`dem.paths`; their stress levels are the
    study's): unload_fraction (of a level); axial_strain (dimensionless);
    lateral_rate_factor (of the quasi-static rate); lateral_servo_band (relative stress error);
    record_every (time steps)."""
    section: ClassVar[str] = "path_settings"
    unload_fraction: float
    axial_strain: float
    lateral_rate_factor: float
    lateral_servo_band: float
    record_every: int


@dataclass(frozen=True)
class Crushing(SceneBlock):
    """Grain crushing (:mod:`dem.fragmentation`): d_min (m, the comminution limit; None when a
    scene built in code has none), check_interval (time steps), strength_rule, density_rule,
    limit_rule (names), internal_porosity (volume fraction)."""
    section: ClassVar[str] = "crushing"
    check_interval: int
    strength_rule: str
    density_rule: str
    limit_rule: str
    internal_porosity: float
    d_min: float | None = None


#: the blocks of a scene, by their key in the scene mapping
SCENE_BLOCKS: dict[str, type[SceneBlock]] = {
    kind.section: kind for kind in (BoundarySettings, Numerics, Equilibrium, Health, Output, PathSettings, Contact,
                                    Cohesion, Rolling, Crushing)}


@dataclass(frozen=True)
class Scene:
    """One scene: name, description, boundary (a name: walls, periodic, subc, kubc, mubc; its
    type is :func:`dem.boundary.for_scene`), path (confine, moduli-probe, isotropic, ctc,
    oedometric), effects (names), wall_friction (friction coefficient of the walls), and one
    block per schema section.  Build with :meth:`of`."""
    name: str | None
    boundary: str | None
    path: str | None
    effects: tuple[str, ...]
    wall_friction: float
    boundary_settings: BoundarySettings
    numerics: Numerics
    equilibrium: Equilibrium
    health: Health
    output: Output
    path_settings: PathSettings
    contact: Contact | None
    cohesion: Cohesion | None
    rolling: Rolling | None
    crushing: Crushing | None
    description: str | None
    source: Mapping[str, Any] = dataclasses.field(repr=False, compare=False)

    @classmethod
    def of(cls, scene: "Scene | Mapping") -> "Scene":
        """The Scene of ``scene``: itself when it is one; for a mapping (a validated scene, or one
        built in code) a Scene over a copy with the schema's defaults filled
        (:func:`dem.config.scene_defaults`).  ValueError naming the scene and the key for a key
        no block has."""
        if isinstance(scene, Scene):
            return scene
        from dem.config import scene_defaults
        source = copy.deepcopy(dict(scene))
        filled = scene_defaults(copy.deepcopy(source))
        where = f"scene '{filled.get('name')}'"
        top = ("name", "boundary", "path", "effects", "wall_friction", "description")
        unknown = sorted(set(filled) - set(SCENE_BLOCKS) - set(top))
        if unknown:
            raise ValueError(f"{where}: unknown key '{unknown[0]}'; valid keys here: "
                             f"{sorted(set(SCENE_BLOCKS) | set(top))}")
        return cls(name=filled.get("name"), boundary=filled.get("boundary"), path=filled.get("path"),
                   effects=_frozen(filled.get("effects", ())), wall_friction=filled["wall_friction"],
                   description=filled.get("description"),
                   **{key: kind.of(filled.get(key), where) for key, kind in SCENE_BLOCKS.items()},
                   source=source)

    def as_dict(self) -> dict:
        """The mapping this Scene was built from, unchanged (a copy): what is serialised."""
        return copy.deepcopy(dict(self.source))


def scene_dict(scene: "Scene | Mapping") -> dict:
    """The mapping of ``scene`` (:meth:`Scene.as_dict` of a Scene; a mapping as it is)."""
    return scene.as_dict() if isinstance(scene, Scene) else scene

