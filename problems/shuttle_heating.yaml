# yaml-language-server: $schema=../docs/problem.schema.json
# The Space Shuttle's entry of largest crossrange under a heat-rate limit (Betts, Practical
# Methods for Optimal Control and Estimation Using Nonlinear Programming, 2nd ed., section
# 6.1, q <= 70 BTU/ft^2/s on the wing's leading edge; the heating model of dymos'
# examples/shuttle_reentry/heating_comp.py): problems/published/shuttle_reentry.yaml plus
# the limit, which the optimum rides for several hundred seconds. Betts quotes
# theta(tf) = 30.6255 deg, tf = 2198.67 s (dymos' test_reentry.py, checked there to 1e-2);
# cdoc solves it in about 70 s from no mesh at tolerance 1e-6 with theta(tf) = 30.6232 deg
# (J = -0.534476), tf = 2181.9 s.
#
# `cdoc montecarlo problems/shuttle_heating.yaml` then counts what the solve cannot see: on
# 200 draws of the density scale height every perturbed flight breaks the heat limit
# somewhere along the ridden arc (violated_heat = 1, up to 21 BTU/ft^2/s over it): draws
# on both sides of the nominal scale height do, not the half on one side. A margin
# (`{name: heat, constraint: "q <= 70", margin: 3}`, docs/robust-constraints.md) is not
# yet an answer here: measured on this machine, the first-order margin costs 1.1 deg of
# crossrange and still leaves 75 % of the draws over the limit (by at most 1.5), because
# the optimum makes sigma_q vanish where it rides the limit (0.02 BTU/ft^2/s at t = 100 s),
# and both it and the sigma-point margin end `inaccurate` at the 900 s budget.
name: shuttle_heating
title: Space Shuttle entry under a heat-rate limit, largest crossrange (density scale height uncertain)
time:
  final: {guess: 2000.0, lower: 500.0, upper: 4000.0}
  stop: h - 80000.0
states:
  h: {initial: 260000.0, lower: 0.0, guess: [260000.0, 80000.0]}
  phi: {initial: 0.0, lower: 0.0, upper: 1.553343, guess: [0.0, 1.308997]}
  theta: {initial: 0.0, lower: -1.553343, upper: 1.553343, guess: [0.0, 0.436332]}
  v: {initial: 25600.0, final: 2500.0, lower: 1.0, guess: [25600.0, 2500.0]}
  gamma: {initial: -0.017453292519943295, final: -0.08726646259971647,
          lower: -1.553343, upper: 1.553343, guess: [-0.017453292519943295, -0.08726646259971647]}
  psi: {initial: 1.5707963267948966, lower: 0.0, upper: 1.5707963267948966,
        guess: [1.5707963267948966, 0.174533]}
controls:
  aoa: {lower: -90.0, upper: 90.0, guess: 17.4}
  bank: {lower: -89.0, upper: 1.0, guess: [-75.0, 0.0]}
constants:
  Re: 20902900.0             # ft
  mu: 1.4076539e16           # ft^3/s^2
  m: 6309.442406912414       # slug (203,000 lb / 32.174 ft/s^2)
  S: 2690.0                  # ft^2
  rho0: 0.002378             # slug/ft^3
  deg: 0.017453292519943295  # rad per degree
parameters:
  hr: {nominal: 23800.0, std: 500.0}  # density scale height, ft
definitions:
  r: Re + h
  rho: rho0*exp(-h/hr)
  CL: -0.20704 + 0.029244*aoa
  CD: 0.07854 - 0.0061592*aoa + 0.000621408*aoa^2
  lift: 0.5*CL*S*rho*v^2
  drag: 0.5*CD*S*rho*v^2
  g: mu/r^2
  qr: 17700*sqrt(rho)*(0.0001*v)^3.07  # BTU/ft^2/s, Betts' heating model
  qa: 1.0672181 - 0.019213774*aoa + 0.00021286289*aoa^2 - 0.0000010117249*aoa^3
  q: qa*qr
dynamics:
  h: v*sin(gamma)
  phi: v/r*cos(gamma)*sin(psi)/cos(theta)
  theta: v/r*cos(gamma)*cos(psi)
  v: -drag/m - g*sin(gamma)
  gamma: lift/(m*v)*cos(bank*deg) + cos(gamma)*(v/r - g/v)
  psi: lift*sin(bank*deg)/(m*v*cos(gamma)) + v/(r*cos(theta))*cos(gamma)*sin(psi)*sin(theta)
constraints:
  path: [{name: heat, constraint: "q <= 70"}]   # BTU/ft^2/s
cost:
  terminal: -theta
desensitize:
  weights: {hr: 1.0e8}
  alpha: [0.0]
montecarlo: {samples: 200, distribution: normal}
