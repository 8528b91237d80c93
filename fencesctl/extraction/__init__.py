"""fencesctl.extraction."""
