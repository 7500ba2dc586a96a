# Exercises what the paper's examples do not: two parameters (one in the terminal cost,
# one in the running cost), constants, t0 != 0, a time-varying weight, normal draws, a
# path constraint, a terminal equality, two controls and a state guess.
name: features
time: {initial: 1.0, final: 3.0}
states:
  x: {initial: 1.0, guess: [1.0, 0.0]}
  v: {initial: 0.0, lower: -2.0, upper: 2.0}
controls:
  a: {lower: -3, upper: 3}
  w: {guess: 0.1}
parameters:
  k: {nominal: 0.5, std: 0.05}
  c: {nominal: 2.0, std: 0.2}
constants: {r: 0.1}
dynamics:
  x: v + 0.1*sin(t)*w
  v: -k*x + a - r*v*abs(v) / 10
cost:
  terminal: c*x^2 + v^2
  running: 0.5*(a^2 + w^2) + 0.1*k*x^2
constraints:
  terminal: ["x + v == 0.2"]
  path: ["a - v <= 2.5"]
desensitize:
  weights: {k: 1.0, c: "0.5 + 0.5*step(t - 2)"}
  alpha: [0, 1, 10]
montecarlo: {samples: 50, distribution: normal, seed: 3}
transcription: {segments: 12, degree: 6}
