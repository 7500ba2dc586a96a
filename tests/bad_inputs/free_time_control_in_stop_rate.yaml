# expect: time.stop: c = (phi_x f + phi_t + L) / sdot depends on the control at tf (through the stop's rate
format: 1
name: bad
time:
  final: {guess: 0.5, lower: 0.01, upper: 2.0}
  stop: x - 1
states:
  x: {initial: 0.0, final: 1.0}
  y: {initial: 0.0}
  v: {initial: 0.0}
controls:
  theta: {guess: 1.0, lower: 0.0, upper: 3.14159}
parameters:
  g: {nominal: 32.174, range: [30, 34]}
dynamics:
  x: v*sin(theta)
  y: v*cos(theta)
  v: g*cos(theta)
cost:
  terminal: t
desensitize:
  weights: {g: 1.0}
  alpha: [1, 0]
