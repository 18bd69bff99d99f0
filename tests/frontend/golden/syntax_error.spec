signal speed: float
property fast weight 0.2:
    always (speed > 3 and)
