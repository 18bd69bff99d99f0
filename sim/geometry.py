"""The intersection's layout and the lane paths the cars follow.

Coordinates are metres, x east, y north, the centre of the intersection at the origin. Two roads cross:
one lane each way, right-hand traffic. Every approach is the southern approach (driving north) turned by
a multiple of a quarter turn, so the layout has one definition per maneuver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LANE_WIDTH = 3.75
HALF_ROAD = LANE_WIDTH
"""Half the road's width: the intersection's box is |x| <= HALF_ROAD, |y| <= HALF_ROAD."""
LANE_CENTRE = LANE_WIDTH / 2
CURB_RADIUS = 5.0
"""Radius of the rounded road edge at each corner."""
BUILDING_SETBACK = 7.0
"""Distance from the road edge to the buildings at the corners (pavement and front yards)."""
BUILDING_EXTENT = 90.0
"""Outer edge of the buildings (|x| and |y|)."""
EXIT_LENGTH = 30.0
"""The ego's goal lies this far beyond the intersection's box along its exit road."""

CAR_LENGTH = 4.5
CAR_WIDTH = 1.9
WHEELBASE = 2.7

RIGHT_TURN_RADIUS = 7.0
LEFT_TURN_RADIUS = HALF_ROAD + LANE_CENTRE
"""A left turn's arc is centred on the near corner of the box on the far side, so it starts and ends on
the box's edge."""

MANEUVERS = ("straight", "left", "right")
SIDES = ("opposite", "left", "right")
_QUARTER_TURNS = {"south": 0, "opposite": 2, "left": 3, "right": 1}
"""Quarter turns (counter-clockwise) that take the southern approach to each approach. 'left' is the
ego's left: the ado comes from the west, driving east."""


@dataclass(frozen=True, slots=True)
class Line:
    x0: float
    y0: float
    heading: float
    length: float


@dataclass(frozen=True, slots=True)
class Arc:
    cx: float
    cy: float
    radius: float
    start_angle: float
    sweep: float
    """Signed: positive turns left (counter-clockwise)."""

    @property
    def length(self) -> float:
        return self.radius * abs(self.sweep)


Segment = Line | Arc

_COS = (1.0, 0.0, -1.0, 0.0)
_SIN = (0.0, 1.0, 0.0, -1.0)


def _rotate_point(x: float, y: float, quarter_turns: int) -> tuple[float, float]:
    c, s = _COS[quarter_turns % 4], _SIN[quarter_turns % 4]
    return c * x - s * y, s * x + c * y


def _rotate_segment(segment: Segment, quarter_turns: int) -> Segment:
    turn = ((quarter_turns + 2) % 4 - 2) * (math.pi / 2)  # in [-pi, pi/2], so headings stay small
    if isinstance(segment, Line):
        x0, y0 = _rotate_point(segment.x0, segment.y0, quarter_turns)
        return Line(x0, y0, segment.heading + turn, segment.length)
    cx, cy = _rotate_point(segment.cx, segment.cy, quarter_turns)
    return Arc(cx, cy, segment.radius, segment.start_angle + turn, segment.sweep)


