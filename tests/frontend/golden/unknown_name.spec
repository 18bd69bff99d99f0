signal speed: float
property fast:
    always (sped > 3)
