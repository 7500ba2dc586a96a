# expect: constraints.terminal[0]
format: 1
name: bad
time: {initial: 0.0, final: 1.0}
states:
  x1: {initial: 0.0}
  x2: {initial: 0.0, final: 0.0}
controls:
  u: {lower: -3.2, upper: 3.2, guess: [1.0, -1.0]}
parameters:
  p: {nominal: 10.0, range: [9.0, 11.0]}
dynamics:
  x1: cos(u) + p*x2
  x2: sin(u)
cost:
  terminal: -x1
desensitize:
  weights: {p: 1.0}
  alpha: [0, 10]
constraints: {terminal: ["x1 < 1"]}
