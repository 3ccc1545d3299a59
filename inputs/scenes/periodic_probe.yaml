name: periodic-probe
description: >
  Ch. 3/5 partition-versus-periodic comparison: moduli probes of a periodic cell, the
  periodic counterpart of the KUBC probes. From the periodic-confined state (held fixed
  to equilibrium first), six strain probes (three normal, three shear as cell tilts) and an
  isotropic one of size probe_strain, each prescribed on the cell by fix deform (grains
  carried affinely, then relaxing) over the ramp and held until equilibrium; stiffness C^d
  from the contact virial of the cell and F from the cell matrix. Numerics and tolerances
  are those of the KUBC probe scene, so the two are compared like with like.
boundary: periodic
path: moduli-probe
effects: [friction, cundall_damping]
numerics:
  dt_safety: 0.2
  inertial_number: 1.0e-3
  damping: 0.7              # strong Cundall damping: the hold only has to reach equilibrium
  neighbor_skin: 0.3
  check_interval: 50
  probe_strain: 1.0e-4
  probe_ramp_steps: 200
  probe_hold_steps: 1000
equilibrium:
  stress_tolerance: 0.005
  unbalanced_force_tolerance: 5.0e-3
  max_steps: 200000