class Path:
    """A lane path of lines and arcs, parameterised by arc length s from its start."""

    __slots__ = ("_ends", "_starts", "length", "segments")

    def __init__(self, segments: tuple[Segment, ...]) -> None:
        self.segments = segments
        starts: list[float] = []
        total = 0.0
        for segment in segments:
            starts.append(total)
            total += segment.length
        self._starts = tuple(starts)
        self._ends = (*starts[1:], total)
        self.length = total

    def rotated(self, quarter_turns: int) -> Path:
        return Path(tuple(_rotate_segment(s, quarter_turns) for s in self.segments))

    def segment_start(self, index: int) -> float:
        return self._starts[index]

    def turn(self) -> tuple[float, float, float] | None:
        """(start, end, radius) of the path's arc, or None for a straight path."""
        for segment, start, end in zip(self.segments, self._starts, self._ends, strict=True):
            if isinstance(segment, Arc):
                return start, end, segment.radius
        return None

    def point(self, s: float) -> tuple[float, float, float]:
        """(x, y, heading) at arc length s; beyond either end the end segment is extended."""
        segments = self.segments
        index = len(segments) - 1
        for i, end in enumerate(self._ends):
            if s < end:
                index = i
                break
        u = s - self._starts[index]
        segment = segments[index]
        if isinstance(segment, Line):
            c, si = math.cos(segment.heading), math.sin(segment.heading)
            return segment.x0 + u * c, segment.y0 + u * si, segment.heading
        turn = 1.0 if segment.sweep > 0 else -1.0
        angle = segment.start_angle + turn * u / segment.radius
        x = segment.cx + segment.radius * math.cos(angle)
        y = segment.cy + segment.radius * math.sin(angle)
        return x, y, angle + turn * (math.pi / 2)

    def project(self, x: float, y: float, *, near: float | None = None) -> float:
        """Arc length of the path point nearest to (x, y); with `near`, only segments within a few
        metres of that arc length are considered (a car's progress from one step to the next)."""
        best_s = 0.0
        best_d = math.inf
        for segment, start, end in zip(self.segments, self._starts, self._ends, strict=True):
            if near is not None and (end < near - 5.0 or start > near + 5.0):
                continue
            if isinstance(segment, Line):
                c, si = math.cos(segment.heading), math.sin(segment.heading)
                u = min(max((x - segment.x0) * c + (y - segment.y0) * si, 0.0), segment.length)
                px, py = segment.x0 + u * c, segment.y0 + u * si
            else:
                turn = 1.0 if segment.sweep > 0 else -1.0
                angle = math.atan2(y - segment.cy, x - segment.cx)
                offset = ((angle - segment.start_angle) * turn + math.pi) % (2 * math.pi) - math.pi
                u = min(max(offset, 0.0), abs(segment.sweep)) * segment.radius
                a = segment.start_angle + turn * u / segment.radius
                px, py = segment.cx + segment.radius * math.cos(a), segment.cy + segment.radius * math.sin(a)
            d = (px - x) ** 2 + (py - y) ** 2
            if d < best_d:
                best_d, best_s = d, start + u
        return best_s

    def sample(self, spacing: float) -> tuple[list[float], list[float], list[float]]:
        """Points every `spacing` metres from s = 0 (x, y and heading lists)."""
        count = int(self.length / spacing) + 1
        xs, ys, hs = [], [], []
        for i in range(count):
            x, y, h = self.point(i * spacing)
            xs.append(x)
            ys.append(y)
            hs.append(h)
        return xs, ys, hs


def _southern_path(maneuver: str, distance: float, exit_length: float) -> Path:
    """The path of a car whose centre starts `distance` metres south of the box, driving north."""
    x0, y0 = LANE_CENTRE, -HALF_ROAD - distance
    north = math.pi / 2
    if maneuver == "straight":
        return Path((Line(x0, y0, north, distance + 2 * HALF_ROAD + exit_length),))
    if maneuver == "right":
        r = RIGHT_TURN_RADIUS
        turn_y = -LANE_CENTRE - r
        return Path(
            (
                Line(x0, y0, north, turn_y - y0),
                Arc(LANE_CENTRE + r, turn_y, r, math.pi, -math.pi / 2),
                Line(LANE_CENTRE + r, -LANE_CENTRE, 0.0, HALF_ROAD + exit_length - (LANE_CENTRE + r)),
            )
        )
    if maneuver == "left":
        r = LEFT_TURN_RADIUS
        return Path(
            (
                Line(x0, y0, north, distance),
                Arc(-HALF_ROAD, -HALF_ROAD, r, 0.0, math.pi / 2),
                Line(-HALF_ROAD, LANE_CENTRE, math.pi, exit_length),
            )
        )
    raise ValueError(f"unknown maneuver {maneuver!r}; known: {', '.join(MANEUVERS)}")


def lane_path(side: str, maneuver: str, distance: float, exit_length: float) -> Path:
    """The path from `distance` metres before the box on approach `side` ('south' for the ego), through
    `maneuver`, to `exit_length` metres beyond the box."""
    return _southern_path(maneuver, distance, exit_length).rotated(_QUARTER_TURNS[side])


def turn_window(path: Path, lateral_accel: float) -> tuple[float, float, float] | None:
    """(start, end, speed) of the path's turn, the speed at which it is taken at `lateral_accel`;
    None for a straight path."""
    turn = path.turn()
    if turn is None:
        return None
    start, end, radius = turn
    return start, end, math.sqrt(lateral_accel * radius)


