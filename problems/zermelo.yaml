# yaml-language-server: $schema=../docs/problem.schema.json
# Zermelo's navigation problem, section 4.1 of the C-DOC paper.
# Maximise the downstream distance x1(tf) with the current p*x2, returning to the shore.
format: 1
name: zermelo
title: "Zermelo's navigation problem, current p*x2"

time:
  initial: 0.0
  final: 1.0

states:
  x1: {initial: 0.0}
  x2: {initial: 0.0, final: 0.0}

controls:
  # The optimal heading crosses 0, so the paper's [0, 2 pi) would cut it in two.
  u: {lower: -3.141592653589793, upper: 3.141592653589793, guess: [1.0, -1.0]}

parameters:
  p: {nominal: 10.0, range: [9.0, 11.0]}

dynamics:
  x1: cos(u) + p*x2
  x2: sin(u)

cost:
  terminal: -x1
  running: 0

desensitize:
  weights: {p: 1.0}
  alpha: [0, 1, 10, 100, 1000, 10000]

# The tracking law of `cdoc montecarlo problems/zermelo.yaml --closed-loop` (and of
# desensitize.method feedback): each alpha's heading corrected by time-varying LQR towards
# its own nominal path (docs/closed-loop.md).
feedback:
  law: tvlqr
  Q: {x1: 1.0, x2: 1.0}
  R: {u: 1.0}
  Qf: {x2: 1.0}

montecarlo:
  samples: 100
  distribution: uniform
  seed: 0

transcription:
  method: radau
  segments: 20
  degree: 4
