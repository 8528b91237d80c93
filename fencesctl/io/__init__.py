"""fencesctl.io."""
