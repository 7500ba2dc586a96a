# A double integrator goes as far as it can for its control energy,
# J = integral of u^2 / 2 - x(1), with its final speed held to at most 0.25 (the free
# optimum, u = 1 - t, arrives at v = 0.5). With the limit active, u = 1 - t - nu with
# nu = 1/2 - c for the bound c = 0.25: J = nu^2 / 2 - 1/6 = -13/96, dJ/dc = -nu, and
# for the control held fixed dJ/db = -(1/3 - nu / 2) = -5/24 (tests/test_terminal_inequalities.py).
name: terminal_inequality
title: Double integrator, farthest for its energy, final speed at most 0.25
time: {final: 1.0}
states:
  x: {initial: 0.0}
  v: {initial: 0.0}
controls:
  u: {}
parameters:
  b: {nominal: 1.0, std: 0.05}   # actuator gain
dynamics:
  x: v
  v: b*u
cost:
  running: 0.5*u^2
  terminal: -x
constraints:
  terminal: ["v <= 0.25"]
desensitize:
  weights: {b: 1.0}
  alpha: [0.0, 1.0]
montecarlo: {distribution: normal, samples: 200}
