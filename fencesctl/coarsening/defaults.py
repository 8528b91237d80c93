"""Default factors of coarsening, in a module with no imports so that configs and ``--help`` stay light."""

OBSTACLE_FACTOR = 4.0
"""Default tolerance of obstacle contours as a multiple of the free-space one (:mod:`fencesctl.coarsening.vertex_removal`)."""

RELABEL_FACTOR = 10.0
"""Default ``relabel_m`` as a multiple of the tolerance (:mod:`fencesctl.coarsening.vertex_removal`, rule 2)."""
