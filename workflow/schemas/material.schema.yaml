$schema: "http://json-schema.org/draft-07/schema#"
title: material card
type: object
required: [name, particle_diameter, youngs_modulus, density, poisson_ratio, friction_angle, crush_strength, restitution]
additionalProperties: false
definitions:
  weibull:
    type: object
    required: [distribution, shape, scale]
    properties:
      distribution: {enum: [weibull]}
      shape: {type: number, exclusiveMinimum: 0}
      scale: {type: number, exclusiveMinimum: 0}
      source: {type: string}
      note: {type: string}
    additionalProperties: false
  constant:
    type: object
    required: [value]
    properties:
      value: {type: number, exclusiveMinimum: 0}
      source: {type: string}
      note: {type: string}
    additionalProperties: false
properties:
  name: {type: string}
  particle_diameter: {$ref: "#/definitions/weibull"}
  youngs_modulus: {$ref: "#/definitions/weibull"}
  density: {$ref: "#/definitions/constant"}
  poisson_ratio:
    type: object
    required: [value]
    properties:
      value: {type: number, minimum: 0, exclusiveMaximum: 0.5}
      source: {type: string}
      note: {type: string}
    additionalProperties: false
  friction_angle:
    type: object
    required: [distribution, mean, std, truncate]
    properties:
      distribution: {enum: [normal]}
      mean: {type: number, minimum: 0, maximum: 89}
      std: {type: number, exclusiveMinimum: 0}
      truncate:
        type: array
        items: {type: number, minimum: 0, maximum: 89}
        minItems: 2
        maxItems: 2
      source: {type: string}
      note: {type: string}
    additionalProperties: false
  crush_strength:
    type: object
    required: [sigma0, reference_diameter, weibull_modulus]
    properties:
      sigma0: {type: number, exclusiveMinimum: 0}
      reference_diameter: {type: number, exclusiveMinimum: 0}
      weibull_modulus: {type: number, exclusiveMinimum: 0}
      source: {type: string}
      note: {type: string}
    additionalProperties: false
  restitution:
    type: object
    required: [value]
    properties:
      value: {type: number, exclusiveMinimum: 0, maximum: 1}
      source: {type: string}
      note: {type: string}
    additionalProperties: false
