# yaml-language-server: $schema=../../docs/problem.schema.json
# The Van der Pol oscillator brought to rest (Bocop's example, as in the test problems of
# control-toolbox/CTDirect.jl, test/problems/vanderpol.jl): x1'' = eps (1 - x1^2) x1' - x1
# + u from x = (1, 0), minimising the integral of (x1^2 + x2^2 + u^2) / 2 over [0, 2].
# CTDirect.jl quotes 1.047921, its own discretisation's value. The reference here is the
# Pontryagin boundary-value problem (u = -lambda2, lambda(2) = 0) solved with scipy's
# solve_bvp (tests/test_published.py): J* = 1.0478069082.
name: vanderpol
title: Van der Pol oscillator to rest (damping uncertain)
time: {final: 2.0}
states:
  x1: {initial: 1.0}
  x2: {initial: 0.0}
controls:
  u: {}
parameters:
  eps: {nominal: 1.0, range: [0.8, 1.2]}
dynamics:
  x1: x2
  x2: eps*(1 - x1^2)*x2 - x1 + u
cost:
  running: 0.5*(x1^2 + x2^2 + u^2)
desensitize:
  weights: {eps: 1.0}
