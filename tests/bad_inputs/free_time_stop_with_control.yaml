# expect: time.stop: undeclared name 'u'
format: 1
name: bad
time:
  final: {guess: 1.0, lower: 0.1, upper: 2.0}
  stop: x - u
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
