# expect: time.stop: a stopping condition needs a free final time
format: 1
name: bad
time: {initial: 0.0, final: 1.0, stop: x - 1}
states:
  x: {initial: 0.0}
controls:
  u: {}
parameters:
  p: {nominal: 1.0, range: [0.9, 1.1]}
dynamics:
  x: p*u
cost:
  running: u^2
desensitize:
  weights: {p: 1.0}
  alpha: [0]
