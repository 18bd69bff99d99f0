"""One episode of the intersection in pymunk: the ego, the ado, the buildings that block the view.

Both cars are kinematic bodies driven by velocity, several substeps per 20 Hz control step (one
substep misses grazing contacts). The ego follows a kinematic bicycle model; the ado follows its lane
path at its own speed profile and never yields. pymunk integrates the motion and reports contacts; the
signed clearance between the two boxes is computed exactly in `geometry.box_gap`.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import Literal

import numpy as np
import pymunk

from sim import geometry
from sim.conditions import Conditions

DT = 0.05
"""Control period (20 Hz)."""
SUBSTEPS = 2
"""Contact checks per control step: one missed grazing contacts; two and four gave the same outcomes."""
MAX_DURATION = 30.0
MAX_STEPS = round(MAX_DURATION / DT)

EGO_INITIAL_SPEED = 8.0
MAX_THROTTLE_ACCEL = 4.0
"""Acceleration at full throttle from standstill, m/s^2."""
MAX_BRAKE_DECEL = 8.0
"""Deceleration at brake = 1, m/s^2: brake 0.4 is 3.2 m/s^2."""
DRAG = 0.015
"""Speed-proportional resistance, 1/s."""
TOP_SPEED = 25.0
MAX_STEER_ANGLE = 0.6
"""Front-wheel angle at steer = +-1, radians; steer > 0 turns left."""

ADO_ACCEL = 3.0
ADO_TURN_LATERAL_ACCEL = 7.0
"""The ado slows for its turn only as much as a reckless driver would."""
ADO_TURN_DECEL = 5.0
ADO_EXIT_LENGTH = 1000.0

EGO_EXIT_LENGTH = geometry.EXIT_LENGTH + 25.0
"""The ego's path runs on past the goal so that look-ahead points exist up to the end."""

_FAR, _FAST = 2000.0, 40.0
OBSERVATION_BOUNDS = {
    "ego_x": (-_FAR, _FAR),
    "ego_y": (-_FAR, _FAR),
    "ego_vx": (-_FAST, _FAST),
    "ego_vy": (-_FAST, _FAST),
    "ego_heading_cos": (-1.0, 1.0),
    "ego_heading_sin": (-1.0, 1.0),
    "ego_speed": (0.0, _FAST),
    "ego_accel": (-200.0, 200.0),
    "ado_visible": (0.0, 1.0),
    "ado_x": (-_FAR, _FAR),
    "ado_y": (-_FAR, _FAR),
    "ado_speed": (-_FAST, _FAST + 20.0),
    "maneuver_straight": (0.0, 1.0),
    "maneuver_left": (0.0, 1.0),
    "maneuver_right": (0.0, 1.0),
}
"""The learner's observation, in order, with bounds no value can leave (the ado drives on for up to
500 m; its speed is noisy). The ado's entries are zero while it is out of sight."""
OBSERVATION_NAMES = tuple(OBSERVATION_BOUNDS)
OBS_DIM = len(OBSERVATION_NAMES)
ADO_POSITION_NOISE_STD = math.sqrt(2.0)
"""The paper's noise on the ado's location (variance 2 per coordinate) and speed (variance 1)."""
ADO_SPEED_NOISE_STD = 1.0

Outcome = Literal["goal", "collision", "offroad", "timeout"]
OUTCOMES: tuple[Outcome, ...] = ("goal", "collision", "offroad", "timeout")

_EGO, _ADO = 1, 2
_CARS = 0b001
_BUILDINGS = 0b010
_SIGHT_LINES = 0b100
_SIGHT = pymunk.ShapeFilter(categories=_SIGHT_LINES, mask=_BUILDINGS)
_BLOCKED = geometry.HALF_ROAD + geometry.BUILDING_SETBACK
# The bodies' property setters, called directly: assigning the attributes goes through pymunk's
# typing mixin first, which doubled the cost of these four calls per step.
_set_velocity: Callable[[pymunk.Body, tuple[float, float]], None] = vars(pymunk.Body)["velocity"].fset
_set_angular_velocity: Callable[[pymunk.Body, float], None] = vars(pymunk.Body)["angular_velocity"].fset


