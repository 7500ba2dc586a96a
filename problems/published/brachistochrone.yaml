# yaml-language-server: $schema=../../docs/problem.schema.json
# The brachistochrone with a free final time (yapss' test problem, g = 32.174 ft/s^2):
# the fastest slide from rest at the origin to x = 1 with y (down) free. The optimum is
# the cycloid x = R (phi - sin phi), y = R (1 - cos phi) that reaches x = 1 at its
# lowest point, phi = pi (y free: v_y(tf) = 0), so R = 1 / pi and
# tf = pi sqrt(R / g) = sqrt(pi / g) = 0.312480130708665.
name: brachistochrone
time:
  final: {guess: 0.5, lower: 0.01, upper: 2.0}
states:
  x: {initial: 0.0, final: 1.0}
  y: {initial: 0.0}
  v: {initial: 0.0}
controls:
  theta: {guess: 1.0, lower: 0.0, upper: 3.14159}
parameters:
  g: {nominal: 32.174, range: [30.0, 34.0]}
dynamics:
  x: v*sin(theta)
  y: v*cos(theta)
  v: g*cos(theta)
cost:
  terminal: t
desensitize:
  weights: {g: 1.0}
