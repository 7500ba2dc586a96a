# yaml-language-server: $schema=../../docs/problem.schema.json
# Minimum time, rest to rest over a distance 1, for a unit double integrator with
# |u| <= 1 (Bryson and Ho, section 7.2): full thrust for half the time, full braking for
# the other half; x(tf) = 1 gives tf^2 / 4 = 1, so tf = 2.
name: min_time_double_integrator
time:
  final: {guess: 1.5, lower: 0.1, upper: 10.0}
states:
  x: {initial: 0.0, final: 1.0}
  v: {initial: 0.0, final: 0.0}
controls:
  u: {lower: -1.0, upper: 1.0}
parameters:
  b: {nominal: 1.0, range: [0.95, 1.05]}   # thrust
dynamics:
  x: v
  v: b*u
cost:
  terminal: t
desensitize:
  weights: {b: 1.0}
