# yaml-language-server: $schema=../docs/problem.schema.json
# problems/rocket_soft_target.yaml with a climb-rate limit vy <= 0.4 that the optimum
# rides, and the thrust acceleration drawn normal, a ~ N(4, 0.1^2). Nonlinear in the
# thrust angle, with a free final time ended by the stop x = 1. The limit holds with a
# margin of 3 first-order standard deviations (docs/robust-constraints.md), and
# `cdoc montecarlo problems/rocket_climb_limit.yaml` counts the draws that break it:
# 0.1 % of 1,000 (1 - Phi(3) = 0.13 %), where without the margin (margin: 0) 46.6 % do;
# J 0.74602 against 0.74410 (tests/test_margins.py).
format: 1
name: rocket_climb_limit
title: "Rocket to x = 1 under a climb-rate limit, uncertain thrust"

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
  a: {nominal: 4.0, std: 0.1}

constants:
  g: 1.0

dynamics:
  x: vx
  y: vy
  vx: a*cos(theta)
  vy: a*sin(theta) - g

constraints:
  path: [{name: climb, constraint: "vy <= 0.4", margin: 3}]
cost:
  terminal: t + 10*(y - 0.2)^2

desensitize:
  weights: {a: 1.0}
  alpha: [0]

montecarlo:
  samples: 1000
  distribution: normal
  seed: 0
