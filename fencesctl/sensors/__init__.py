"""fencesctl.sensors."""
