# A damped plant driven toward a position limit (issue 23's "bound arc" report, in cdoc's
# own version): x' = v, v' = -2 v + k u from x = 0, v = 1, with x <= 0.1 and
# -5 <= u <= 5, pulled toward x = 0.5. The control brakes on its bound u = -5 from t = 0
# and leaves it at about t = 0.06, just after the first breakpoint of a 20-segment mesh,
# then the state rides its limit. tests/test_junctions.py checks the sweep against the
# same file solved to 1e-8.
name: damped_limit
time: {final: 3.0}
states:
  x: {initial: 0.0, upper: 0.1}
  v: {initial: 1.0}
controls:
  u: {lower: -5.0, upper: 5.0}
parameters:
  k: {nominal: 1.0, range: [0.9, 1.1]}
dynamics:
  x: v
  v: -2*v + k*u
cost:
  running: (x - 0.5)^2 + 0.1*u^2
desensitize:
  weights: {k: 1.0}
  alpha: [0, 10]
