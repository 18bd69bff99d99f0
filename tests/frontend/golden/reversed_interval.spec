signal speed: float
property slows: eventually[10:2] (speed < 1)
