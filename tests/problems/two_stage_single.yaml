# problems/two_stage_ascent.yaml written as one phase: M is the mass with the dropped
# part d still counted, so it is continuous, and the second stage is switched on by
# step(t - 1) just after the breakpoint at t = 1 (the Radau point at t = 1 belongs to the
# first stage). At alpha = 0 the same optimum; its mu(t0) (through the dynamics, not a
# jump) is an independent reference for the phased one. Its co-states after t = 1 hold M,
# not m, fixed, so at alpha > 0 it is another desensitized problem.
format: 1
name: two_stage_single
time: {initial: 0.0, final: 2.0}
states:
  h: {initial: 0.0}
  v: {initial: 0.0}
  M: {initial: 1.0, lower: 0.4}
controls:
  u: {guess: 1.0}
parameters:
  c2: {nominal: 1.0, range: [0.9, 1.1]}
  d: {nominal: 0.3, range: [0.25, 0.35]}
constants: {g: 0.5, c1: 1.2, k: 0.05}
definitions:
  late: step(t - 1.000000001)
  m: M - d*late
dynamics:
  h: v
  v: (c1 + (c2 - c1)*late)*u/m - g
  M: -k*u
cost:
  terminal: -h
  running: 0.5*u^2
desensitize:
  weights: {c2: 1.0, d: 1.0}
  alpha: [0]
transcription: {segments: 40, tolerance: 1.0e-8}
