# Draws that fail on purpose: x' = p x^2 + u blows up before tf for large p, and the
# terminal cost sqrt(p - 0.35) x^2 is not a number for p < 0.35.
name: blowup
time: {final: 1.0}
states:
  x: {initial: 1.0}
controls:
  u: {lower: -1, upper: 1}
parameters:
  p: {nominal: 0.5, range: [0.2, 4.0]}
dynamics:
  x: p*x^2 + u
cost:
  terminal: sqrt(p - 0.35)*x^2
  running: 0.1*u^2
desensitize:
  weights: {p: 1.0}
  alpha: [0, 1]
montecarlo: {samples: 40, seed: 1}
transcription: {segments: 10, degree: 4}
