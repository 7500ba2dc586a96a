# yaml-language-server: $schema=../../docs/problem.schema.json
# The hanging chain, COPS problem 4 (Dolan, More and Munson, Benchmarking optimization
# software with COPS 3.0, 2004): a chain of length L = 4 between heights a = 1 and b = 3
# minimises its potential energy. Isoperimetric: the length is a state s with s(1) = L.
# The optimum is the catenary x = c cosh((t - d) / c) + e through the end points.
name: hanging_chain
time: {final: 1.0}
states:
  x: {initial: 1.0, final: 3.0, guess: [1.0, 3.0]}
  s: {initial: 0.0, final: 4.0}
controls:
  u: {guess: 2.0}
parameters:
  rho: {nominal: 1.0, range: [0.9, 1.1]}   # density
dynamics:
  x: u
  s: sqrt(1 + u^2)
cost:
  running: rho*x*sqrt(1 + u^2)
desensitize:
  weights: {rho: 1.0}
