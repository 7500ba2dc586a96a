# yaml-language-server: $schema=../../docs/problem.schema.json
# Bang-bang: the farthest a unit double integrator goes from rest in tf = 2 with |u| <= 1,
# arriving with speed 0.3. u = +1 until ts = (tf + vf) / 2 = 1.15, then -1:
# x(tf) = ts^2 / 2 + ts (tf - ts) - (tf - ts)^2 / 2 = 1.2775, so J* = -1.2775.
name: bang_bang
time: {final: 2.0}
states:
  x: {initial: 0.0}
  v: {initial: 0.0, final: 0.3}
controls:
  u: {lower: -1.0, upper: 1.0}
parameters:
  b: {nominal: 1.0, range: [0.95, 1.05]}   # thrust
dynamics:
  x: v
  v: b*u
cost:
  terminal: -x
desensitize:
  weights: {b: 1.0}
