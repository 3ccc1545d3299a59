"""Everything that builds or runs a DEM model of a sand realization."""
