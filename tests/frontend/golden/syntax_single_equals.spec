signal gear: int
property in_first: always (gear = 1)
