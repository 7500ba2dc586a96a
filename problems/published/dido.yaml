# yaml-language-server: $schema=../../docs/problem.schema.json
# Dido's problem, the isoperimetric original: the curve of length L = 1.2 between (0, 0)
# and (1, 0) that encloses the largest area is a circular arc. With the half-angle theta
# of sin(theta) / theta = 1 / L and R = L / (2 theta), the area is
# R^2 (theta - sin(theta) cos(theta)) = 0.19938507545, so J* = -0.19938507545. The bounds
# on y and u are never reached; they keep the first iterates of the NLP in range.
name: dido
time: {final: 1.0}
states:
  y: {initial: 0.0, final: 0.0, guess: 0.2, lower: 0.0, upper: 1.0}
  s: {initial: 0.0, final: 1.2}
controls:
  u: {lower: -5.0, upper: 5.0}   # inactive: the arc leaves at slope tan(theta) = 1.65
parameters:
  w: {nominal: 1.0, range: [0.9, 1.1]}   # an areal weight
dynamics:
  y: u
  s: sqrt(1 + u^2)
cost:
  running: -w*y
desensitize:
  weights: {w: 1.0}
