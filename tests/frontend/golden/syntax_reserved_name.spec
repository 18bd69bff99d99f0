signal G: float
