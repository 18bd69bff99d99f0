signal x: float
property p: x > 0 and trueU[0,4]true
