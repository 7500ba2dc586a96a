# yaml-language-server: $schema=../../docs/problem.schema.json
# Minimum fuel, rest to rest: the double integrator x'' = u, |u| <= 1, from x = 0 to
# x = 1 in tf = 3, minimising the integral of |u|, written with u = up - un, up, un in
# [0, 1] and the cost up + un (|u| itself has no derivative at 0, which IPOPT needs).
# The optimum is bang-off-bang (e.g. Kirk 1970, section 5.5): full thrust for tau, coast,
# full braking for tau, with tau (tf - tau) = 1, so tau = (3 - sqrt 5) / 2 and
# J* = 2 tau = 3 - sqrt 5 = 0.7639320225. Both switches fall inside intervals of the
# default mesh, where the collocation points smear them without a state error: the
# degree + 2 check (Study._degree_check) is what sees them.
name: min_fuel
time: {final: 3.0}
states:
  x: {initial: 0.0, final: 1.0}
  v: {initial: 0.0, final: 0.0}
controls:
  up: {lower: 0.0, upper: 1.0}
  un: {lower: 0.0, upper: 1.0}
parameters:
  k: {nominal: 1.0, range: [0.9, 1.1]}   # thrust gain
dynamics:
  x: v
  v: k*(up - un)
cost:
  running: up + un
desensitize:
  weights: {k: 1.0}
