# Eglin sand: micromechanical statistics of the grains (SI units).
# Source: dissertation Table 5.1 ("Eglin sand parameters used in mesoscale modeling"),
# with the references that table cites in brackets.
name: Eglin sand
particle_diameter:
  distribution: weibull
  shape: 2.59
  scale: 0.428e-3          # m (0.428 mm)
  source: "Table 5.1, Particle Size [34]: Weibull, shape 2.59, scale 0.428 mm (sieve data)"
youngs_modulus:
  distribution: weibull
  shape: 5.48
  scale: 95.9e9            # Pa (95.9 GPa)
  source: "Table 5.1, Young's Modulus [167]: Weibull, shape 5.48, scale 95.9 GPa"
density:
  value: 2720.0            # kg/m^3 (2.72 g/cm^3)
  source: "Table 5.1, Density [34, 168]: 2.72 g/cm^3"
poisson_ratio:
  value: 0.17
  source: "Table 5.1 row 'Shear Stiffness [169, 170]' lists the dimensionless 0.17; it is the grain Poisson ratio"
friction_angle:
  distribution: normal
  mean: 19.1               # degrees
  std: 5.7                 # degrees
  truncate: [1.0, 45.0]    # degrees
  source: "Table 5.1, Angle of Friction [171, 172]: normal, mean 19.1 deg, std 5.7 deg"
  note: "Truncation range chosen, not sourced: it drops the 0.04 % of the normal below 1 deg (a non-physical zero or negative friction) and keeps tan(angle) <= 1; mean changes by < 0.01 deg"
crush_strength:
  sigma0: 36.0e6           # Pa, characteristic stress at 37 % survival
  reference_diameter: 1.36e-3   # m
  weibull_modulus: 2.5
  source: "Table 5.1, Crush Strength [171]: 36 MPa at failure reference diameter 1.36 mm, Weibull modulus 2.5"
restitution:
  value: 0.5
  source: "chosen, not sourced: Table 5.1 gives no restitution; 0.5 is a common value for quartz sand grain collisions and only affects how fast quasi-static runs settle"
