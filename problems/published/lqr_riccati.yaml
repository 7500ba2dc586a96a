# yaml-language-server: $schema=../../docs/problem.schema.json
# The paper's scalar LQR (section 4.2, stable plant) with no mesh given: x' = a x + b u,
# J = 1/2 integral of (R1 x^2 + R2 u^2) over [0, 20], x(0) = 1. J* = P(0) x0^2 / 2 from
# the Riccati equation (tests/conftest.py integrates it independently).
name: lqr_riccati
time: {final: 20.0}
states:
  x: {initial: 1.0}
controls:
  u: {}
parameters:
  a: {nominal: -1.0, range: [-1.1, -0.9]}
constants: {b: 1.0, R1: 2.0, R2: 2.0}
dynamics:
  x: a*x + b*u
cost:
  running: 0.5*(R1*x^2 + R2*u^2)
desensitize:
  weights: {a: 1.0}
