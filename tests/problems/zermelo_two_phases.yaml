# Zermelo's problem (problems/zermelo.yaml) split at t = 0.5 into two phases with the
# same dynamics: the same problem, so the same J, mu(t0) and draws as the single phase on
# the same breakpoints (tests/test_phases.py).
format: 1
name: zermelo_two_phases
time: {initial: 0.0}
states:
  x1: {initial: 0.0}
  x2: {initial: 0.0, final: 0.0}
controls:
  u: {lower: -3.141592653589793, upper: 3.141592653589793, guess: [1.0, -1.0]}
parameters:
  p: {nominal: 10.0, range: [9.0, 11.0]}
dynamics:
  x1: cos(u) + p*x2
  x2: sin(u)
cost: {terminal: -x1}
desensitize:
  weights: {p: 1.0}
  alpha: [0, 1]
transcription: {segments: 5}
phases:
  - {name: out, time: {final: 0.5}}
  - {name: back, time: {final: 1.0}}
