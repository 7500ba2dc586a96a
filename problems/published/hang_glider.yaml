# yaml-language-server: $schema=../../docs/problem.schema.json
# Range of a hang glider in a thermal updraft (Bulirsch, Nerz, Pesch and von Stryk 1993;
# Betts, Practical Methods for Optimal Control, 3rd ed., example 10.54): the largest
# x(tf) from 1000 m down to 900 m, with the initial and final velocity fixed, steering the
# lift coefficient cL in [0, 1.4]; tf is free. Betts gives x(tf) = 1248.03103 and
# tf = 98.436940 (as quoted by opty's example of the problem), so J = -1248.03103.
# The updraft's strength uc is the uncertain parameter.
name: hang_glider
title: Hang glider range in a thermal (updraft strength uncertain)
time:
  final: {guess: 77.6, lower: 10.0, upper: 200.0}
states:
  x: {initial: 0.0, lower: 0.0, guess: [0.0, 1000.0]}      # m
  y: {initial: 1000.0, final: 900.0}                        # m
  vx: {initial: 13.2275675, final: 13.2275675, lower: 0.0}  # m/s
  vy: {initial: -1.28750052, final: -1.28750052}            # m/s
controls:
  cL: {lower: 0.0, upper: 1.4, guess: 0.7}
parameters:
  uc: {nominal: 2.5, range: [2.0, 3.0]}   # m/s, the updraft's peak
constants: {r0: 100.0, m: 100.0, g: 9.80665, c0: 0.034, c1: 0.069662, S: 14.0, rho: 1.13}
definitions:
  X: (x/r0 - 2.5)^2
  w: vy - uc*(1 - X)*exp(-X)          # vertical airspeed
  v: sqrt(vx^2 + w^2)                 # airspeed
  D: 0.5*(c0 + c1*cL^2)*rho*S*v^2     # drag
  L: 0.5*cL*rho*S*v^2                 # lift
dynamics:
  x: vx
  y: vy
  vx: -(L*w + D*vx)/(m*v)
  vy: (L*vx - D*w)/(m*v) - g
cost:
  terminal: -x
desensitize:
  weights: {uc: 1.0}
