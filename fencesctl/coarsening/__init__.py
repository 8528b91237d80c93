"""Adaptive coarsening: Fences to a tolerance or a byte budget, in the safe direction (pure numpy/shapely).

* :func:`coarsen` removes vertices while every removed one stays within ``tolerance_m``;
  free space only shrinks, ``sigma_m`` grows to cover what was removed, labels survive
  (:mod:`fencesctl.coarsening.vertex_removal`).
* :func:`coarsen_to_budget` finds the smallest tolerance whose set fits a byte budget
  (:mod:`fencesctl.coarsening.budget`).
* :func:`cdr_nbytes` is the exact size of a set as the ``fencesctl_msgs/msg/Fences`` message.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fencesctl.core.lazy import lazy_attributes

if TYPE_CHECKING:  # names load their module on first use (PEP 562): configs and --help stay light
    from fencesctl.coarsening.budget import MIN_TOLERANCE_M, BudgetResult, coarsen_to_budget
    from fencesctl.coarsening.size import cdr_nbytes, cdr_nbytes_for
    from fencesctl.coarsening.vertex_removal import (
        CONTACT_M,
        OBSTACLE_FACTOR,
        RELABEL_FACTOR,
        Coarsening,
        coarsen,
        coarsen_detailed,
    )

_LAZY: dict[str, str] = {
    "MIN_TOLERANCE_M": "budget",
    "BudgetResult": "budget",
    "coarsen_to_budget": "budget",
    "cdr_nbytes": "size",
    "cdr_nbytes_for": "size",
    "CONTACT_M": "vertex_removal",
    "OBSTACLE_FACTOR": "defaults",
    "RELABEL_FACTOR": "defaults",
    "Coarsening": "vertex_removal",
    "coarsen": "vertex_removal",
    "coarsen_detailed": "vertex_removal",
}


__getattr__ = lazy_attributes(__name__, _LAZY)


__all__ = [
    "CONTACT_M",
    "MIN_TOLERANCE_M",
    "OBSTACLE_FACTOR",
    "RELABEL_FACTOR",
    "BudgetResult",
    "Coarsening",
    "cdr_nbytes",
    "cdr_nbytes_for",
    "coarsen",
    "coarsen_detailed",
    "coarsen_to_budget",
]
