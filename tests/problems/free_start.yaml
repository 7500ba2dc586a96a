# x(t0) left free (the format allows it): the solve picks it, and every replay (Monte-Carlo,
# cdoc check, the methods' finite differences) must start where the solution starts.
name: free_start
time: {final: 2.0}
states:
  x: {final: 1.0, guess: 0.5}
controls:
  u: {}
parameters:
  a: {nominal: -1.0, range: [-1.2, -0.8]}
dynamics:
  x: a*x + u
cost:
  running: 0.5*(x^2 + u^2)
desensitize:
  weights: {a: 1.0}
  alpha: [0, 1, 10]
montecarlo: {samples: 30, seed: 2}
transcription: {segments: 10, degree: 6}
