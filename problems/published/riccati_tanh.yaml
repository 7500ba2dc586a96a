# yaml-language-server: $schema=../../docs/problem.schema.json
# The scalar regulator with a closed-form Riccati solution (Bryson and Ho 1975, section
# 5.2): x' = u, J = 1/2 integral of (x^2 + u^2) over [0, 1], x(0) = 1, x(1) free.
# P' = P^2 - 1, P(1) = 0 gives P(t) = tanh(1 - t) and J* = tanh(1) / 2.
name: riccati_tanh
time: {final: 1.0}
states:
  x: {initial: 1.0}
controls:
  u: {}
parameters:
  g: {nominal: 1.0, range: [0.9, 1.1]}   # actuator gain
dynamics:
  x: g*u
cost:
  running: 0.5*(x^2 + u^2)
desensitize:
  weights: {g: 1.0}
