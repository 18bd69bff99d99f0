signal speed: float
property moving: eventually speed
