"""fencesctl.pipeline."""
