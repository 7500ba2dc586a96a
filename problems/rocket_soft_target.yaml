# yaml-language-server: $schema=../docs/problem.schema.json
# Time against miss distance, with an uncertain thrust: the point mass of
# rocket_min_time.yaml (no wind) flies to x = 1 (time.stop) and pays for its flight time
# plus 10 (y(tf) - 0.2)^2 for missing the height 0.2, which is free. The cost mixes tf and
# the final state: a replay with another thrust arrives at another height and another
# time, and the stop's co-state condition c = (1 + 20 (y - 0.2) vy) / vx counts both.
# C-DOC can make the two effects cancel: an earlier arrival that ends higher.
format: 1
name: rocket_soft_target
title: "Flight time plus height miss at x = 1, uncertain thrust"

time:
  initial: 0.0
  final: {guess: 1.0, lower: 0.1, upper: 5.0}   # free final time
  stop: x - 1                                   # a replay ends when x reaches 1

states:
  x: {initial: 0.0, guess: [0.0, 1.0]}
  y: {initial: 0.0, guess: [0.0, 0.2]}
  vx: {initial: 0.0, guess: [0.0, 2.5]}
  vy: {initial: 0.0, guess: [0.0, 0.5]}

controls:
  theta: {guess: 0.5, lower: -1.5, upper: 1.5}   # thrust angle, rad

parameters:
  a: {nominal: 4.0, range: [3.6, 4.4]}   # thrust acceleration, +-10 %

constants:
  g: 1.0

dynamics:
  x: vx
  y: vy
  vx: a*cos(theta)
  vy: a*sin(theta) - g

cost:
  terminal: t + 10*(y - 0.2)^2

desensitize:
  weights: {a: 1.0}
  alpha: [0, 10, 100, 1000]

montecarlo:
  samples: 200
  distribution: uniform
  seed: 0
