# The Space Shuttle's entry (problems/published/shuttle_reentry.yaml) scaled by hand:
# altitude in 100,000 ft, speed in 10,000 ft/s, time in 100 s. The reference for the
# automatic scaling's iteration count (tests/test_scaling.py).
name: shuttle_reentry_scaled
title: Space Shuttle entry (scaled by hand), largest crossrange (density scale height uncertain)
time:
  final: {guess: 20.0, lower: 5.0, upper: 40.0}
  stop: hk - 0.8
states:
  hk: {initial: 2.6, lower: 0.0, guess: [2.6, 0.8]}
  phi: {initial: 0.0, lower: 0.0, upper: 1.553343, guess: [0.0, 1.308997]}
  theta: {initial: 0.0, lower: -1.553343, upper: 1.553343, guess: [0.0, 0.436332]}
  vk: {initial: 2.56, final: 0.25, lower: 0.0001, guess: [2.56, 0.25]}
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
  T: 100.0                   # s, the unit of time
parameters:
  hr: {nominal: 23800.0, std: 500.0}  # density scale height, ft
definitions:
  h: 1.0e5*hk
  v: 1.0e4*vk
  r: Re + h
  rho: rho0*exp(-h/hr)
  CL: -0.20704 + 0.029244*aoa
  CD: 0.07854 - 0.0061592*aoa + 0.000621408*aoa^2
  lift: 0.5*CL*S*rho*v^2
  drag: 0.5*CD*S*rho*v^2
  g: mu/r^2
dynamics:
  hk: T*v*sin(gamma)/1.0e5
  phi: T*v/r*cos(gamma)*sin(psi)/cos(theta)
  theta: T*v/r*cos(gamma)*cos(psi)
  vk: T*(-drag/m - g*sin(gamma))/1.0e4
  gamma: T*(lift/(m*v)*cos(bank*deg) + cos(gamma)*(v/r - g/v))
  psi: T*(lift*sin(bank*deg)/(m*v*cos(gamma)) + v/(r*cos(theta))*cos(gamma)*sin(psi)*sin(theta))
cost:
  terminal: -theta
desensitize:
  weights: {hr: 1.0e8}
  alpha: [0.0]
montecarlo: {samples: 200, distribution: normal}
