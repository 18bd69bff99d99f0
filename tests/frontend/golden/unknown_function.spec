signal heading: float
property straight: always (sin(heading) < 0.1)
