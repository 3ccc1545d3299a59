name: mubc-oedometric
description: >
  Oedometric increment under mixed uniform boundary conditions (MUBC): from the SUBC-confined
  state at sigma_c I, the lateral directions x and y of the alpha-shape boundary grains are
  kinematic at zero velocity (v_x = v_y = 0, their x and y forces taken by the boundary), the
  axial direction z carries the traction f_q = sigma . A_q with sigma_zz = -(1 +
  mubc_stress_increment) sigma_c, raised in probe_substeps over probe_ramp_steps and held until
  equilibrium; lateral strain zero by construction, axial and lateral stresses measured.
boundary: mubc
boundary_settings:
  kinematic_axes: [x, y]      # lateral directions held; z carries the traction
  alpha_radius_factor: 4.0    # alpha = (4 rbar)^2; Yade's alpha for the same surface is ~3.1x this
path: oedometric
effects: [friction, cundall_damping]
numerics:
  dt_safety: 0.2
  inertial_number: 1.0e-3
  damping: 0.7              # strong Cundall damping: the hold only has to reach equilibrium
  adaptive_damping: false   # lateral boundary grains are still, adaptive damping would drop to damping_min
  neighbor_skin: 0.3
  check_interval: 50
  boundary_skin: 0.1
  boundary_every: 0
  probe_ramp_steps: 200
  probe_substeps: 4
  probe_hold_steps: 1000
  mubc_stress_increment: 0.1   # sigma_zz = -1.1 sigma_c
equilibrium:
  stress_tolerance: 0.005
  # the contact-based stress differs from the applied one by at most ~6x this ratio on a
  # few hundred grains (tests/physics/test_mubc_oedometric.py): 1e-3 keeps it under 1 %; the
  # held lateral boundary settles fast (below 1e-4 after the 1000-step hold on 200 grains)
  unbalanced_force_tolerance: 1.0e-3
  max_steps: 200000
health:                       # run-health limits (dem.health); a crossed one stops the run
  check_every: 1000           # steps between checks (stage ends and checkpoints are checked too)
  max_lost_atoms: 0
  max_overlap_ratio: 0.5      # overlap / smaller radius: 0.24 at 400 MPa (300 grains), 2 in a blow-up
  max_kinetic_energy_ratio: 0.1   # KE / (p V): jamming transients reach 0.05 at I = 3e-3, a blow-up 2
  max_inertial_number: 1.0e-2     # the quasi-static bound; the servos hold numerics.inertial_number
  max_time_step_ratio: 0.5    # dt / Rayleigh time: dt_safety 0.8 does not settle, 1.0 blows up
  gas_stress_fraction: 0.01   # below this fraction of the reference stress: a gas, I and KE not checked
