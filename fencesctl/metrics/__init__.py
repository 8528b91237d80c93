"""fencesctl.metrics."""
