# yaml-language-server: $schema=../../docs/problem.schema.json
# Bryson-Denham: a state-constrained double integrator (Bryson, Denham and Dreyfus 1963;
# Bryson and Ho, Applied Optimal Control, 1975, section 3.11). With the bound x <= l and
# l = 1/9 <= 1/6 the constraint is active on [3l, 1 - 3l] and J* = 4 / (9 l) = 4.
name: bryson_denham
time: {final: 1.0}
states:
  x: {initial: 0.0, final: 0.0, upper: 0.1111111111111111}
  v: {initial: 1.0, final: -1.0}
controls:
  u: {}
parameters:
  m: {nominal: 1.0, range: [0.9, 1.1]}   # the mass: u is a force
dynamics:
  x: v
  v: u / m
cost:
  running: 0.5*u^2
desensitize:
  weights: {m: 1.0}
