name: subc-confine
description: >
  Ch. 3 step 4: the walls of the box-confined realization are replaced by static uniform
  boundary conditions (SUBC, f_q = sigma . A_q on the alpha-shape boundary grains) at
  sigma_c I; the aggregate is held, with adaptive Cundall damping, until equilibrium.
boundary: subc
path: confine
effects: [friction, cundall_damping]
numerics:
  dt_safety: 0.2
  inertial_number: 1.0e-3
  damping: 0.7
  damping_min: 0.2
  adaptive_damping: true
  neighbor_skin: 0.3
  check_interval: 100
  boundary_skin: 0.1
  boundary_every: 0
equilibrium:
  stress_tolerance: 0.005
  unbalanced_force_tolerance: 0.01
  max_steps: 400000
