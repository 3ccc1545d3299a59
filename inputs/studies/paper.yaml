# The dissertation's study (ch. 5): meant for a cluster (workflow/profiles/slurm) with MPI ranks.
study: paper
description: Ab-initio ensembles n = 1e3 ... 5e6 at confinements 1-400 MPa from a 1e8-grain source model.
material: inputs/materials/eglin_sand.yaml
seed: 20200
source:
  n_grains: 100000000
  chunk: 5000000
ensembles:
  sizes: [1000, 10000, 100000, 1000000, 5000000]
  realizations: 100
confinements_Pa: [1.0e+6, 5.0e+6, 20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
rve_delta: 0.05
property_bins:
  youngs_modulus: 5
  friction: 5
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
mpi:
  tasks: 16
  min_grains: 100000
finite_strain:
  sizes: [10000]
  realizations: 100
  start_confinement_Pa: 5.0e+6
  isotropic_levels_Pa: [20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
  unload_levels_Pa: [5.0e+6, 20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
  ctc_confinements_Pa: [5.0e+6, 20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
  axial_strain: 0.15
  # energy audit (~80 % on a path's run time) on 10 of the 100 realizations of every path,
  # crushing included: the ensemble books' mean and spread (tables/energy_books_ensemble.csv)
  energy_audit_realizations: 10
  internal_porosity: [0.0, 0.1, 0.2]   # Figs 5.37-5.38, first size, r0
  # Table 5.2: comminuted PSDs of 1e3, 1e4 and 1e5 grains at 20 MPa, of 1e3 and 1e4 at 50-400 MPa
  # (seven rows). 10 realizations of 1e5 pool 1e6 grains, as many as the 100 of 1e4.
  comminution_sizes:
    - {n_grains: 1000, top_level_Pa: 400.0e+6, realizations: 100}
    - {n_grains: 100000, top_level_Pa: 20.0e+6, realizations: 10}
# domain partitioning (Figs 3.8-3.9): the largest realization cut into 8^3 subdomains of
# ~9800 grains and 17^3 of ~1000, against 100 periodic cells of the same grain count each
partition:
  n_grains: 5000000
  k: [8, 17]
  subdomains_per_job: 64   # k = 8: 8 jobs of 64 subdomains (~9800 grains), k = 17: 77 jobs (~1000 grains)
  realizations: 100
  confinement_Pa: 5.0e+6
accuracy:
  n_grains: 10000
  sigma_c_Pa: 5.0e+6
  seed: 20200
  property_bins: {youngs_modulus: 5, friction: 5}
  knee_tolerance: 0.01
  crushing_level_Pa: 100.0e+6
  knobs:
    numerics.dt_safety: [0.05, 0.1, 0.2, 0.4]
    numerics.inertial_number: [1.0e-4, 3.0e-4, 1.0e-3, 3.0e-3]
    numerics.mass_scaling_quantile: [0.0, 0.05, 0.1, 0.2]
    numerics.damping: [0.05, 0.15, 0.3, 0.6]
    equilibrium.unbalanced_force_tolerance: [1.0e-3, 3.0e-3, 1.0e-2, 3.0e-2]
    equilibrium.stress_tolerance: [1.0e-3, 2.0e-3, 5.0e-3, 1.0e-2]
    property_bins.youngs_modulus: [1, 3, 5, 10]
    property_bins.friction: [1, 3, 5, 10]
    numerics.boundary_skin: [0.025, 0.05, 0.1, 0.2]
    # alpha = (factor rbar)^2 of the SUBC boundary (and its probes); Yade's alpha for the same
    # surface is ~4x this one for large probes, ~3.1x at (4 rbar)^2 (README, micro-boundaries)
    boundary_settings.alpha_radius_factor: [2.0, 4.0, 8.0]
    crushing.d_min: [0.05e-3, 0.07e-3, 0.1e-3, 0.15e-3]
  ensemble: {n_grains: 10000, sizes: [2, 4, 8, 16, 32], n_boot: 2000, level: 0.95, default: 8}
  scatter_realizations: 8   # the SUBC default run on 8 realizations: the scatter of its moduli
hep:
  library: inputs/hep/dsoil3.yaml
  # the DEM ensemble curves the calibrations read (default n_grains: the largest finite-strain size)
  curves: {isotropic: isotropic_crushing, ctc: ctc_crushing}
  settings:
    pop_size: 200
    n_gen: 300
    seed: 1
    cycle_pressures_Pa: [5.0e+6, 20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6]
    final_pressure_Pa: 400.0e+6
    confinements_Pa: [5.0e+6, 20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
    n_workers: 0
benchmark:
  n_grains: 100000
  steps: 1000
  confinement_Pa: 5.0e+6
  mpi_tasks: 16
comminuted:   # ensembles drawn from the crush-up PSD (finite_strain) and probed as the virgin ones
  levels_Pa: [20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
  sizes: [1000, 10000, 100000, 1000000, 5000000]
  realizations: 100
  confinements_Pa: [20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
  pair_with_levels: true     # Figs 5.26-5.35: the PSD comminuted at L homogenized at the confinement L
