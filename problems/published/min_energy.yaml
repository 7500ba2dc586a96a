# yaml-language-server: $schema=../../docs/problem.schema.json
# Minimum energy rest-to-rest transfer of a double integrator (Bryson and Ho, Applied
# Optimal Control, 1975, section 2.8): x'' = u from x = 0 to x = 1 in tf = 1, minimise
# 1/2 integral of u^2. The optimum u = 6 - 12 t gives J* = 6.
name: min_energy
time: {final: 1.0}
states:
  x: {initial: 0.0, final: 1.0}
  v: {initial: 0.0, final: 0.0}
controls:
  u: {}
parameters:
  m: {nominal: 1.0, range: [0.9, 1.1]}   # the mass
dynamics:
  x: v
  v: u / m
cost:
  running: 0.5*u^2
desensitize:
  weights: {m: 1.0}
