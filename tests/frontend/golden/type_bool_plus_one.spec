signal braking: bool
property odd: always (braking + 1 > 1)
