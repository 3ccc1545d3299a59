name: subc-probe
description: >
  Ch. 5 moduli probes under static uniform boundary conditions (SUBC, lower bound): from the
  SUBC-confined state at sigma_c I, six stress probes (three normal, three shear) and an
  isotropic one, sized to give strains of probe_strain, applied as f_q = sigma . A_q in
  probe_substeps sub-increments over the ramp and held until equilibrium; compliance S^t from
  the applied stress and the ancillary-grid F.
boundary: subc
path: moduli-probe
effects: [friction, cundall_damping]
numerics:
  dt_safety: 0.2
  inertial_number: 1.0e-3
  damping: 0.7              # strong Cundall damping: the hold only has to reach equilibrium
  adaptive_damping: false   # a constant, strong damping settles the small increment fastest
  neighbor_skin: 0.3
  check_interval: 50
  boundary_skin: 0.1
  boundary_every: 0
  probe_strain: 1.0e-4
  probe_ramp_steps: 200
  probe_substeps: 4
  probe_hold_steps: 1000
  # ramp and hold of each half in wave transits of the window at the effective-medium P-wave
  # speed (dem.probes.probe_schedule), where longer than the step counts above.  Measured:
  # 150-215 steps per transit at n = 150-300 (ci, 1 MPa), 230-260 at 1e3 (5 MPa; ~1.3x that
  # at 1 MPa, c_p ~ p^1/6), so ~520 at 1e4 and ~1100 at 1e5 (~ the window's edge): the step
  # counts rule up to ~1e4 grains, the sizes they were tuned on keep their probes exactly (the
  # demo's 1 MPa 1e3 probes with a 1.6x margin), and a 1e5 window keeps 2 transits of hold
  # where 1000 steps would be 0.9
  probe_ramp_transits: 0.4
  probe_hold_transits: 2.0
equilibrium:
  stress_tolerance: 0.005
  # the ratio is averaged over grains in contact; under SUBC the few grains with one or two
  # contacts keep it near 5e-3 to 9e-3 on small aggregates, so the confinement's 1e-2 is the
  # tightest value reached reliably (the minimum hold probe_hold_steps comes first)
  unbalanced_force_tolerance: 1.0e-2
  max_steps: 200000
health:                       # run-health limits (dem.health); a crossed one stops the run
  check_every: 1000           # steps between checks (stage ends and checkpoints are checked too)
  max_lost_atoms: 0
  max_overlap_ratio: 0.5      # overlap / smaller radius: 0.24 at 400 MPa (300 grains), 2 in a blow-up
  max_kinetic_energy_ratio: 0.1   # KE / (p V): jamming transients reach 0.05 at I = 3e-3, a blow-up 2
  max_inertial_number: 1.0e-2     # the quasi-static bound; the servos hold numerics.inertial_number
  max_time_step_ratio: 0.5    # dt / Rayleigh time: dt_safety 0.8 does not settle, 1.0 blows up
  gas_stress_fraction: 0.01   # below this fraction of the reference stress: a gas, I and KE not checked
