# expect: desensitize.method: sensitivity-matrix does not take a free final time
format: 1
name: bad
time:
  final: {guess: 1.0, lower: 0.1}
states:
  x: {initial: 0.0, final: 1.0}
controls:
  u: {}
parameters:
  p: {nominal: 1.0, range: [0.9, 1.1]}
dynamics:
  x: p*u
cost:
  terminal: t
  running: u^2
desensitize:
  method: sensitivity-matrix
  weights: {p: 1.0}
  alpha: [0]