def observation_noise(seed: int, steps: int) -> np.ndarray:
    """The episode's sensor noise: standard normals (steps, 3) for the ado's x, y and speed, drawn
    from a stream of its own so that action noise or a different controller does not shift it."""
    stream = np.random.SeedSequence([seed, 0])
    return np.random.default_rng(stream).standard_normal((steps, 3))


class World:
    """The state of one episode; `step` advances it by one control period.

    Public attributes are plain floats read by experts, recorders and renderers; do not write them.
    """

    def __init__(self, conditions: Conditions, *, seed: int, max_steps: int = MAX_STEPS) -> None:
        seed = operator.index(seed)
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        self.conditions = conditions
        self.seed = seed
        self.max_steps = max_steps
        self.path = geometry.lane_path(
            "south", conditions.ego_maneuver, conditions.ego_distance, EGO_EXIT_LENGTH
        )
        self.goal_s = self.path.project(*geometry.exit_point(conditions.ego_maneuver, geometry.EXIT_LENGTH))
        self.ado_path = geometry.lane_path(
            conditions.spawn_side, conditions.ado_maneuver, conditions.ado_distance, ADO_EXIT_LENGTH
        )
        self._ado_turn = geometry.turn_window(self.ado_path, ADO_TURN_LATERAL_ACCEL)
        self.maneuver_code = (
            float(conditions.ego_maneuver == "straight"),
            float(conditions.ego_maneuver == "left"),
            float(conditions.ego_maneuver == "right"),
        )
        self._noise = observation_noise(seed, max_steps).tolist()

        self.step_index = 0
        self.time = 0.0
        self.x, self.y, self.heading = self.path.point(0.0)
        self.speed = EGO_INITIAL_SPEED
        self.accel = 0.0
        self.s = 0.0
        self.ado_s = 0.0
        self.ado_speed = conditions.ado_min_speed
        self.ado_x, self.ado_y, self.ado_heading = self.ado_path.point(0.0)
        self.collided = False
        self.outcome: Outcome | None = None

        self._contact = False
        self._space = space = pymunk.Space()
        space.on_collision(_EGO, _ADO, begin=self._on_contact)
        self._ego = self._car(_EGO, self.x, self.y, self.heading)
        self._ado = self._car(_ADO, self.ado_x, self.ado_y, self.ado_heading)
        for corners in geometry.buildings():
            block = pymunk.Poly(space.static_body, corners)
            block.filter = pymunk.ShapeFilter(categories=_BUILDINGS, mask=_SIGHT_LINES)
            space.add(block)
        self.visible = self._line_of_sight()
        self.gap = geometry.box_gap(self.x, self.y, self.heading, self.ado_x, self.ado_y, self.ado_heading)

    def _car(self, kind: int, x: float, y: float, heading: float) -> pymunk.Body:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = (x, y)
        body.angle = heading
        shape = pymunk.Poly.create_box(body, (geometry.CAR_LENGTH, geometry.CAR_WIDTH))
        shape.collision_type = kind
        shape.filter = pymunk.ShapeFilter(categories=_CARS, mask=_CARS)
        self._space.add(body, shape)
        return body

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._contact = True

    def _line_of_sight(self) -> bool:
        x0, y0, x1, y1 = self.x, self.y, self.ado_x, self.ado_y
        # Every building lies where both |x| and |y| are at least _BLOCKED: a sight line that stays on
        # one side of that in x, or in y, passes no building and needs no query.
        if max(abs(x0), abs(x1)) < _BLOCKED or max(abs(y0), abs(y1)) < _BLOCKED:
            return True
        return self._space.segment_query_first((x0, y0), (x1, y1), 0.0, _SIGHT) is None

    def step(self, throttle: float, brake: float, steer: float) -> None:
        """Applies one control action (throttle and brake in [0, 1], steer in [-1, 1]; values outside
        are clipped) for one control period, then updates the episode's outcome."""
        throttle = min(max(throttle, 0.0), 1.0)
        brake = min(max(brake, 0.0), 1.0)
        steer = min(max(steer, -1.0), 1.0)
        curvature = math.tan(steer * MAX_STEER_ANGLE) / geometry.WHEELBASE

        # The ado reacts to nothing: its step is known in advance.
        ado_v = min(self.ado_speed + ADO_ACCEL * DT, self._ado_speed_limit(self.ado_s))
        ado_s = self.ado_s + ado_v * DT
        ax, ay, ah = self.ado_path.point(ado_s)
        # The ego: constant acceleration over the step, moving along the chord at the mean heading
        # (the midpoint rule for the bicycle model's arc).
        v0 = self.speed
        accel = throttle * MAX_THROTTLE_ACCEL * (1.0 - v0 / TOP_SPEED) - brake * MAX_BRAKE_DECEL - DRAG * v0
        v1 = v0 + accel * DT
        if v1 > 0.0:
            travel = 0.5 * (v0 + v1) * DT
        else:
            v1 = 0.0
            travel = v0 * v0 / (-2.0 * accel) if accel < 0.0 else 0.0
        turn = travel * curvature
        mean_heading = self.heading + 0.5 * turn
        ego, ado = self._ego, self._ado
        _set_velocity(ego, (travel / DT * math.cos(mean_heading), travel / DT * math.sin(mean_heading)))
        _set_angular_velocity(ego, turn / DT)
        _set_velocity(ado, ((ax - self.ado_x) / DT, (ay - self.ado_y) / DT))
        _set_angular_velocity(ado, (ah - self.ado_heading) / DT)
        # Substeps only sample the motion for contacts; stop the clock where the boxes touched.
        space = self._space
        for substep in range(1, SUBSTEPS + 1):
            space.step(DT / SUBSTEPS)
            if self._contact:
                v1 = v0 + (v1 - v0) * (substep / SUBSTEPS)
                ax, ay = ado.position
                ah = ado.angle
                break
        self.x, self.y = ego.position
        self.heading = ego.angle
        self.accel = (v1 - v0) / DT
        self.speed = v1
        self.ado_x, self.ado_y, self.ado_heading = ax, ay, ah
        self.ado_s, self.ado_speed = ado_s, ado_v
        self.step_index += 1
        self.time = self.step_index * DT
        self.s = self.path.project(self.x, self.y, near=self.s)
        self.gap = geometry.box_gap(self.x, self.y, self.heading, self.ado_x, self.ado_y, self.ado_heading)
        self.visible = self._line_of_sight()
        if self._contact or self.gap <= 0.0:
            self.collided = True
            self.gap = min(self.gap, 0.0)
            self.outcome = "collision"
        elif not geometry.on_road(self.x, self.y):
            self.outcome = "offroad"
        elif self.s >= self.goal_s:
            self.outcome = "goal"

    def _ado_speed_limit(self, s: float) -> float:
        limit = self.conditions.ado_max_speed
        turn = self._ado_turn
        if turn is not None:
            start, end, v_turn = turn
            if s < start:
                limit = min(limit, math.sqrt(v_turn * v_turn + 2.0 * ADO_TURN_DECEL * (start - s)))
            elif s <= end:
                limit = min(limit, v_turn)
        return limit

    def observe(self, out: np.ndarray) -> None:
        """Writes the learner's observation (OBSERVATION_NAMES) into `out`: the ego's own state, the
        ado's noisy location and speed while it is in line of sight (zeros otherwise), the maneuver."""
        v, h = self.speed, self.heading
        c, s = math.cos(h), math.sin(h)
        if self.visible:
            n = self._noise[min(self.step_index, self.max_steps - 1)]
            ado = (
                1.0,
                self.ado_x + ADO_POSITION_NOISE_STD * n[0],
                self.ado_y + ADO_POSITION_NOISE_STD * n[1],
                self.ado_speed + ADO_SPEED_NOISE_STD * n[2],
            )
        else:
            ado = (0.0, 0.0, 0.0, 0.0)
        out[:] = (self.x, self.y, v * c, v * s, c, s, v, self.accel, *ado, *self.maneuver_code)
