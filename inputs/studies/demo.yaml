# The default study: every stage at laptop size (minutes on 2 cores).
study: demo
description: Small ab-initio ensembles of Eglin sand at 1 and 5 MPa, box and periodic confinement.
material: inputs/materials/eglin_sand.yaml
seed: 20201
source:
  n_grains: 1000000     # the dissertation used 1e8 (paper.yaml)
  chunk: 250000
ensembles:
  sizes: [250, 1000]
  realizations: 3
confinements_Pa: [1.0e+6, 5.0e+6]
property_bins:
  youngs_modulus: 3
  friction: 3
scenes:
  box: inputs/scenes/box_confine.yaml
  periodic: inputs/scenes/periodic_confine.yaml
  subc: inputs/scenes/subc_confine.yaml
benchmark:
  n_grains: 10000
  steps: 1000
  confinement_Pa: 5.0e+6
  mpi_tasks: 1
