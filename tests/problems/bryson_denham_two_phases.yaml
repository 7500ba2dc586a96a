# Bryson-Denham (problems/published/bryson_denham.yaml: x <= 1/9 active on [1/3, 2/3],
# J* = 4) split at t = 0.5, inside the bound arc: the arc runs across the join.
format: 1
name: bryson_denham_two_phases
time: {initial: 0.0}
states:
  x: {initial: 0.0, final: 0.0, upper: 0.1111111111111111}
  v: {initial: 1.0, final: -1.0}
controls:
  u: {}
parameters:
  m: {nominal: 1.0, range: [0.9, 1.1]}
dynamics:
  x: v
  v: u / m
cost:
  running: 0.5*u^2
desensitize:
  weights: {m: 1.0}
  alpha: [0, 1]
phases:
  - {name: first, time: {final: 0.5}}
  - {name: second, time: {final: 1.0}}
