# x' = p u from 0 with 0 <= u <= 1, stopped at x = 1: the fastest control is u = 1, so a
# replay with parameter p stops at t = 1 / p exactly, and one with p <= 1 / 3 (tf upper
# bound 3) never stops in time. The stop's rate p u contains the control: alpha = 0 only.
name: stop_or_not
time:
  final: {guess: 0.8, lower: 0.1, upper: 3.0}
  stop: x - 1
states:
  x: {initial: 0.0, guess: [0.0, 1.0]}
controls:
  u: {lower: 0.0, upper: 1.0, guess: 1.0}
parameters:
  p: {nominal: 1.0, range: [0.2, 1.5]}
dynamics:
  x: p*u
cost:
  terminal: t
desensitize:
  weights: {p: 1.0}
  alpha: [0]
montecarlo:
  samples: 50
  distribution: uniform
  seed: 3
