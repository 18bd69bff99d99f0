signal speed: float
let fast = speed > 3 and not slow
let slow = moderate
let moderate = not fast
property p: always fast
