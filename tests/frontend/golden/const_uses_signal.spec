signal speed: float
const limit = speed * 2
