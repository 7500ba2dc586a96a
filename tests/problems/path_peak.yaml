# A path limit broken between the replay's nodes: x' = b u with the cost
# integral of (u - cos(2 pi t))^2 / 2, so that u = cos(2 pi t) and a draw's path is
# x(t) = b sin(2 pi t) / (2 pi), highest at t = 1/4, inside a segment of the 13-segment
# mesh and between its dense-output points. A draw with b > 0.2 * 2 pi breaks x <= 0.2
# by b / (2 pi) - 0.2 (tests/test_violations.py).
name: path_peak
title: Integrator following a cosine under a limit it does not ride (gain uncertain)
time: {final: 1.0}
states:
  x: {initial: 0.0}
controls:
  u: {}
parameters:
  b: {nominal: 1.0, std: 0.2}   # actuator gain
dynamics:
  x: b*u
cost:
  running: 0.5*(u - cos(2*pi*t))^2
constraints:
  path: ["x <= 0.2"]
desensitize:
  weights: {b: 1.0}
  alpha: [0.0]
transcription: {segments: 13, degree: 6}
montecarlo: {distribution: normal, samples: 400, seed: 5}
