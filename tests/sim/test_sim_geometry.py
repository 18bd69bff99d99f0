from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import geometry
from sim.geometry import MANEUVERS, box_corners, box_gap, lane_path, on_road


@pytest.mark.parametrize("side", ["south", "opposite", "left", "right"])
@pytest.mark.parametrize("maneuver", MANEUVERS)
def test_lane_paths_are_continuous_on_the_road_and_project_back(side: str, maneuver: str) -> None:
    path = lane_path(side, maneuver, 20.0, 30.0)
    previous = path.point(0.0)
    for s in np.arange(0.25, path.length, 0.25):
        x, y, heading = path.point(float(s))
        assert math.hypot(x - previous[0], y - previous[1]) == pytest.approx(0.25, abs=1e-3)
        assert abs(heading - previous[2]) < 0.1
        assert on_road(x, y)
        assert path.project(x, y) == pytest.approx(s, abs=1e-6)
        assert path.project(x, y, near=float(s) - 0.25) == pytest.approx(s, abs=1e-6)
        previous = (x, y, heading)


def test_the_ego_starts_in_its_lane_at_the_distance_and_ends_past_its_exit() -> None:
    for maneuver in MANEUVERS:
        path = lane_path("south", maneuver, 17.0, 30.0)
        assert path.point(0.0) == (geometry.LANE_CENTRE, -geometry.HALF_ROAD - 17.0, math.pi / 2)
        gx, gy = geometry.exit_point(maneuver, 25.0)
        x, y, _ = path.point(path.project(gx, gy))
        assert math.hypot(x - gx, y - gy) < 1e-9


def test_the_road_surface() -> None:
    assert on_road(0.0, -50.0) and on_road(50.0, 0.0) and on_road(0.0, 0.0)
    assert not on_road(geometry.HALF_ROAD + 0.1, -20.0)
    # The rounded corner: on the road next to the box, off it at the corner of the kerbs' square.
    corner = geometry.HALF_ROAD + geometry.CURB_RADIUS
    assert on_road(geometry.HALF_ROAD + 0.5, geometry.HALF_ROAD + 0.5)
    assert not on_road(corner - 0.5, corner - 0.5)


def _brute_gap(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    def outline(pose: tuple[float, float, float]) -> np.ndarray:
        corners = np.array(box_corners(*pose))
        t = np.linspace(0.0, 1.0, 200)[:, None]
        return np.concatenate([corners[i] + t * (corners[(i + 1) % 4] - corners[i]) for i in range(4)])

    pa, pb = outline(a), outline(b)
    return float(np.sqrt(((pa[:, None, :] - pb[None, :, :]) ** 2).sum(-1)).min())


poses = st.tuples(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0), st.floats(-math.pi, math.pi))


@settings(max_examples=60, deadline=None)
@given(poses, poses)
def test_gap_is_the_distance_between_the_boxes(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> None:
    gap = box_gap(*a, *b)
    assert gap == pytest.approx(box_gap(*b, *a), abs=1e-9)
    if gap > 0.0:
        assert gap == pytest.approx(_brute_gap(a, b), abs=0.02)
    else:
        # Overlapping: some corner lies inside the other box, or the outlines cross.
        assert _brute_gap(a, b) < 0.02


def test_gap_signs_and_penetration_depth() -> None:
    along = geometry.CAR_LENGTH
    assert box_gap(0.0, 0.0, 0.0, along + 1.0, 0.0, 0.0) == pytest.approx(1.0)
    assert box_gap(0.0, 0.0, 0.0, along - 0.5, 0.0, 0.0) == pytest.approx(-0.5)
    assert box_gap(0.0, 0.0, 0.0, along, 0.0, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert box_gap(0.0, 0.0, 0.0, 0.0, 0.0, 1.0) < -geometry.CAR_WIDTH / 2
    # Corner to corner at 45 degrees: Euclidean, not the separation along one axis.
    hl, hw = geometry.CAR_LENGTH / 2, geometry.CAR_WIDTH / 2
    assert box_gap(0.0, 0.0, 0.0, 2 * hl + 3.0, 2 * hw + 4.0, 0.0) == pytest.approx(5.0)
