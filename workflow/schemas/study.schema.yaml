$schema: "http://json-schema.org/draft-07/schema#"
title: study configuration
type: object
required: [study, material, seed, source, ensembles, confinements_Pa, property_bins, scenes, finite_strain,
           accuracy, hep, benchmark]
# the partition stage probes periodic cells with the scene periodic_probe
if: {required: [partition]}
then: {properties: {scenes: {required: [periodic_probe]}}}
# Every key of a study is known: a mistyped key ('partiton:') stops the workflow with the
# nearest valid name instead of silently dropping a stage (dem.config.validate).
additionalProperties: false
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
      realizations:
        description: >
          realizations of each size: an integer >= 1 for every size, or a list of integers,
          one per entry of sizes (dem.config.ensemble_realizations), e.g. fewer at the costly sizes
        oneOf:
          - {type: integer, minimum: 1}
          - {type: array, items: {type: integer, minimum: 1}, minItems: 1}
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
    additionalProperties: false
    description: scene YAML file (path from the project root) of each role the rules give a scene
    properties:
      box: {type: string, description: "box (walls) confinement"}
      periodic: {type: string, description: "periodic confinement"}
      subc: {type: string, description: "SUBC confinement of the micro-boundary runs"}
      kubc_probe: {type: string, description: "KUBC moduli probes"}
      subc_probe: {type: string, description: "SUBC moduli probes"}
      isotropic: {type: string, description: "isotropic finite-strain path"}
      isotropic_crushing: {type: string, description: "isotropic path with crushing"}
      ctc: {type: string, description: "CTC finite-strain path"}
      ctc_crushing: {type: string, description: "CTC path with crushing"}
      periodic_probe: {type: string, description: "periodic-cell probes of the partition stage"}
  mpi:
    type: object
    default: {}
    additionalProperties: false
    description: LAMMPS runs of at least min_grains grains use `tasks` MPI ranks
    properties:
      tasks: {type: integer, minimum: 1, default: 1}
      min_grains: {type: integer, minimum: 1, default: 100000}
  rve_delta: {type: number, exclusiveMinimum: 0, default: 0.05, description: "RVE reached when all bound ratios are within 1 + delta"}
  rve_reference:
    type: object
    default: {}
    additionalProperties: false
    description: >
      The dissertation's RVE (Pekmezi 2020, sec. 5 conclusions: reached at 5 MPa with 5e6
      grains, "a physical window size of approximately 3.3 cm"). The RVE table gives, from this
      study's window-size law, the window of n_grains grains and the grains in window_m.
    properties:
      n_grains: {type: number, exclusiveMinimum: 0, default: 5.0e+6}
      window_m: {type: number, exclusiveMinimum: 0, default: 0.033}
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
      energy_audit_sizes:
        type: [array, "null"]
        items: {type: integer, minimum: 2}
        uniqueItems: true
        default: null
        description: >
          finite_strain.sizes whose paths (isotropic, CTC, with and without crushing) run the
          energy audit (it adds about 80 % to a path's run time); null: the first size only
      energy_audit_realizations:
        type: [integer, "null"]
        minimum: 1
        default: null
        description: "audited realizations of each audited size (r0 .. r(k-1)); null: all of finite_strain.realizations"
      comminution_sizes:
        type: array
        default: []
        description: >
          Table 5.2: crush-ups of other ensemble sizes for the comparison of comminuted PSDs only
          (isotropic_crushing, no unloading, each to its own top level; every level of
          isotropic_levels_Pa up to it gives a PSD); the Wasserstein table compares every pair of
          sizes (these and finite_strain.sizes) at each level both reached
        items:
          type: object
          required: [n_grains, top_level_Pa, realizations]
          additionalProperties: false
          properties:
            n_grains: {type: integer, minimum: 2, description: "one of ensembles.sizes, not one of finite_strain.sizes"}
            top_level_Pa: {type: number, exclusiveMinimum: 0, description: "one of isotropic_levels_Pa"}
            realizations: {type: integer, minimum: 1}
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
      each held at sigma_c under SUBC from its cut state and probed under KUBC and SUBC; `realizations` periodic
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
    additionalProperties: false
    description: settings of the accuracy sweep, dem.accuracy.STUDY_KEYS (knobs maps a scene or bins field to its values)
    properties:
      n_grains: {type: integer, minimum: 2, description: "grains in the reference realization"}
      sigma_c_Pa: {type: number, exclusiveMinimum: 0, description: "confinement (Pa)"}
      seed: {type: integer, minimum: 0, description: "seed of the realization and placements"}
      property_bins:
        type: object
        required: [youngs_modulus, friction]
        additionalProperties: false
        description: atom-type bins of the base runs
        properties:
          youngs_modulus: {type: integer, minimum: 1}
          friction: {type: integer, minimum: 1}
      knobs:
        type: object
        minProperties: 1
        description: >
          {knob: [values]} swept one at a time; a knob is a scene field '<block>.<field>'
          (numerics, equilibrium, crushing, health, path_settings, boundary_settings) or a study field
          'property_bins.<field>'; dem.config.knob_fields lists them and refuses any other name
        additionalProperties: {type: array, items: {type: number}, minItems: 1}
      knob_scene:
        type: object
        description: "{knob: scene} overrides; default 'subc' for numerics.boundary_* and boundary_settings.* knobs, 'crushing' for crushing.* knobs, otherwise 'periodic'"
        additionalProperties: {enum: [periodic, box, subc, crushing]}
      ensemble:
        type: object
        required: [sizes]
        additionalProperties: false
        description: realizations-per-ensemble sweep (analysis of the confidence width against k realizations)
        properties:
          n_grains: {type: integer, minimum: 2, description: "grains per realization (default accuracy.n_grains)"}
          sizes: {type: array, items: {type: integer, minimum: 2}, minItems: 1, uniqueItems: true, description: "realizations k per ensemble"}
          n_boot: {type: integer, minimum: 1, description: "bootstrap resamples of the confidence interval (default 2000)"}
          level: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, description: "confidence level (default 0.95)"}
          default: {type: integer, minimum: 1, description: "the study's realizations, marked in the table"}
      crushing_level_Pa: {type: number, exclusiveMinimum: 0, description: "isotropic stress of the d_min sweep (Pa), needed with crushing.* knobs"}
      knee_tolerance: {type: number, exclusiveMinimum: 0, description: "relative error of the knee rule (analysis.accuracy.choose_knee; default 0.01)"}
      moduli:
        type: boolean
        default: true
        description: >
          every SUBC run of the sweep is also probed, seven KUBC and seven SUBC probes
          (dem.probes.run_probes, the homogenization stage's set): secant E, G, K of each bound and
          the bound ratios KUBC / SUBC, with their errors against the tightest setting
      scatter_realizations:
        type: integer
        minimum: 2
        description: >
          the SUBC default run (with its moduli) on this many realizations: the reference and k - 1
          more; the relative standard deviation of each SUBC metric over them is its realization scatter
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
        additionalProperties: false
        description: analysis.calibrate GA settings (defaults in its module docstring)
        definitions:
          hep_name: {enum: [ASUB0, ASUB1, ASUB1_YIELD, ASUB2, ASUBC, BSUB0, PSUB1, PSUB2, PSUBC, SHRMAX, USUB2, USUBC, VCURL]}
        properties:
          pop_size: {type: integer, minimum: 2}
          n_gen: {type: integer, minimum: 1}
          seed: {type: integer, minimum: 0}
          ftol: {type: number, exclusiveMinimum: 0, description: "GA termination: change of the best loss over `period` generations"}
          period: {type: integer, minimum: 1}
          n_workers: {type: integer, minimum: 0, description: "processes evaluating a generation (0: every core the job is given)"}
          polish: {type: boolean, description: "local optimization of the GA finalists"}
          polish_starts: {type: integer, minimum: 1}
          log_scale: {type: boolean, description: "geometric scaling of variables whose bounds share one sign"}
          parameters:
            type: array
            items: {$ref: "#/properties/hep/properties/settings/definitions/hep_name"}
            uniqueItems: true
            description: HEP constants calibrated (default the step's names)
          bounds:
            type: object
            description: "{HEP constant: [lo, hi]} in SI (default analysis.calibrate.default_bounds)"
            propertyNames: {$ref: "#/properties/hep/properties/settings/definitions/hep_name"}
            additionalProperties: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
          sweep_pairs:
            type: array
            items:
              type: array
              items: {$ref: "#/properties/hep/properties/settings/definitions/hep_name"}
              minItems: 2
              maxItems: 2
            description: parameter pairs of the loss sweeps (Figs 6.9-6.13)
          sweep_points: {type: integer, minimum: 2}
          sweep_ga: {type: boolean}
          sweep_pop_size: {type: integer, minimum: 2}
          sweep_n_gen: {type: integer, minimum: 1}
          moga_pop_size: {type: integer, minimum: 2}
          moga_n_gen: {type: integer, minimum: 1}
          realization_pop_size: {type: integer, minimum: 2}
          realization_n_gen: {type: integer, minimum: 1}
          cycle_pressures_Pa: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, description: "library curves: isotropic load-unload cycle peaks (Pa)"}
          final_pressure_Pa: {type: number, exclusiveMinimum: 0, description: "library curves: last isotropic level (Pa)"}
          points_per_leg: {type: integer, minimum: 2}
          confinements_Pa: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, description: "library curves: CTC confinements (Pa)"}
          max_axial_strain: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
          n_axial: {type: integer, minimum: 2}
  benchmark:
    type: object
    additionalProperties: false
    properties:
      n_grains: {type: integer, minimum: 2, default: 10000}
      steps: {type: integer, minimum: 1, default: 1000}
      confinement_Pa: {type: number, exclusiveMinimum: 0, default: 5.0e+6}
      mpi_tasks: {type: integer, minimum: 1, default: 1}
