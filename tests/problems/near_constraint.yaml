# An unstable scalar plant with a bounded control and a quadratic cost whose state decays
# toward the path constraint x >= 0 and stays above it (its smallest value is 3.3e-7):
# the constraint is never active, yet IPOPT's barrier keeps the iterate off it and, left
# alone, moved mu(t0) by 13 %, 24 % and 44 % at 100, 300 and 1000 segments.
name: near_constraint
time: {final: 5.0}
states:
  x: {initial: 1.0}
controls:
  u: {lower: -2.0, upper: 2.0}
parameters:
  a: {nominal: 1.0, range: [0.9, 1.1]}
dynamics:
  x: a*x + u
cost:
  running: 0.5*(x^2 + 0.1*u^2)
constraints:
  path: ["x >= 0"]
desensitize:
  weights: {a: 1.0}
transcription: {refine: false, degree: 4}
