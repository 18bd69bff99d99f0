signal speed: float
const lead = -1
property recent: once[lead:3] (speed > 5)
