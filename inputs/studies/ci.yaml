# The smallest study that still exercises every rule (CI runs it end to end).
study: ci
description: Two tiny ensembles at one confinement; every rule runs once or twice.
material: inputs/materials/eglin_sand.yaml
seed: 7
source:
  n_grains: 20000
  chunk: 10000
ensembles:
  sizes: [150, 300]
  realizations: 2
confinements_Pa: [1.0e+6]
property_bins:
  youngs_modulus: 2
  friction: 2
scenes:
  box: inputs/scenes/box_confine.yaml
  periodic: inputs/scenes/periodic_confine.yaml
  subc: inputs/scenes/subc_confine.yaml
benchmark:
  n_grains: 2000
  steps: 200
  confinement_Pa: 1.0e+6
  mpi_tasks: 1
