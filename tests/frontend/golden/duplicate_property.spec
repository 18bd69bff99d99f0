signal gap: float
property safe: always (gap > 0)
property safe: always (gap > 1)
