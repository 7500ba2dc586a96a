# expect: time.final.guess: 3.0 lies outside [0.1, 2.0]
format: 1
name: bad
time:
  final: {guess: 3.0, lower: 0.1, upper: 2.0}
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
  weights: {p: 1.0}
  alpha: [0]
