# Issue 17, part 4: the bound ratios and the RVE estimate against n at 5 MPa, up to 1e5 grains.
# Run its homogenization chain only (box -> SUBC -> KUBC/SUBC probes -> bound ratios, RVE, the
# Fig 5.4-like bound_ratios.png):
#   snakemake --cores 2 --configfile inputs/studies/scaling.yaml homogenization subc_summary
# (the default target `all` would add the periodic cells of every size, the finite-strain, HEP
# and accuracy stages; their blocks below are the ci study's, kept only because a study needs them).
# Its 1e3 part alone: add --config 'ensembles={sizes: [1000], realizations: 8}'.
study: scaling
description: Virgin ensembles n = 1e3, 1e4, 1e5 at 5 MPa, box -> SUBC -> KUBC/SUBC probes; bound ratios and RVE versus n.
material: inputs/materials/eglin_sand.yaml
seed: 20217
source:
  n_grains: 1000000     # drawn with replacement (dem.cloud.draw_realization); as the demo's
  chunk: 250000
ensembles:
  sizes: [1000, 10000, 100000]
  # Realizations per size.  The scatter of an apparent modulus falls about as n^-1/2 (the
  # window averages ~n independent grains): the demo's three 1e3 realizations spread E's
  # ratio over 1.75-2.47 (~15 %), so ~5 % at 1e4 and ~1.5 % at 1e5.  8 / 4 / 2 give a standard
  # error of the mean ratio of ~5 %, ~2.5 % and ~1 %, all at or below rve_delta, and at least
  # two at every size for a scatter; while one realization costs ~n^4/3 (cost model), so the
  # 1e5 pair is ~85 % of the study's time.  On this 2-core machine: 1e3 ~1.5 min each, 1e4
  # ~9 min each (issue 17's trial run), 1e5 ~3 h each (9 min x 10^4/3): about 6.8 h in all.
  realizations: [8, 4, 2]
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
# both cores from 5e3 grains on (the 1e4 and 1e5 runs); 1e3 runs are faster on one rank each,
# two at a time
mpi:
  tasks: 2
  min_grains: 5000
finite_strain:
  sizes: [150]
  realizations: 2
  start_confinement_Pa: 1.0e+6
  isotropic_levels_Pa: [5.0e+6, 20.0e+6]
  unload_levels_Pa: [5.0e+6]
  ctc_confinements_Pa: [5.0e+6]
  axial_strain: 0.03
  internal_porosity: [0.0]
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
