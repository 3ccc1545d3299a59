$schema: "http://json-schema.org/draft-07/schema#"
title: study configuration
type: object
required: [study, material, seed, source, ensembles, confinements_Pa, property_bins, scenes, benchmark]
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
    required: [box, periodic, subc]
    additionalProperties: {type: string}
  mpi:
    type: object
    default: {}
    additionalProperties: false
    description: LAMMPS runs of at least min_grains grains use `tasks` MPI ranks
    properties:
      tasks: {type: integer, minimum: 1, default: 1}
      min_grains: {type: integer, minimum: 1, default: 100000}
  benchmark:
    type: object
    additionalProperties: false
    properties:
      n_grains: {type: integer, minimum: 2, default: 10000}
      steps: {type: integer, minimum: 1, default: 1000}
      confinement_Pa: {type: number, exclusiveMinimum: 0, default: 5.0e+6}
      mpi_tasks: {type: integer, minimum: 1, default: 1}
