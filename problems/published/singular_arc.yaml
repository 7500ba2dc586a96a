# yaml-language-server: $schema=../../docs/problem.schema.json
# A singular arc: x' = u, |u| <= 1, x(0) = 1, minimise the integral of x^2 over [0, 2].
# The optimum is u = -1 until x reaches 0 at t = 1, then the singular arc u = 0, x = 0:
# J* = integral from 0 to 1 of (1 - t)^2 = 1/3 (e.g. Bryson and Ho 1975, chapter 8).
name: singular_arc
time: {final: 2.0}
states:
  x: {initial: 1.0}
controls:
  u: {lower: -1.0, upper: 1.0}
parameters:
  k: {nominal: 1.0, range: [0.9, 1.1]}   # actuator gain
dynamics:
  x: k*u
cost:
  running: x^2
desensitize:
  weights: {k: 1.0}