def exit_point(maneuver: str, beyond: float) -> tuple[float, float]:
    """The point on the southern approach's exit lane `beyond` metres past the box, for `maneuver`."""
    if maneuver == "straight":
        return LANE_CENTRE, HALF_ROAD + beyond
    if maneuver == "left":
        return -HALF_ROAD - beyond, LANE_CENTRE
    if maneuver == "right":
        return HALF_ROAD + beyond, -LANE_CENTRE
    raise ValueError(f"unknown maneuver {maneuver!r}; known: {', '.join(MANEUVERS)}")


def on_road(x: float, y: float) -> bool:
    """Whether a point lies on the road surface (either road, or a rounded corner)."""
    ax, ay = abs(x), abs(y)
    if ax <= HALF_ROAD or ay <= HALF_ROAD:
        return True
    corner = HALF_ROAD + CURB_RADIUS
    if ax >= corner or ay >= corner:
        return False
    return (corner - ax) ** 2 + (corner - ay) ** 2 >= CURB_RADIUS**2


def buildings() -> list[list[tuple[float, float]]]:
    """The corner buildings, one square block per corner, as lists of corners."""
    near = HALF_ROAD + BUILDING_SETBACK
    far = BUILDING_EXTENT
    return [
        [(sx * near, sy * near), (sx * far, sy * near), (sx * far, sy * far), (sx * near, sy * far)]
        for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]


def box_corners(x: float, y: float, heading: float) -> tuple[tuple[float, float], ...]:
    """The four corners of a car's box, counter-clockwise."""
    c, s = math.cos(heading), math.sin(heading)
    hl, hw = CAR_LENGTH / 2, CAR_WIDTH / 2
    return tuple(
        (x + c * lx - s * ly, y + s * lx + c * ly) for lx, ly in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
    )


def box_gap(x1: float, y1: float, h1: float, x2: float, y2: float, h2: float) -> float:
    """Signed clearance between two car boxes: the distance between them when apart, minus the
    penetration depth (the smallest separating translation) when they overlap."""
    hl, hw = CAR_LENGTH / 2, CAR_WIDTH / 2
    c1, s1 = math.cos(h1), math.sin(h1)
    c2, s2 = math.cos(h2), math.sin(h2)
    dx, dy = x2 - x1, y2 - y1
    cr = c1 * c2 + s1 * s2  # cos and sin of the relative heading
    sr = s2 * c1 - c2 * s1
    # Each centre in the other's frame.
    u1, v1 = dx * c1 + dy * s1, dy * c1 - dx * s1
    u2, v2 = -(dx * c2 + dy * s2), dx * s2 - dy * c2
    # Separating-axis test on the four box axes: each box's extent projected on the other's axes.
    acr, asr = abs(cr), abs(sr)
    reach_long = hl + hl * acr + hw * asr
    reach_lat = hw + hl * asr + hw * acr
    overlap = min(reach_long - abs(u1), reach_lat - abs(v1), reach_long - abs(u2), reach_lat - abs(v2))
    if overlap >= 0.0:
        return -overlap
    # Apart: the nearest points include a corner of one box; measure every corner to the other box.
    lx, ly, wx, wy = hl * cr, hl * sr, -hw * sr, hw * cr  # box 2's half axes in box 1's frame
    f = _corner_to_box
    a, b, c, d = u1 + lx, v1 + ly, u1 - lx, v1 - ly
    e, g, h, k = u2 + lx, v2 - ly, u2 - lx, v2 + ly  # box 1's corners in box 2's frame
    return min(
        f(a + wx, b + wy),
        f(a - wx, b - wy),
        f(c + wx, d + wy),
        f(c - wx, d - wy),
        f(e - wx, g + wy),
        f(e + wx, g - wy),
        f(h - wx, k + wy),
        f(h + wx, k - wy),
    )


def _corner_to_box(px: float, py: float) -> float:
    """Distance from a point, in a car's frame, to the car's box."""
    ex = abs(px) - CAR_LENGTH / 2
    ey = abs(py) - CAR_WIDTH / 2
    if ex <= 0.0:
        return ey
    if ey <= 0.0:
        return ex
    return math.hypot(ex, ey)
