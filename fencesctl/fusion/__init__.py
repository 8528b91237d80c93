"""fencesctl.fusion."""
