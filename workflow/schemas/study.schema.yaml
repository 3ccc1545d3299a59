$schema: "http://json-schema.org/draft-07/schema#"
title: study configuration
type: object
required: [study, material, seed, source, ensembles, confinements_Pa, property_bins, scenes, finite_strain,
           accuracy, hep, benchmark]
# the partition stage probes periodic cells with the scene periodic_probe
if: {required: [partition]}
then: {properties: {scenes: {required: [periodic_probe]}}}
properties:
  study: {type: string, pattern: "^[A-Za-z0-9_-]+$"}
  description: {type: string}
  material: {type: string}
  seed: {type: integer, minimum: 0}
  source:
    type: object
    required: [n_grains]
    additionalProperties: false
    properties:
      n_grains: {type: integer, minimum: 1}
      chunk: {type: integer, minimum: 1, default: 1000000}
  ensembles:
    type: object
    required: [sizes, realizations]
    additionalProperties: false
    properties:
      sizes:
        type: array
        items: {type: integer, minimum: 2}
        minItems: 1
        uniqueItems: true
      realizations: {type: integer, minimum: 1}
  confinements_Pa:
    type: array
    items: {type: number, exclusiveMinimum: 0}
    minItems: 1
    uniqueItems: true
  property_bins:
    type: object
    additionalProperties: false
    properties:
      youngs_modulus: {type: integer, minimum: 1, default: 3}
      friction: {type: integer, minimum: 1, default: 3}
  scenes:
    type: object
    required: [box, periodic, subc, kubc_probe, subc_probe, isotropic, isotropic_crushing, ctc, ctc_crushing]
    additionalProperties: {type: string}
  mpi:
    type: object
    default: {}
    additionalProperties: false
    description: LAMMPS runs of at least min_grains grains use `tasks` MPI ranks
    properties:
      tasks: {type: integer, minimum: 1, default: 1}
      min_grains: {type: integer, minimum: 1, default: 100000}
  rve_delta: {type: number, exclusiveMinimum: 0, default: 0.05, description: "RVE reached when all bound ratios are within 1 + delta"}
  comminuted:
    type: object
    required: [levels_Pa, sizes, realizations, confinements_Pa]
    additionalProperties: false
    description: >
      Comminuted ensembles (workflow/rules/comminuted.smk): new ab-initio ensembles drawn from
      the crush-up PSD at each level, confined and probed as the virgin ones, and compared with
      them. Without this block the stage is skipped.
    properties:
      levels_Pa: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, uniqueItems: true,
                  description: "crush-up levels whose PSD is drawn from; each one of finite_strain.isotropic_levels_Pa"}
      sizes: {type: array, items: {type: integer, minimum: 2}, minItems: 1, uniqueItems: true,
              description: "grains per realization; each one of ensembles.sizes"}
      realizations: {type: integer, minimum: 1, description: "realizations per level, size and confinement"}
      confinements_Pa: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, uniqueItems: true,
                        description: "sigma_c of the confinement and probes; each one of confinements_Pa"}
      pair_with_levels: {type: boolean, default: false,
                         description: "true: the ensembles of level L are confined at L only (the dissertation's choice); false: at every confinement"}
  finite_strain:
    type: object
    required: [sizes, realizations, start_confinement_Pa, isotropic_levels_Pa, unload_levels_Pa,
               ctc_confinements_Pa, axial_strain]
    additionalProperties: false
    properties:
      sizes: {type: array, items: {type: integer, minimum: 2}, minItems: 1, uniqueItems: true}
      realizations: {type: integer, minimum: 1}
      start_confinement_Pa: {type: number, exclusiveMinimum: 0, description: "must be one of confinements_Pa"}
      isotropic_levels_Pa: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1}
      unload_levels_Pa: {type: array, items: {type: number, exclusiveMinimum: 0}}
      ctc_confinements_Pa: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1}
      axial_strain: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      energy_every: {type: integer, minimum: 1, default: 20, description: "energy-audit sampling interval (steps)"}
      internal_porosity:
        type: array
        items: {type: number, minimum: 0, exclusiveMaximum: 1}
        minItems: 1
        uniqueItems: true
        description: >
          double-porosity variants (Figs 5.37-5.38): the isotropic crushing path of the first
          size, realization 0, once per value of the scene field crushing.internal_porosity (0:
          the isotropic_crushing run itself); without it the variants are skipped
  partition:
    type: object
    required: [n_grains, k, realizations, confinement_Pa]
    additionalProperties: false
    description: >
      Iterative domain partitioning (workflow/rules/partition.smk): the periodic-confined
      realization parent_realization of n_grains grains is cut into k^3 subdomains for each k,
      each held under KUBC from its cut state and probed under KUBC; `realizations` periodic
      cells of n_grains / k^3 grains are probed by strain increments of the cell (scene
      periodic_probe); the modulus distributions are compared per k. Without this block the
      stage is skipped.
    properties:
      n_grains: {type: integer, minimum: 16, description: "grains of the parent realization"}
      k: {type: array, items: {type: integer, minimum: 2}, minItems: 1, uniqueItems: true,
          description: "subdomains per axis, one partition (k^3 realizations) per entry; subdomains need >= 20 grains"}
      subdomains_per_job: {type: integer, minimum: 1,
                           description: "subdomains probed one after the other in one job (default: all of a k in one job)"}
      realizations: {type: integer, minimum: 2, description: "periodic cells of n_grains / k^3 grains, fresh realizations"}
      confinement_Pa: {type: number, exclusiveMinimum: 0, description: "sigma_c of the parent and of the periodic cells"}
      parent_realization: {type: integer, minimum: 0, default: 0, description: "realization index of the parent"}
  accuracy:
    type: object
    required: [n_grains, sigma_c_Pa, seed, property_bins, knobs]
    description: settings of the accuracy sweep, dem.accuracy.STUDY_KEYS (knobs maps a scene or bins field to its values)
    properties:
      n_grains: {type: integer, minimum: 2}
      sigma_c_Pa: {type: number, exclusiveMinimum: 0}
      seed: {type: integer, minimum: 0}
      knobs: {type: object, minProperties: 1}
  hep:
    type: object
    required: [library]
    additionalProperties: false
    properties:
      library: {type: string, description: HEP library fit (YAML) used as the GA start}
      curves:
        type: object
        default: {}
        additionalProperties: false
        description: >
          which DEM ensemble curves of the finite-strain stage the calibrations read:
          results/<study>/curves/<scene>_n<n_grains>.csv (and its _realizations table)
        properties:
          isotropic: {type: string, enum: [isotropic, isotropic_crushing], default: isotropic_crushing,
                      description: isotropic path scene of the bulk and per-realization calibrations}
          ctc: {type: string, enum: [ctc, ctc_crushing], default: ctc_crushing,
                description: CTC path scene of the deviatoric and NSGA-II calibrations}
          n_grains: {type: integer, minimum: 2,
                     description: ensemble size (one of finite_strain.sizes; default the largest)}
      settings:
        type: object
        default: {}
        description: >
          analysis.calibrate settings: pop_size, n_gen, seed, ftol, period, n_workers, polish,
          polish_starts, log_scale, parameters, bounds, sweep_pairs, sweep_points, sweep_ga,
          sweep_pop_size, sweep_n_gen, moga_pop_size, moga_n_gen, realization_pop_size,
          realization_n_gen, cycle_pressures_Pa, final_pressure_Pa, points_per_leg,
          confinements_Pa, max_axial_strain, n_axial (the last six shape the library curves)
  benchmark:
    type: object
    additionalProperties: false
    properties:
      n_grains: {type: integer, minimum: 2, default: 10000}
      steps: {type: integer, minimum: 1, default: 1000}
      confinement_Pa: {type: number, exclusiveMinimum: 0, default: 5.0e+6}
      mpi_tasks: {type: integer, minimum: 1, default: 1}
