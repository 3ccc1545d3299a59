# The default study: every stage at laptop size (minutes on 2 cores).
# Sized for 15 min on 2 cores: `python benchmarks/run_times.py demo --predict <finished demo run>`
# costs this file's DAG with the CPU time each job took in that run (README, "Set up and run").  Where
# a block runs less than the 240-job demo measured at commit ed70ecc, its comment says what the
# cut saved there (CPU s, Snakemake's samples extrapolated to the jobs' ends) and why.
study: demo
description: Small ab-initio ensembles of Eglin sand at 5 MPa, box and periodic confinement.
material: inputs/materials/eglin_sand.yaml
seed: 20201
source:
  n_grains: 1000000     # the dissertation used 1e8 (paper.yaml)
  chunk: 250000
ensembles:
  sizes: [250, 1000]
  realizations: 3
# one confinement (1 MPa too before: 24 jobs, 243 s): the pressure axis is the finite-strain
# paths' (5 to 100 MPa) and the HEP calibration's; at 1 MPa the 250-grain windows were not
# stationary (SUBC secant K of one realization negative), so that level showed mostly this
confinements_Pa: [5.0e+6]
rve_delta: 0.05
property_bins:
  youngs_modulus: 3
  friction: 3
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
  sizes: [250, 500]
  realizations: 2   # 3 before (12 paths, 320 s): 2 still give each ensemble curve a spread
  start_confinement_Pa: 5.0e+6
  isotropic_levels_Pa: [20.0e+6, 50.0e+6, 100.0e+6]
  unload_levels_Pa: [20.0e+6, 50.0e+6]
  ctc_confinements_Pa: [5.0e+6, 20.0e+6]
  axial_strain: 0.08
  internal_porosity: [0.0, 0.2]   # Figs 5.37-5.38, first size, r0 (0.1 between them: 62 s)
# domain partitioning: the 1000-grain realization r0 at 5 MPa (an ensemble member) cut into 2^3
# subdomains of ~125 grains (one probe job), against 8 periodic cells of 125 grains.  k = 3 (27
# subdomains of ~37 grains and their 8 cells: 25 jobs, 186 s) is left out: 56 of its 108 rows did
# not settle (SUBC does not hold subdomains of tens of grains), so it added nan rows
partition:
  n_grains: 1000
  k: [2]
  realizations: 8
  confinement_Pa: 5.0e+6
accuracy:
  n_grains: 400
  sigma_c_Pa: 1.0e+6
  seed: 20201
  property_bins: {youngs_modulus: 3, friction: 3}
  knee_tolerance: 0.01
  crushing_level_Pa: 50.0e+6
  # three values a knob (four before: 9 jobs, 77 s): the tightest (the errors' reference), the
  # default and the loosest, so each Pareto curve keeps both ends and the default
  knobs:
    numerics.dt_safety: [0.05, 0.2, 0.4]
    numerics.inertial_number: [1.0e-4, 1.0e-3, 3.0e-3]
    numerics.mass_scaling_quantile: [0.0, 0.1, 0.2]
    numerics.damping: [0.05, 0.3, 0.6]
    equilibrium.unbalanced_force_tolerance: [1.0e-3, 1.0e-2, 3.0e-2]
    equilibrium.stress_tolerance: [1.0e-3, 5.0e-3, 1.0e-2]
    property_bins.youngs_modulus: [1, 3, 10]
    property_bins.friction: [1, 3, 10]
    numerics.boundary_skin: [0.025, 0.1, 0.2]
    # alpha = (factor rbar)^2 of the SUBC boundary (and its probes); Yade's alpha for the same
    # surface is ~4x this one for large probes, ~3.1x at (4 rbar)^2 (README, micro-boundaries)
    boundary_settings.alpha_radius_factor: [2.0, 4.0, 8.0]
    crushing.d_min: [0.07e-3, 0.1e-3, 0.15e-3]
  # 4 realizations (16 before: 12 jobs, 86 s): the spread at 2, 3 (the study's count) and 4
  ensemble: {n_grains: 400, sizes: [2, 4], n_boot: 2000, level: 0.95, default: 3}
  scatter_realizations: 3   # the SUBC default run on 3 realizations (4 before: 20 s): the scatter of its moduli
hep:
  library: inputs/hep/dsoil3.yaml
  # the DEM ensemble curves the calibrations read (default n_grains: the largest finite-strain size)
  curves: {isotropic: isotropic_crushing, ctc: ctc_crushing}
  settings:
    pop_size: 60
    n_gen: 100
    seed: 1
    cycle_pressures_Pa: [5.0e+6, 20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6]
    final_pressure_Pa: 400.0e+6
    confinements_Pa: [5.0e+6, 20.0e+6, 50.0e+6, 100.0e+6, 200.0e+6, 400.0e+6]
    sweep_points: 15
benchmark:
  n_grains: 10000
  steps: 1000
  confinement_Pa: 5.0e+6
  mpi_tasks: 1
comminuted:   # ensembles drawn from the crush-up PSD (finite_strain) and probed as the virgin ones
  levels_Pa: [100.0e+6]
  sizes: [250]
  realizations: 2
  confinements_Pa: [5.0e+6]
