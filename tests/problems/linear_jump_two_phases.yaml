# A scalar linear problem in two phases with a jump x+ = d x at t = 1: its TV-LQR design
# has a Riccati equation with constant coefficients in each phase, integrated by hand in
# tests/test_phases_closed_loop.py, and P carried back through the join as d^2 P.
format: 1
name: linear_jump_two_phases
time: {initial: 0.0}
states:
  x: {initial: 1.0}
controls:
  u: {}
parameters:
  k: {nominal: 1.0, range: [0.8, 1.2]}
  d: {nominal: 0.5, range: [0.4, 0.6]}
dynamics:
  x: -0.5*x + k*u
cost:
  running: 0.5*u^2 + 0.5*x^2
  terminal: x^2
desensitize:
  weights: {k: 1.0}
  alpha: [0]
transcription: {tolerance: 1.0e-9}
feedback:
  law: tvlqr
  Q: {x: 2.0}
  R: {u: 0.5}
  Qf: {x: 3.0}
montecarlo: {samples: 30, seed: 1}
phases:
  - {name: first, time: {final: 1.0}}
  - name: second
    time: {final: 2.0}
    dynamics: {x: 0.3*x + k*u}
links:
  - jump: {x: d*x}
