# yaml-language-server: $schema=../docs/problem.schema.json
# Minimum time to a downrange distance through an uncertain wind shear: a planar point
# mass with thrust acceleration a at angle theta against gravity g (without wind, Bryson
# and Ho's linear tangent steering problem, section 2.4), carried downrange by a wind
# w * y that grows with height. The flight ends when x reaches 1 (time.stop), at height
# 0.2; with another wind a replay arrives at another time. The stop's rate vx + w y and
# the cost contain no control, so C-DOC may desensitize it: it climbs later, out of the
# wind it cannot count on.
format: 1
name: rocket_min_time
title: "Minimum-time flight to x = 1 through an uncertain wind shear"

time:
  initial: 0.0
  final: {guess: 1.0, lower: 0.1, upper: 5.0}   # free final time
  stop: x - 1                                   # a replay ends when x reaches 1

states:
  x: {initial: 0.0, final: 1.0}
  y: {initial: 0.0, final: 0.2}
  vx: {initial: 0.0}
  vy: {initial: 0.0}

controls:
  theta: {guess: 0.5, lower: -1.5, upper: 1.5}   # thrust angle, rad

parameters:
  w: {nominal: 1.0, range: [0.5, 1.5]}   # wind shear, 1/s: the wind is w * y

constants:
  a: 4.0   # thrust acceleration
  g: 1.0

dynamics:
  x: vx + w*y
  y: vy
  vx: a*cos(theta)
  vy: a*sin(theta) - g

cost:
  terminal: t        # minimum time

desensitize:
  weights: {w: 1.0}
  alpha: [0, 10, 100, 1000]

montecarlo:
  samples: 200
  distribution: uniform
  seed: 0
