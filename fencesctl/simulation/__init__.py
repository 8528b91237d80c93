"""fencesctl.simulation."""
