# set: brake_limt=0.5
signal brake: float
param brake_limit = 0.4
property gentle: always (brake < brake_limit)
