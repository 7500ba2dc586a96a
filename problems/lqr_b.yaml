# yaml-language-server: $schema=../docs/problem.schema.json
# LQR with uncertain input gain b, section 4.2 of the C-DOC paper: x' = a x + b u, J = integral of (R1 x^2 + R2 u^2)/2.
# b uncertain (b0 = 1, range [0.8, 1.2]), a = -1.
# The paper penalises (1/2) mu^T Q mu: weight 0.5 makes alpha here the paper's Q.
format: 1
name: lqr_b
title: "LQR with uncertain input gain b"

time:
  initial: 0.0
  final: 20.0

states:
  x: {initial: 1.0}

controls:
  u: {}

parameters:
  b: {nominal: 1.0, range: [0.8, 1.2]}

constants:
  a: -1.0
  R1: 2.0
  R2: 2.0

dynamics:
  x: a*x + b*u

cost:
  running: 0.5*(R1*x^2 + R2*u^2)

desensitize:
  weights: {b: 0.5}
  alpha: [0, 1000]

montecarlo:
  samples: 100
  distribution: uniform
  seed: 0

transcription:
  method: radau
  segments: 20
  degree: 10
