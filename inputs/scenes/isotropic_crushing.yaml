name: isotropic-crushing
description: >
  The isotropic path with grain crushing: Weibull strengths with size effect,
  Brazilian criterion, broken grains replaced by rotated Apollonian fragments.
boundary: periodic
path: isotropic
effects: [friction, cundall_damping, crushing]
numerics:
  dt_safety: 0.2
  inertial_number: 1.0e-3
  gas_rate_factor: 50.0
  damping: 0.3
  mass_scaling_quantile: 0.1   # grains below the 10 % radius get density scaled (recorded)
  neighbor_skin: 0.3
  check_interval: 200
  servo_band: 0.2
equilibrium:
  stress_tolerance: 0.005
  unbalanced_force_tolerance: 0.01
  max_steps: 3000000
health:                       # run-health limits (dem.health); a crossed one stops the run
  check_every: 1000           # steps between checks (stage ends and checkpoints are checked too)
  max_lost_atoms: 0
  max_overlap_ratio: 0.5      # overlap / smaller radius: 0.24 at 400 MPa (300 grains), 2 in a blow-up
  max_kinetic_energy_ratio: 0.1   # KE / (p V): jamming transients reach 0.05 at I = 3e-3, a blow-up 2
  max_inertial_number: 1.0e-2     # the quasi-static bound; the servos hold numerics.inertial_number
  max_time_step_ratio: 0.5    # dt / Rayleigh time: dt_safety 0.8 does not settle, 1.0 blows up
  gas_stress_fraction: 0.01   # below this fraction of the reference stress: a gas, I and KE not checked
path_settings:
  unload_fraction: 0.5        # unload to half the level, then reload
  record_every: 200
crushing:
  d_min: 0.10e-3              # m, comminution limit (smallest fragment diameter simulated)
  check_interval: 1000        # steps between breakage checks
  strength_rule: tensile      # sigma_t vs (3/pi) sigma_q: the lab force F = sigma_q D^2 breaks a grain
  density_rule: scale_density # fines' mass given to the kept fragments (mass stays in the DEM)
  limit_rule: dust            # grains with no fragment >= d_min break (own Weibull strength) into booked dust
