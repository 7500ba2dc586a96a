# yaml-language-server: $schema=../../docs/problem.schema.json
# Zermelo's navigation problem of the paper (section 4.1) with no mesh given: x1' =
# cos u + p x2, x2' = sin u, x2(1) = 0, maximise x1(1). The optimum is the linear-tangent
# law tan u = p (1/2 - t) (Bryson and Ho 1975, section 2.7).
name: zermelo_linear_tangent
time: {final: 1.0}
states:
  x1: {initial: 0.0}
  x2: {initial: 0.0, final: 0.0}
controls:
  u: {lower: -3.141592653589793, upper: 3.141592653589793, guess: [1.0, -1.0]}
parameters:
  p: {nominal: 10.0, range: [9.0, 11.0]}
dynamics:
  x1: cos(u) + p*x2
  x2: sin(u)
cost:
  terminal: -x1
desensitize:
  weights: {p: 1.0}
