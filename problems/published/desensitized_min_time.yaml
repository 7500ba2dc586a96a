# yaml-language-server: $schema=../../docs/problem.schema.json
# Minimum time, desensitized: a unit double integrator from rest to x = 0.875 arriving at
# v = 0.5 with |u| <= 1 and an uncertain actuator gain b (issue 23's report). At b = 1
# the co-states are lambda_x = -2, lambda_v = 2 (t - tf) and mu' = 2 (tf - t) u with
# mu(tf) = 0 (the stop's adjoint), so C-DOC minimises tf + alpha * integral of mu^2.
# Up to alpha = 1 the optimum stays bang-bang, u = +1 then -1 with the switch at t = 1 and
# tf = 1.5 (J_s = 1.5 + alpha * 329/480). Past it a singular arc opens between the two
# bangs, u = ((tf - t2) / (tf - t))^4 on [t1, t2] (where the switching function and its
# derivatives vanish); tests/test_junctions.py finds t1, t2 and tf from Pontryagin's
# conditions by itself and compares (on the report's 30 x 8 mesh; like every published
# problem, this file gives none).
name: desensitized_min_time
title: Desensitized minimum time of a double integrator (actuator gain uncertain)
time:
  final: {guess: 1.5, lower: 0.1, upper: 10.0}
  stop: x - 0.875
states:
  x: {initial: 0.0, final: 0.875}
  v: {initial: 0.0, final: 0.5}
controls:
  u: {lower: -1.0, upper: 1.0}
parameters:
  b: {nominal: 1.0, range: [0.95, 1.05]}
dynamics:
  x: v
  v: b*u
cost:
  terminal: t
desensitize:
  weights: {b: 1.0}
  alpha: [0.0, 1.0, 2.0]
