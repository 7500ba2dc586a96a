# yaml-language-server: $schema=../../docs/problem.schema.json
# The hyper-sensitive problem, linear form (Rao and Mease 2000; the form dymos tests):
# x' = -x + u, J = 1/2 integral of (x^2 + u^2), x(0) = 1.5, x(tf) = 1, tf = 10000. The
# solution is two boundary layers of width about 1/sqrt(2) joined by x = 0: stiff for
# any uniform mesh. Closed form: x = c1 exp(sqrt(2) t) + c2 exp(-sqrt(2) t).
name: hypersensitive
time: {final: 10000.0}
states:
  x: {initial: 1.5, final: 1.0}
controls:
  u: {}
parameters:
  a: {nominal: 1.0, range: [0.9, 1.1]}   # decay rate
dynamics:
  x: -a*x + u
cost:
  running: 0.5*(x^2 + u^2)
desensitize:
  weights: {a: 1.0}
