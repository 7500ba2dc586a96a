# Minimum time rest to rest (problems/published/min_time_double_integrator.yaml, tf = 2:
# full thrust for t < 1, full braking after) with a first phase that ends at t = 0.5,
# before the switch: the second phase ends at the free final time.
format: 1
name: min_time_two_phases
time: {initial: 0.0}
states:
  x: {initial: 0.0, final: 1.0}
  v: {initial: 0.0, final: 0.0}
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
  alpha: [0]
phases:
  - {name: boost, time: {final: 0.5}}
  - {name: rest, time: {final: {guess: 1.5, lower: 0.6, upper: 10.0}}}
