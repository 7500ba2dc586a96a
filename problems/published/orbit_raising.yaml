# yaml-language-server: $schema=../../docs/problem.schema.json
# Orbit raising (Bryson and Ho, Applied Optimal Control, section 2.7; yapss's example
# src/yapss/examples/orbit_raising.py): the largest circular orbit a low-thrust vehicle
# reaches in a fixed time, in units of the initial orbit (mu = r0 = m0 = 1), thrusting
# throughout at T = 0.1405 while its mass falls at 0.0749. The thrust angle beta is
# written as engineers write it, unbounded and seen only through its sine and cosine, so
# the solver may return it a whole turn off from point to point (cdoc unwraps it).
# yapss's tests quote r(tf) = 1.5252777 (maximised), so J = -r(tf) = -1.5252777.
name: orbit_raising
title: Orbit raising, fixed time (thrust uncertain)
time:
  final: 3.32
states:
  r: {initial: 1.0, lower: 1.0, upper: 10.0, guess: [1.0, 1.5]}
  theta: {initial: 0.0, lower: -3.14159, upper: 3.14159, guess: [0.0, 3.14159]}
  vr: {initial: 0.0, final: 0.0, lower: -10.0, upper: 10.0, guess: 0.0}
  vt: {initial: 1.0, lower: -10.0, upper: 10.0, guess: [1.0, 0.5]}
controls:
  beta: {guess: 0.0}
constants: {m0: 1.0, mdot: 0.0749}
parameters:
  T: {nominal: 0.1405, range: [0.13, 0.15]}
dynamics:
  r: vr
  theta: vt/r
  vr: vt^2/r - 1/r^2 + T*sin(beta)/(m0 - mdot*t)
  vt: -vr*vt/r + T*cos(beta)/(m0 - mdot*t)
constraints:
  terminal: ["vt == sqrt(1/r)"]
cost:
  terminal: -r
desensitize:
  weights: {T: 1.0}
  alpha: [0.0]
