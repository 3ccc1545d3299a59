# Simple HEP library fit DSOIL3 ("DSOIL3 - Clayey Sand 26.5% AFV", Material 123 of the Epic
# HEP library), the starting point of the calibration (dissertation ch. 6, Table 6.1).
# Values are kept in the source's units (Mbar, 1/Mbar) and converted once to SI by
# analysis.hep.load_params (1 Mbar = 1e11 Pa exactly). Table 6.2/6.3 list the same library
# values in MPa (e.g. ASUBC 20600 MPa, ASUB1 140 MPa, SHEARMAX 100000 MPa, yield 410 MPa).
# Symbols refer to eqs. 3.38-3.62 of ch. 3.
name: DSOIL3
source: "Dissertation (2020), ch. 6 Table 6.1; equations of ch. 3 'Hybrid-Elastic-Plastic Models'"

options:
  region1_enabled:
    value: true
    note: "Region 1 elastic toe on (eq. 3.39); with PSUB1 = 0 it has zero width (mu1 = P1/K0 = 0)"
  region2_fit_type:
    value: 2
    note: "Type 2 two-segment power fit (eqs. 3.43-3.47): Table 6.1 gives a point 2 (ASUB2, PSUB2, USUB2)"
  unload_option:
    value: toes
    note: "parallel unloading toes (eq. 3.50); 'fan' = linear unloading fans; chosen, not sourced"
  reload_option:
    value: 2
    note: "reload on the chord (P_min, mu_min) -> (P_max, mu_max), eqs. 3.53-3.55; 1 = along the unloading curve; chosen, not sourced"
  local_bulk_modulus_form:
    value: one_minus_mu
    note: "B = (1 - mu) dP/dmu as printed in eq. 3.62 ('one_plus_mu' = rho dP/drho)"
  energy_term_enabled:
    value: false
    note: "energy-dependent term P_e of eqs. 3.35-3.37 off for quasi-static paths"

parameters:
  ASUBC:  {value: 0.206,   unit: Mbar,   field: K_c,  symbol: K_c, description: "Bulk modulus at void closure (slope dP/dmu at mu_c)", provenance: "Table 6.1"}
  ASUB0:  {value: 0.0109,  unit: Mbar,   field: K_0,  symbol: K_0, description: "Initial bulk modulus (Region 1 slope, eq. 3.39)", provenance: "Table 6.1"}
  ASUB1:  {value: 0.0014,  unit: Mbar,   field: K_1,  symbol: K_1, description: "Bulk modulus at point 1 (slope at mu1, eq. 3.43)", provenance: "Table 6.1"}
  PSUBC:  {value: 0.00502, unit: Mbar,   field: P_c,  symbol: P_c, description: "Pressure at void closure", provenance: "Table 6.1"}
  PSUB1:  {value: 0.0,     unit: Mbar,   field: P_1,  symbol: P_1, description: "Pressure at point 1 (end of Region 1; mu1 = P1/K0)", provenance: "Table 6.1"}
  USUBC:  {value: 0.385,   unit: "-",    field: mu_c, symbol: mu_c, description: "Bulk strain (compression mu) at void closure", provenance: "Table 6.1"}
  ASUB2:  {value: 0.032,   unit: Mbar,   field: K_2,  symbol: K_2, description: "Bulk modulus at point 2", provenance: "Table 6.1"}
  PSUB2:  {value: 0.00259, unit: Mbar,   field: P_2,  symbol: P_2, description: "Pressure at point 2", provenance: "Table 6.1"}
  USUB2:  {value: 0.333,   unit: "-",    field: mu_2, symbol: mu_2, description: "Bulk strain (compression mu) at point 2", provenance: "Table 6.1"}
  VCURL:  {value: 0.327,   unit: "-",    field: nu_load, symbol: nu_l, description: "Loading Poisson's ratio (Table 6.3 prints unit MPa; it is dimensionless)", provenance: "Table 6.1"}
  SHRMAX: {value: 1.0,     unit: Mbar,   field: G_max, symbol: G_max, description: "Maximum shear modulus (eq. 3.61); SHEARMAX 100000 MPa in Table 6.3", provenance: "Table 6.1"}
  ASUB1_YIELD: {value: 0.0041, unit: Mbar, field: A, symbol: A, description: "Maximum yield stress, A of eq. 3.59 (Table 6.1 labels it 'ASUB1' too; a different constant from the bulk ASUB1)", provenance: "Table 6.1"}
  BSUB0:  {value: -489.0,  unit: 1/Mbar, field: B_0, symbol: B_0, description: "Yield curve transition rate, B_0 of eq. 3.59", provenance: "Table 6.1"}

chosen:
  REGION3_B:
    {value: 1.0, unit: Mbar, field: B_3, symbol: B, description: "Quadratic coefficient of Region 3 (eq. 3.48)", note: "chosen, not sourced: stiffening beyond void closure of the order of K_c"}
  UNLOAD_K0:
    {value: 0.03, unit: Mbar, field: K_unload_0, symbol: K_u0, description: "Initial unloading slope for mu_max -> 0; K_t interpolates linearly to K_c at mu_c and is raised to the virgin slope where lower", note: "chosen, not sourced: about 3 x ASUB0, sands unload several times stiffer than they load"}
  UNLOAD_TOE:
    {value: 0.01, unit: Mbar, field: K_toe, symbol: K_s, description: "Slope of the parallel unloading toes at zero pressure (eq. 3.50); capped at K_t; also K_r of eq. 3.56", note: "chosen, not sourced"}
  UNLOAD_BETA:
    {value: 2.0, unit: "-", field: beta, symbol: beta, description: "Exponent of the unloading curve (eq. 3.50); gamma of eq. 3.58 after full compaction", note: "chosen, not sourced: fixes the zero-pressure intercept mu_s through eq. 3.52"}
  TENSION_CUTOFF:
    {value: 0.0, unit: Mbar, field: tension_cutoff, symbol: P_t, description: "Largest tensile pressure magnitude (dry sand)", note: "chosen, not sourced"}
  YIELD_AT_ZERO_PRESSURE:
    {value: 0.0, unit: Mbar, field: Y_0, symbol: "A - C", description: "Yield stress at p = 0; C = A - Y_0 in eq. 3.59", note: "chosen, not sourced: cohesionless sand, C = A"}
  VCURU:
    {value: 0.25, unit: "-", field: nu_unload, symbol: nu_u, description: "Unloading Poisson's ratio", note: "chosen, not sourced"}
  ENERGY_A:
    {value: 0.5, unit: "-", field: a_e, symbol: a, description: "Constant a of eq. 3.36 (used only with energy_term_enabled)", note: "chosen, not sourced: Tillotson-like value"}
  ENERGY_B:
    {value: 1.5, unit: "-", field: b_e, symbol: b, description: "Constant b of eq. 3.37 (used only with energy_term_enabled)", note: "chosen, not sourced: Tillotson-like value"}
  ENERGY_E0:
    {value: 1.0e+7, unit: J/kg, field: e_0, symbol: e_0, description: "Constant e_0 of eq. 3.37 (used only with energy_term_enabled)", note: "chosen, not sourced"}
  RHO0:
    {value: 2000.0, unit: kg/m^3, field: rho_0, symbol: rho_0, description: "Initial density (enters only the energy term)", note: "chosen, not sourced: typical clayey sand"}
