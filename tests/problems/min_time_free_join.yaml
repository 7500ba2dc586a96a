# Minimum time rest to rest over 1 with |u| <= 1 (tf = 2, the switch at t = 1; Bryson and
# Ho, section 7.2) as two phases that meet at a free join: one that may only accelerate
# (0 <= u <= 1) and one that may only brake (-1 <= u <= 0). The join is then the switch.
format: 1
name: min_time_free_join
time: {initial: 0.0}
states:
  x: {initial: 0.0, final: 1.0}
  v: {initial: 0.0, final: 0.0}
controls:
  u: {lower: -1.0, upper: 1.0}
parameters:
  b: {nominal: 1.0, range: [0.95, 1.05]}
dynamics:
  x: v
  v: b*u
cost:
  terminal: t
desensitize:
  weights: {b: 1.0}
  alpha: [0]
phases:
  - name: accelerate
    time: {final: {guess: 0.7, lower: 0.1, upper: 5.0}}
    controls: {u: {lower: 0.0, upper: 1.0, guess: 1.0}}
  - name: brake
    time: {final: {guess: 1.5, lower: 1.0, upper: 10.0}}
    controls: {u: {lower: -1.0, upper: 0.0, guess: -1.0}}
