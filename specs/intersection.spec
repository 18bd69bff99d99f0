# The paper's three properties of the ego car at the four-way intersection (sim/), over the signals
# the simulator records at 20 Hz. Interval bounds, if any are added, are in seconds (the trace's
# time column). Cell weights multiply w or 1 - w per property (the paper's Appendix).

signal ego_x: float        # ego position east, m
signal ego_y: float        # ego position north, m
signal ego_heading: float  # ego heading, rad, counter-clockwise from east
signal speed: float        # ego speed, m/s
signal accel: float        # ego longitudinal acceleration, m/s^2
signal throttle: float     # throttle command, 0..1
signal brake: float        # brake command, 0..1 (a fraction of the maximum braking force)
signal steer: float        # steering command, -1..1
signal ado_x: float        # ado (the other car) position east, m
signal ado_y: float        # ado position north, m
signal ado_speed: float    # ado speed, m/s
signal ado_visible: bool   # the ado is in the ego's line of sight (not hidden by a building)
signal gap: float          # clearance between the ego's and the ado's boxes, m; <= 0 is contact
signal collided: bool      # the ego has touched the ado (leaving the road ends an episode first)

param brake_limit = 0.4    # "abrupt" braking: 40% of the maximum; override with --set brake_limit=0.5
const halt_speed = 0.05    # m/s; below this the ego has come to a stop

let braking_hard = brake >= brake_limit

# Weight 0.1: collisions are the rare, semantically most valuable outcomes, so cells in which this
# property fails carry 0.9 of the weight (the Appendix's example weights "avoid collisions" so).
# Robustness: the smallest clearance over the episode.
property avoid_collisions weight 0.1:
    always (gap > 0)

# Weight 0.6: halting is the hesitant driver's commonest outcome and turns up without looking for
# it, so moving-through cells are tilted up slightly. Robustness: the lowest speed minus halt_speed.
property do_not_halt weight 0.6:
    always (speed > halt_speed)

# No weight (0.5): no preference. Robustness: brake_limit minus the hardest braking.
property do_not_abruptly_brake:
    always not braking_hard
