# expect: time.stop: the nominal path meets the stop tangentially
format: 1
name: bad
time:
  final: {guess: 2.0, lower: 0.1, upper: 10.0}
  stop: x - 1
states:
  x: {initial: 0.0, final: 1.0}
  v: {initial: 0.0, final: 0.0}
controls:
  u: {lower: -1.0, upper: 1.0}
parameters:
  b: {nominal: 1.0, range: [0.9, 1.1]}
dynamics:
  x: v
  v: b*u
cost:
  terminal: t
desensitize:
  weights: {b: 1.0}
  alpha: [0, 1]
