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
rve_delta: 0.05
property_bins:
  youngs_modulus: 2
  friction: 2
scenes:
  box: inputs/scenes/box_confine.yaml
  periodic: inputs/scenes/periodic_confine.yaml
  subc: inputs/scenes/subc_confine.yaml
  kubc_probe: inputs/scenes/kubc_probe.yaml
  subc_probe: inputs/scenes/subc_probe.yaml
  isotropic: inputs/scenes/isotropic.yaml
  isotropic_crushing: inputs/scenes/isotropic_crushing.yaml
  ctc: inputs/scenes/ctc.yaml
  ctc_crushing: inputs/scenes/ctc_crushing.yaml
  periodic_probe: inputs/scenes/periodic_probe.yaml
finite_strain:
  sizes: [150]
  realizations: 2
  start_confinement_Pa: 1.0e+6
  isotropic_levels_Pa: [5.0e+6, 20.0e+6]
  unload_levels_Pa: [5.0e+6]
  ctc_confinements_Pa: [5.0e+6]
  axial_strain: 0.03
  internal_porosity: [0.0]   # the isotropic_crushing run itself: no extra cost
  # Table 5.2's shape: one 300-grain crush-up to 5 MPa beside the 150-grain ones (one row)
  comminution_sizes: [{n_grains: 300, top_level_Pa: 5.0e+6, realizations: 1}]
# domain partitioning: 800 grains cut into 2^3 subdomains of ~100 grains (probed in one job),
# against 2 periodic cells of 100 grains
partition:
  n_grains: 800
  k: [2]
  realizations: 2
  confinement_Pa: 1.0e+6
accuracy:
  n_grains: 100
  sigma_c_Pa: 1.0e+6
  seed: 7
  property_bins: {youngs_modulus: 2, friction: 2}
  knobs:
    numerics.dt_safety: [0.1, 0.2]
    # alpha = (factor rbar)^2 of the SUBC boundary (and its probes); Yade's alpha for the same
    # surface is ~4x this one for large probes, ~3.1x at (4 rbar)^2 (README, micro-boundaries)
    boundary_settings.alpha_radius_factor: [8.0]
  ensemble: {n_grains: 100, sizes: [2, 3], n_boot: 200, level: 0.95, default: 2}
  scatter_realizations: 2   # the SUBC default run on 2 realizations: the scatter of its moduli
hep:
  library: inputs/hep/dsoil3.yaml
  # the DEM ensemble curves the calibrations read (default n_grains: the largest finite-strain size)
  curves: {isotropic: isotropic_crushing, ctc: ctc_crushing}
  settings:
    pop_size: 20
    n_gen: 15
    seed: 1
    cycle_pressures_Pa: [5.0e+6, 50.0e+6]
    final_pressure_Pa: 100.0e+6
    confinements_Pa: [5.0e+6, 50.0e+6]
    sweep_points: 5
    sweep_pop_size: 8
    sweep_n_gen: 4
    moga_pop_size: 12
    moga_n_gen: 6
    realization_pop_size: 8
    realization_n_gen: 5
    polish_starts: 1
benchmark:
  n_grains: 2000
  steps: 200
  confinement_Pa: 1.0e+6
  mpi_tasks: 1
comminuted:   # ensembles drawn from the crush-up PSD (finite_strain) and probed as the virgin ones
  levels_Pa: [20.0e+6]
  sizes: [150]
  realizations: 1
  confinements_Pa: [1.0e+6]
