"""Everything that reads results: statistics, bounds, energy, HEP model, calibration, figures."""
