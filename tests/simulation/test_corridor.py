"""Corridor ground truth: distances to the first surface along the normals of the path."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from fencesctl.core.errors import FencesValidationError
from fencesctl.core.transforms import SE2
from fencesctl.simulation.corridor import corridor
from fencesctl.simulation.scenarios import scenario
from fencesctl.simulation.vehicle import Path, arc, line
from fencesctl.simulation.world import World, WorldObject


def test_straight_path_between_a_wall_and_a_kerb() -> None:
    world = World(
        "w",
        (
            WorldObject("wall", "wall", shapely.box(-5, 3.0, 30, 3.3)),
            WorldObject("kerb", "kerb", shapely.box(4, -2.15, 30, -2.0), low=True),  # low objects bound it too
        ),
    )
    path = Path(SE2(0.0, 0.0, 0.0), (line(10.0),))
    c = corridor(path, world, 6.0, step_m=0.5, max_m=10.0)
    np.testing.assert_allclose(c.s_m, np.arange(0.0, 6.01, 0.5))
    np.testing.assert_allclose(c.left_m, 3.0)
    right = np.where(c.x_m >= 4.0, 2.0, np.nan)  # the kerb starts at x = 4
    np.testing.assert_allclose(c.right_m, right)
    np.testing.assert_allclose(c.left_points()[:, 1], 3.0)
    np.testing.assert_allclose(c.right_points()[c.x_m >= 4.0, 1], -2.0)
    np.testing.assert_allclose(c.width_m()[c.x_m >= 4.0], 5.0)


def test_heading_sets_the_sides_and_samples_stop_at_one_lap() -> None:
    world = World("w", (WorldObject("post", "post", shapely.box(-0.1, 4.0, 0.1, 4.2)),))
    path = Path(SE2(0.0, 0.0, 0.0), (arc(2.0, np.pi), arc(2.0, np.pi)))  # a circle around (0, 2)
    c = corridor(path, world, 1000.0, step_m=0.1, max_m=5.0)
    assert c.s_m[-1] == pytest.approx(path.length_m, abs=0.1)
    assert np.all(np.diff(c.s_m) > 0)
    # at the start (heading +x) the post straight ahead on the left at 4 m; on the right nothing
    assert c.left_m[0] == pytest.approx(4.0)
    assert np.isnan(c.right_m[0])


def test_bad_parameters_are_rejected() -> None:
    path = Path(SE2(), (line(1.0),))
    with pytest.raises(FencesValidationError, match="step_m and max_m"):
        corridor(path, World("w", ()), 1.0, step_m=0.0)


def test_street_corridor_runs_between_the_parked_cars() -> None:
    sc = scenario("street")
    c = corridor(sc.path, sc.world, 30.0)
    straight = (c.x_m > 15.0) & (c.x_m < 30.0)
    # the car drives at y = -3: the south cars' flanks at -5.1 or the kerb at -7.0, north ones at 5.1 / 7.0
    assert set(np.round(c.right_m[straight], 6)) <= {2.1, 4.0}
    assert set(np.round(c.left_m[straight], 6)) <= {8.1, 10.0}
