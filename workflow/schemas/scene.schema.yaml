$schema: "http://json-schema.org/draft-07/schema#"
title: scene (what is simulated, and nothing more)
type: object
required: [name, boundary, path, effects]
additionalProperties: false
allOf:
  # the kinematic directions of a mixed boundary: one or two (dem.boundary.micro refuses the
  # rest for scenes built in code); a description here is the reason the error message gives
  - if: {properties: {boundary: {const: mubc}}}
    then:
      required: [boundary_settings]
      description: "boundary mubc needs boundary_settings.kinematic_axes, one or two of x, y, z"
      properties:
        boundary_settings:
          required: [kinematic_axes]
          description: "boundary mubc needs boundary_settings.kinematic_axes, one or two of x, y, z"
          properties:
            kinematic_axes:
              minItems: 1
              maxItems: 2
              description: "boundary mubc needs one or two kinematic directions: none is boundary subc, all three are kubc"
    else:
      properties:
        boundary_settings:
          properties:
            kinematic_axes:
              maxItems: 0
              description: "kinematic directions are a field of boundary mubc only: subc has none, kubc all three"
properties:
  name: {type: string}
  description: {type: string}
  boundary: {enum: [walls, periodic, subc, kubc, mubc]}
  path: {enum: [confine, moduli-probe, isotropic, ctc, oedometric]}
  effects:
    type: array
    items: {enum: [friction, rolling, cohesion, cundall_damping, crushing]}
    uniqueItems: true
  wall_friction: {type: number, minimum: 0, default: 0.0}
  boundary_settings:
    description: >
      the micro-boundary (boundary subc, kubc or mubc; dem.boundary.micro): which directions
      are kinematic and the alpha-shape probe that finds the boundary grains
    type: object
    default: {}
    additionalProperties: false
    properties:
      kinematic_axes:
        description: >
          MUBC only: the directions whose velocity the boundary prescribes (v_i = L_ij (x_j - c_j)
          on the boundary grains); the others carry the traction sigma . A_q.  One or two of
          x, y, z: none is SUBC, all three are KUBC
        type: array
        items: {enum: [x, y, z]}
        uniqueItems: true
        default: []
      alpha_radius_factor:
        description: >
          probe radius of the alpha shape in mean grain radii: alpha = (alpha_radius_factor rbar)^2
          (m^2, rbar the mean radius of the grains present at each surface update).  Yade's alpha
          for the same surface is about 4x this project's alpha for probes large against the
          grains (Yade's (8 rbar)^2 gives the boundary of the default (4 rbar)^2 here), and about
          3.1x for a Yade probe of (4 rbar)^2 (Yade 2023.02a getAlphaCaps)
        type: number
        exclusiveMinimum: 0
        default: 4.0
  contact:
    type: object
    description: "contact law (dem.contact); a scene without this block is Hertz-Mindlin"
    additionalProperties: false
    properties:
      normal: {enum: [hertz, linear], default: hertz, description: "hertz: Hertz-Mindlin (hertz/material, mindlin); linear: Cundall-Strack springs (hooke, linear_history)"}
      reference_radius_m: {type: number, exclusiveMinimum: 0, description: "linear: R_ref (m) of the reference state whose Hertz-Mindlin stiffnesses the springs take (k_n = 2 E* a_ref, k_t = 8 G* a_ref)"}
      reference_overlap: {type: number, exclusiveMinimum: 0, description: "linear: delta_ref / R_ref of that reference state; a_ref = R_ref sqrt(delta_ref / R_ref)"}
  cohesion:
    type: object
    additionalProperties: false
    properties:
      surface_energy: {type: number, minimum: 0, description: "DMT surface energy (J/m^2)"}
      viscoelastic_damping: {type: number, minimum: 0, description: "eta_n0 of LAMMPS 'damping viscoelastic' (1/(s m)); restitution damping is not available with cohesion"}
    required: [surface_energy, viscoelastic_damping]
  rolling:
    type: object
    additionalProperties: false
    properties:
      stiffness: {type: number, minimum: 0}
      damping: {type: number, minimum: 0}
      friction: {type: number, minimum: 0}
    required: [stiffness, damping, friction]
  numerics:
    type: object
    default: {}
    additionalProperties: false
    properties:
      dt_safety: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.2}
      inertial_number: {type: number, exclusiveMinimum: 0, maximum: 0.1, default: 1.0e-3}
      gas_rate_factor: {type: number, minimum: 1, default: 20.0}
      damping: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.3}
      adaptive_damping: {type: boolean, default: false}
      damping_min: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.2}
      mass_scaling_quantile: {type: number, minimum: 0, maximum: 0.5, default: 0.0}
      neighbor_skin: {type: number, exclusiveMinimum: 0, default: 0.3}
      check_interval: {type: integer, minimum: 1, default: 200}
      initial_solid_fraction: {type: number, exclusiveMinimum: 0, maximum: 0.45, default: 0.30}
      target_solid_fraction: {type: number, exclusiveMinimum: 0, maximum: 0.74, default: 0.60}
      servo_band: {type: number, exclusiveMinimum: 0, default: 0.2}
      checkpoint_seconds: {type: number, minimum: 0, default: 120, description: "nominal wall time between checkpoints (0: none), turned into a step interval at checkpoint_throughput (dem.run.checkpoint_interval)"}
      checkpoint_throughput: {type: number, exclusiveMinimum: 0, default: 1.0e+6, description: "atom-steps per second per MPI rank that turn checkpoint_seconds into a step interval fixed by the inputs, so that a run's trajectory does not depend on the machine's speed or on a kill (about what one core runs, FACTS: 1.2-1.8e6)"}
      boundary_skin: {type: number, exclusiveMinimum: 0, default: 0.1}
      boundary_every: {type: integer, minimum: 0, default: 0}
      probe_strain: {type: number, exclusiveMinimum: 0, maximum: 0.01, default: 1.0e-4}
      probe_ramp_steps: {type: integer, minimum: 1, default: 200}
      probe_substeps: {type: integer, minimum: 1, default: 4}
      probe_hold_steps: {type: integer, minimum: 0, default: 1000}
      probe_ramp_transits: {type: number, minimum: 0, default: 0.4, description: "least length of each half's ramp of a moduli probe in wave transits of the window (dem.probes.probe_schedule); probe_ramp_steps rules where it is longer"}
      probe_hold_transits: {type: number, minimum: 0, default: 2.0, description: "least hold after each half's ramp of a moduli probe in wave transits of the window, before the equilibrium checks (dem.probes.probe_schedule); probe_hold_steps rules where it is longer"}
      mubc_stress_increment: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.1, description: "an MUBC increment (dem.oedometric): compression added on the traction directions, as a fraction of the confinement sigma_c (sigma_ii = -(1 + this) sigma_c), applied in probe_substeps over probe_ramp_steps"}
  equilibrium:
    type: object
    default: {}
    additionalProperties: false
    properties:
      stress_tolerance: {type: number, exclusiveMinimum: 0, default: 0.005}
      unbalanced_force_tolerance: {type: number, exclusiveMinimum: 0, default: 0.01}
      max_steps: {type: integer, minimum: 1, default: 5000000}
      hold_drift_tolerance:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-3
        description: >
          relative change of the mean stress allowed over one numerics.probe_hold_steps window
          before a cut partition subdomain counts as settled (dem.partition)
  health:
    description: >
      run-health limits (dem.health): every run checks these invariants at its progress points
      and stops with a HealthError naming the field, writing its last good state, when one is
      crossed; the worst values go into the run's summary (health_max_*)
    type: object
    default: {}
    additionalProperties: false
    properties:
      check_every: {type: integer, minimum: 1, default: 1000, description: "steps between two checks (stage ends and checkpoints are checked too)"}
      max_lost_atoms: {type: integer, minimum: 0, default: 0, description: "grains the model may lose"}
      max_overlap_ratio: {type: number, exclusiveMinimum: 0, default: 0.5, description: "max over contacts of overlap / smaller radius"}
      max_kinetic_energy_ratio: {type: number, exclusiveMinimum: 0, default: 0.1, description: "kinetic energy / (p_ref V), p_ref = max(mean stress, reference stress)"}
      max_inertial_number: {type: number, exclusiveMinimum: 0, default: 1.0e-2, description: "strain rate x d_mean x sqrt(rho / p) of the cell between two checks"}
      max_time_step_ratio: {type: number, exclusiveMinimum: 0, default: 0.5, description: "time step / Rayleigh time of the grain with the smallest Rayleigh time present"}
      gas_stress_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.01, description: "below this fraction of the reference stress the packing is a gas: inertial number not checked"}
  output:
    description: >
      what a run writes besides its rule's outputs (dem.dump_series); read by confinement, SUBC
      confinement and the periodic paths (the probe runs write no series)
    type: object
    default: {}
    additionalProperties: false
    properties:
      dump_every:
        type: integer
        minimum: 0
        default: 0
        description: >
          steps between two files of the dump series (grains with per-grain stress, contact
          forces, and the micro-boundary surface) in <output stem>.dump/ beside the rule's
          outputs, for OVITO or ParaView; 0: none
  path_settings:
    description: >
      loading-path knobs of the periodic isotropic and CTC paths (dem.paths); the stress levels
      of a path are the study's (finite_strain), not the scene's
    type: object
    default: {}
    additionalProperties: false
    properties:
      unload_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5}
      axial_strain: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.15}
      lateral_rate_factor: {type: number, exclusiveMinimum: 0, default: 4.0}
      lateral_servo_band: {type: number, exclusiveMinimum: 0, default: 0.02}
      record_every: {type: integer, minimum: 1, default: 200}
  crushing:
    description: grain crushing knobs (dem.fragmentation), read only when effects list 'crushing'
    type: object
    additionalProperties: false
    required: [d_min]
    properties:
      d_min: {type: number, exclusiveMinimum: 0, description: "comminution limit: smallest fragment diameter simulated, m"}
      check_interval: {type: integer, minimum: 1, default: 1000}
      strength_rule: {enum: [tensile, characteristic], default: tensile}
      density_rule: {enum: [scale_density, keep_density], default: scale_density}
      limit_rule:
        enum: [dust, unbreakable]
        default: dust
        description: >
          grains at the comminution limit (no fragment of diameter >= d_min): 'dust' gives them
          the Weibull strength of their own diameter and, when they break, deletes them with their
          mass booked as dust (unresolved_mass_kg, dust_mass_kg); 'unbreakable' never breaks them
          (dem.fragmentation, "Grains at the comminution limit")
      internal_porosity:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0.0
        description: >
          intra-granular pore fraction phi_int of an initial grain's volume, released into the
          pore space between grains when it fractures (double porosity, dissertation Figs
          5.37-5.38): the fragments pack a sphere of the grain's solid volume (1 - phi_int) at
          the solid density rho / (1 - phi_int), so mass is conserved; fragments are pore-free
