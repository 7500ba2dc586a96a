# The Space Shuttle's entry (problems/published/shuttle_reentry.yaml) with the radius
# from the Earth's centre as the state, r = Re + h in feet: it moves between 1.0037 and
# 1.0124 Re, 0.9 % of its size, the way the issue's entry was first written.
name: shuttle_reentry_radius
title: Space Shuttle entry (radius state), largest crossrange (density scale height uncertain)
time:
  final: {guess: 2000.0, lower: 500.0, upper: 4000.0}
  stop: r - Re - 80000.0
states:
  r: {initial: 21162900.0, lower: 20902900.0, guess: [21162900.0, 20982900.0]}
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
  h: r - Re
  rho: rho0*exp(-h/hr)
  CL: -0.20704 + 0.029244*aoa
  CD: 0.07854 - 0.0061592*aoa + 0.000621408*aoa^2
  lift: 0.5*CL*S*rho*v^2
  drag: 0.5*CD*S*rho*v^2
  g: mu/r^2
dynamics:
  r: v*sin(gamma)
  phi: v/r*cos(gamma)*sin(psi)/cos(theta)
  theta: v/r*cos(gamma)*cos(psi)
  v: -drag/m - g*sin(gamma)
  gamma: lift/(m*v)*cos(bank*deg) + cos(gamma)*(v/r - g/v)
  psi: lift*sin(bank*deg)/(m*v*cos(gamma)) + v/(r*cos(theta))*cos(gamma)*sin(psi)*sin(theta)
cost:
  terminal: -theta
desensitize:
  weights: {hr: 1.0e8}
  alpha: [0.0]
montecarlo: {samples: 200, distribution: normal}
