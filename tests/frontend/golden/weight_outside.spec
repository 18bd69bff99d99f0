signal gap: float
property safe weight 1.5: always (gap > 0)
