name: periodic-confine
description: >
  The same realization confined in a periodic cell (no walls): grains placed loose in the
  cell, the cell shrunk by fix deform/pressure on each normal stress component toward
  sigma_c, the strain rate capped by the scene's inertial number, held until equilibrium.
boundary: periodic
path: confine
effects: [friction, cundall_damping]
numerics:
  dt_safety: 0.2
  inertial_number: 1.0e-3
  gas_rate_factor: 50.0
  damping: 0.3
  mass_scaling_quantile: 0.1   # grains below the 10 % radius get density scaled (recorded)
  neighbor_skin: 0.3
  check_interval: 200
  initial_solid_fraction: 0.30
  target_solid_fraction: 0.60
  servo_band: 0.2
equilibrium:
  stress_tolerance: 0.005
  unbalanced_force_tolerance: 0.01
  max_steps: 3000000
