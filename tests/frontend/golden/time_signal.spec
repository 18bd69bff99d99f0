signal time: float
