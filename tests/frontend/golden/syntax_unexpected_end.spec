signal gap: float
property avoid_collisions:
    always (gap >
