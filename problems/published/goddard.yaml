# yaml-language-server: $schema=../../docs/problem.schema.json
# The Goddard rocket with a free final time (Bocop's normalised form, as in the test
# problems of control-toolbox/CTDirect.jl, test/problems/goddard.jl): the highest final
# radius r(tf) from r = 1 at rest, burning from m = 1 down to m(tf) = 0.6, with the drag
# Cd v^2 exp(-beta (r - 1)) and the speed limit v <= 0.1. CTDirect.jl quotes the optimum
# r(tf) = 1.01257, so J = -r(tf) = -1.01257. Its control is bang, boundary arc on
# v = 0.1, singular arc, then off: corners that no polynomial fits, so this one is
# refined to 3e-5, not 1e-8 (tests/test_published.py).
name: goddard
title: Goddard rocket, free final time (drag coefficient uncertain)
time:
  final: {guess: 0.2, lower: 0.01}
states:
  r: {initial: 1.0, lower: 1.0, upper: 1.2, guess: 1.01}
  v: {initial: 0.0, lower: 0.0, upper: 0.1, guess: 0.05}
  m: {initial: 1.0, final: 0.6, lower: 0.6, upper: 1.0, guess: 0.8}
controls:
  u: {lower: 0.0, upper: 1.0}
constants: {Tmax: 3.5, b: 2.0, beta: 500.0}
parameters:
  Cd: {nominal: 310.0, range: [280.0, 340.0]}
dynamics:
  r: v
  v: (Tmax*u - Cd*v^2*exp(-beta*(r - 1)))/m - 1/r^2
  m: -b*Tmax*u
cost:
  terminal: -r
desensitize:
  weights: {Cd: 1.0}
