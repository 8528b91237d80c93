"""The true drivable corridor along a driven path (ground truth for the corridor function).

At samples ``step_m`` apart along the path (one lap at most: a closed path driven in loops
repeats the same corridor), one ray is cast along the left normal of the heading and one
along the right normal against every object edge of the world (low objects included: a kerb
bounds the corridor although the LiDAR plane passes over it). The hit distances are the
corridor's half-widths; see :class:`fencesctl.core.truth.Corridor`.
"""

from __future__ import annotations

import math

import numpy as np

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.truth import Corridor
from fencesctl.simulation.raycast import cast_rays
from fencesctl.simulation.vehicle import Path
from fencesctl.simulation.world import World


def corridor(path: Path, world: World, driven_m: float, *, step_m: float = 0.5, max_m: float = 20.0) -> Corridor:
    """The corridor of ``world`` along the first ``driven_m`` metres of ``path`` (same frame).

    Args:
        path: the driven path (base_link).
        world: the objects.
        driven_m: distance driven, metres; samples cover ``[0, min(driven_m, path length)]``.
        step_m: arc-length spacing of the samples, metres.
        max_m: search distance to each side, metres (no obstacle within it: NaN).

    Raises:
        FencesValidationError: for a non-positive ``step_m`` or ``max_m``.
    """
    if not (math.isfinite(step_m) and step_m > 0 and math.isfinite(max_m) and max_m > 0):
        msg = f"corridor: step_m and max_m must be finite and > 0, got {step_m!r}, {max_m!r}"
        raise FencesValidationError(msg)
    end = min(max(driven_m, 0.0), path.length_m)
    s = np.arange(0.0, end + 0.5 * step_m, step_m)
    s = s[s <= end + 1e-9]
    poses = path.poses_at(s)
    m = s.size
    origins = np.concatenate([poses[:, :2], poses[:, :2]])
    angles = np.concatenate([poses[:, 2] + 0.5 * math.pi, poses[:, 2] - 0.5 * math.pi])
    dist, _ = cast_rays(origins, angles, world.edges_m, max_range_m=max_m)
    dist = np.where(np.isfinite(dist), dist, np.nan)
    return Corridor(
        s_m=s,
        x_m=poses[:, 0],
        y_m=poses[:, 1],
        yaw_rad=poses[:, 2],
        left_m=dist[:m],
        right_m=dist[m:],
        max_m=max_m,
    )
