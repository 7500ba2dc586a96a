# yaml-language-server: $schema=../../docs/problem.schema.json
# Orbit raising (orbit_raising.yaml) as an engineer writes it: kilometres, km/s and
# seconds from a circular orbit of 300 km altitude (r0 = 6678.137 km, mu = 398600.4418
# km^3/s^2; time unit sqrt(r0^3 / mu) = 864.4 s, so tf = 3.32 units = 2869.8 s, the thrust
# acceleration 0.1405 units = 1.2558e-3 km/s^2 and the mass flow 0.0749 units = 8.665e-5
# 1/s). The optimum is the nondimensional one times r0: J = -1.5252777 x 6678.137 km
# (yapss's tests/examples/test_orbit_raising.py). Written so, the NLP spans eleven orders
# of magnitude (a radius of 1e4, an acceleration of 1e-3, co-states of 1e6): IPOPT on it
# as written (transcription.scaling: none) gives up after 2,144 iterations; scaled (the
# default) it takes about as many as the nondimensional form.
name: orbit_raising_km
title: Orbit raising in km, km/s and s from a 300 km orbit (thrust uncertain)
time:
  final: 2869.8036405459384
states:
  r: {initial: 6678.137, lower: 6678.137, upper: 66781.37, guess: [6678.137, 10017.2055]}
  theta: {initial: 0.0, lower: -3.14159, upper: 3.14159, guess: [0.0, 3.14159]}
  vr: {initial: 0.0, final: 0.0, lower: -77.25760232077137, upper: 77.25760232077137, guess: 0.0}
  vt: {initial: 7.725760232077136, lower: -77.25760232077137, upper: 77.25760232077137, guess: [7.725760232077136, 3.862880116038568]}
controls:
  beta: {guess: 0.0}
constants: {mu: 398600.4418, mdot: 8.664983084093325e-05}
parameters:
  a: {nominal: 0.0012557507652924777, range: [0.0011619046226905487, 0.0013406591800275561]}
dynamics:
  r: vr
  theta: vt/r
  vr: vt^2/r - mu/r^2 + a*sin(beta)/(1 - mdot*t)
  vt: -vr*vt/r + a*cos(beta)/(1 - mdot*t)
constraints:
  terminal: ["vt == sqrt(mu/r)"]
cost:
  terminal: -r
desensitize:
  weights: {a: 1.0}
  alpha: [0.0]
