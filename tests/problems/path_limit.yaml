# An integrator pushed as far as its control energy allows, J = integral of u^2 / 2 - x(1),
# x' = b u, with x <= 0.3 on the path: the optimum reaches the limit at tf with u = 0.3
# (J = 0.045 - 0.3 = -0.255). Replayed with a gain b, x(t) = 0.3 b t: a draw breaks the
# path limit by 0.3 (b - 1) when b > 1 (at tf) and the terminal inequality x >= 0.29 by
# 0.29 - 0.3 b when b < 29/30, both exactly (tests/test_violations.py).
name: path_limit
title: Integrator riding a position limit (gain uncertain)
time: {final: 1.0}
states:
  x: {initial: 0.0}
controls:
  u: {}
parameters:
  b: {nominal: 1.0, std: 0.05}   # actuator gain
dynamics:
  x: b*u
cost:
  running: 0.5*u^2
  terminal: -x
constraints:
  path: ["x <= 0.3"]
  terminal: ["x >= 0.29"]
desensitize:
  weights: {b: 1.0}
  alpha: [0.0]
montecarlo: {distribution: normal, samples: 400, seed: 3}
