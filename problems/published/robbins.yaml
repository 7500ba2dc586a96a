# yaml-language-server: $schema=../../docs/problem.schema.json
# Robbins' problem (Robbins 1980, JOTA 31: a state constraint of third order), as in the
# test problems of control-toolbox/CTDirect.jl (test/problems/robbins.jl, from Bocop):
# x1''' = u with x1 >= 0, from x = (1, -2, 0) to x(10) = 0, minimising the integral of
# 3 x1 + u^2 / 2. CTDirect.jl quotes the optimum 19.4, to three digits. The optimal path
# touches x1 = 0 at infinitely many isolated points that accumulate before a final rest
# arc, so the two controls of the degree + 2 check nearly agree everywhere while J still
# moves: refinement must still find where. cdoc refined to 1e-9 (21,048 collocation
# points, stopped by the size limit at an estimate of 3e-9) gives J = 19.4317776.
name: robbins
time: {final: 10.0}
states:
  x1: {initial: 1.0, final: 0.0, lower: 0.0}
  x2: {initial: -2.0, final: 0.0}
  x3: {initial: 0.0, final: 0.0}
controls:
  u: {}
parameters:
  g: {nominal: 1.0, range: [0.9, 1.1]}   # control gain
dynamics:
  x1: x2
  x2: x3
  x3: g*u
cost:
  running: 3*x1 + 0.5*u^2
desensitize:
  weights: {g: 1.0}
