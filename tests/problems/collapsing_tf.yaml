# A free final time that the cost would rather not have: y(t0) is free, so starting on
# the stop y = 1 costs nothing, and tf collapses onto t0 (status tf_collapsed).
name: collapsing-tf
time:
  final: {guess: 1.0}
  stop: y - 1
states:
  y: {guess: [0.0, 1.0]}
  w: {initial: 1.0}
controls:
  u: {}
parameters:
  a: {nominal: 1.0, range: [0.5, 1.5]}
dynamics:
  y: w
  w: a*u
cost:
  terminal: t + y^2
  running: 0.1*w^2
desensitize:
  weights: {a: 1.0}
  alpha: [0, 5]
montecarlo: {samples: 40, seed: 2}
