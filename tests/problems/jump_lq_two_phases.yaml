# A linear-quadratic problem in two phases whose parameter enters only the jump: x' = u,
# x+ = x - d at t = 1, J = integral of u^2 / 2 + q x(2)^2 / 2 (q = 2). For the solved
# control held fixed, lambda = q x(2) everywhere and mu_d = -q x(2) before the join, 0
# after it, so the desensitized objective is J + alpha q^2 x(2)^2: an LQ problem with the
# terminal weight Q = q + 2 alpha q^2, whose optimum is u = -Q x(2) throughout,
# x(2) = (1 - d) / (1 + 2 Q), J = (Q^2 + q / 2) x(2)^2 (tests/test_phases_events.py).
format: 1
name: jump_lq_two_phases
time: {initial: 0.0}
states:
  x: {initial: 1.0}
controls:
  u: {}
parameters:
  d: {nominal: 0.3, range: [0.2, 0.4]}
constants: {q: 2.0}
dynamics:
  x: u
cost:
  running: 0.5*u^2
  terminal: 0.5*q*x^2
desensitize:
  weights: {d: 1.0}
  alpha: [0, 1, 10]
transcription: {tolerance: 1.0e-9}
phases:
  - {name: first, time: {final: 1.0}}
  - {name: second, time: {final: 2.0}}
links:
  - jump: {x: x - d}
