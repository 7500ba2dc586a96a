# yaml-language-server: $schema=../docs/problem.schema.json
# A two-stage vertical ascent (docs/phases.md): climb as high as possible by t = 2 for an
# energy cost, staging at t = 1. The first stage burns with exhaust speed c1, then drops
# its empty mass d (uncertain: the jump m+ = m- - d depends on p), and the second stage
# burns with an uncertain exhaust speed c2. mu(t0) is dJ/dp through the join: the
# co-states are mapped by the jump's adjoint there (lambda- = g_x' lambda+,
# mu- = mu+ + g_p' lambda+). tests/test_phases.py checks J and mu(t0) against central
# differences of the replayed cost and, at alpha = 0, against the same problem written as
# one phase with step functions (tests/problems/two_stage_single.yaml).
format: 1
name: two_stage_ascent
title: "Two-stage vertical ascent, uncertain second-stage exhaust speed and dropped mass"
time: {initial: 0.0}
states:
  h: {initial: 0.0}
  v: {initial: 0.0}
  m: {initial: 1.0, lower: 0.1}  # the mass left (above 0.5 on the optima)
controls:
  u: {guess: 1.0}
parameters:
  c2: {nominal: 1.0, range: [0.9, 1.1]}
  d: {nominal: 0.3, range: [0.25, 0.35]}
constants: {g: 0.5, c1: 1.2, k: 0.05}
dynamics:
  h: v
  v: c1*u/m - g
  m: -k*u
cost:
  terminal: -h
  running: 0.5*u^2
desensitize:
  weights: {c2: 1.0, d: 1.0}
  alpha: [0, 1]
transcription: {tolerance: 1.0e-8}
montecarlo: {samples: 200, seed: 0}
# The tracking law of `cdoc montecarlo problems/two_stage_ascent.yaml --closed-loop`: a
# TV-LQR law per phase, the Riccati solution carried back through the drop
# (docs/phases.md); h and v tracked, the mass left as it burns.
feedback:
  law: tvlqr
  Q: {h: 1.0, v: 1.0}
  R: {u: 1.0}
  Qf: {h: 10.0, v: 1.0}
phases:
  - name: boost
    time: {final: 1.0}
  - name: sustain
    time: {final: 2.0}
    dynamics: {h: v, v: c2*u/m - g, m: -k*u}
links:
  - jump: {m: m - d}
