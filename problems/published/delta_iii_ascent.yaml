# yaml-language-server: $schema=../../docs/problem.schema.json
# Delta III launch to a transfer orbit, largest final mass (Betts, Practical Methods for
# Optimal Control and Estimation Using Nonlinear Programming, 2nd ed., example 6.15:
# m(tf) = 7529.712 kg, as ASSET's doc/examples/Delta3.rst quotes it; the data and bounds
# as in yapss's src/yapss/examples/delta_iii_ascent.py, whose tests assert 7529.712287 kg
# to 1e-8 on a 5 x 5 mesh a phase). Four phases with fixed joins: six solid boosters and
# the first stage (to 75.2 s), three boosters and the first stage (to 150.4 s), the first
# stage alone (to 261 s), the second stage to a free final time; each join drops the
# empty mass of what burnt out (a jump of m). Inertial Cartesian position (m) and
# velocity (m/s) from the Earth's centre, the thrust direction u as three components of
# length at most one (yapss holds it at exactly one; the optimum uses the whole thrust,
# |u| = 1 to 5e-9), exponential air turning with the Earth, five orbital elements at tf.
# The guess is linear in each phase between points of a great circle from the launch
# site to the target's perigee; in the last phase both ends are raised to 427 km, so its
# chord stays 200 km above the ground (a chord through the Earth meets an air density of
# 1e12 times sea level's, and IPOPT never recovers).
# The drag coefficient CD is a parameter (0.5 as published): alpha = 0 is the published
# problem. mu(t0) is 0 in cdoc's convention (the cost for the solved control held fixed):
# m(tf) falls at a fixed rate, so it moves with CD only through the orbit the terminal
# constraints demand, whose multipliers do not enter the co-states.
format: 1
name: delta_iii_ascent
title: Delta III ascent to a transfer orbit (drag coefficient uncertain)
time: {initial: 0.0}
states:
  x: {initial: 5605222.973039351, lower: -12756290.0, upper: 12756290.0, guess: [5605223.0, 4397287.0]}
  y: {initial: 0.0, lower: -12756290.0, upper: 12756290.0, guess: [0.0, 4243769.0]}
  z: {initial: 3043387.76095602, lower: -12756290.0, upper: 12756290.0, guess: [3043388.0, 2379475.0]}
  vx: {initial: 0.0, lower: -10000.0, upper: 10000.0, guess: [0.0, -5826.7]}
  vy: {initial: 408.7393528448438, lower: -10000.0, upper: 10000.0, guess: [408.7, 7819.6]}
  vz: {initial: 0.0, lower: -10000.0, upper: 10000.0, guess: [0.0, -3178.4]}
  m: {initial: 301454.0, lower: 4164.0, guess: [301454.0, 7500.0]}
controls:
  u1: {lower: -1.1, upper: 1.1, guess: 0.0}
  u2: {lower: -1.1, upper: 1.1, guess: 1.0}
  u3: {lower: -1.1, upper: 1.1, guess: 0.0}
parameters:
  CD: {nominal: 0.5, range: [0.4, 0.6]}
constants:
  mu_e: 3.986012e14      # m^3/s^2
  R_e: 6378145.0         # m
  h0: 7200.0             # m, density scale height
  rho0: 1.225            # kg/m^3
  omega_e: 7.29211585e-5 # rad/s
  S: 12.566370614359172  # m^2 (4 pi)
  Ts: 628500.0           # N, one booster
  T1: 1083100.0          # N, first stage
  T2: 110094.0           # N, second stage
  mdot_s: 226.19680851063830  # kg/s, one booster: 17010 kg in 75.2 s
  mdot_1: 366.09195402298850  # kg/s, first stage: 95550 kg in 261 s
  mdot_2: 24.028571428571428  # kg/s, second stage: 16820 kg in 700 s
  a_f: 24361140.0        # m
  e_f: 0.7308
  i_f: 28.5              # deg
  Omega_f: 269.8         # deg
  omega_f: 130.5         # deg
definitions:
  r: sqrt(x^2 + y^2 + z^2)
  rho: rho0*exp(-(r - R_e)/h0)
  wx: vx + omega_e*y     # velocity relative to the rotating air
  wy: vy - omega_e*x
  wz: vz
  drag: 0.5*rho*sqrt(wx^2 + wy^2 + wz^2)*CD*S/m
  g: mu_e/r^3
  thrust: (6*Ts + T1)/m
  speed2: vx^2 + vy^2 + vz^2
  rv: x*vx + y*vy + z*vz
  hx: y*vz - z*vy        # angular momentum
  hy: z*vx - x*vz
  hz: x*vy - y*vx
  ex: ((speed2 - mu_e/r)*x - rv*vx)/mu_e
  ey: ((speed2 - mu_e/r)*y - rv*vy)/mu_e
  ez: ((speed2 - mu_e/r)*z - rv*vz)/mu_e
  ecc: sqrt(ex^2 + ey^2 + ez^2)
  node: sqrt(hy^2 + hx^2)  # n = k x h = (-hy, hx, 0)
dynamics:
  x: vx
  y: vy
  z: vz
  vx: -g*x + thrust*u1 - drag*wx
  vy: -g*y + thrust*u2 - drag*wy
  vz: -g*z + thrust*u3 - drag*wz
  m: -(6*mdot_s + mdot_1)
cost:
  terminal: -m
constraints:
  path:
    - u1^2 + u2^2 + u3^2 <= 1
    - r >= R_e
  terminal:
    - 1/(2/r - speed2/mu_e) == a_f
    - ecc == e_f
    - acos(hz/sqrt(hx^2 + hy^2 + hz^2))*180/pi == i_f
    - 360 - acos(-hy/node)*180/pi == Omega_f
    - acos((-hy*ex + hx*ey)/(node*ecc))*180/pi == omega_f
desensitize:
  weights: {CD: 1.0}
  alpha: [0.0]
phases:
  - name: boosters_6
    time: {final: 75.2}
    states:
      x: {guess: [5605223.0, 5637233.0]}
      y: {guess: [0.0, 339029.0]}
      z: {guess: [3043388.0, 2994520.0]}
      vx: {guess: [0.0, -455.9]}
      vy: {guess: [408.7, 988.7]}
      vz: {guess: [0.0, -248.7]}
      m: {guess: [301454.0, 171864.0]}
  - name: boosters_3
    time: {final: 150.4}
    dynamics:
      x: vx
      y: vy
      z: vz
      vx: -g*x + (3*Ts + T1)/m*u1 - drag*wx
      vy: -g*y + (3*Ts + T1)/m*u2 - drag*wy
      vz: -g*z + (3*Ts + T1)/m*u3 - drag*wz
      m: -(3*mdot_s + mdot_1)
    states:
      x: {guess: [5637233.0, 5648187.0]}
      y: {guess: [339029.0, 681843.0]}
      z: {guess: [2994520.0, 2945114.0]}
      vx: {guess: [-455.9, -911.9]}
      vy: {guess: [988.7, 1568.6]}
      vz: {guess: [-248.7, -497.4]}
      m: {guess: [158184.0, 79624.0]}
  - name: first_stage
    time: {final: 261.0}
    dynamics:
      x: vx
      y: vy
      z: vz
      vx: -g*x + T1/m*u1 - drag*wx
      vy: -g*y + T1/m*u2 - drag*wy
      vz: -g*z + T1/m*u3 - drag*wz
      m: -mdot_1
    states:
      x: {guess: [5648187.0, 5625351.0]}
      y: {guess: [681843.0, 1190084.0]}
      z: {guess: [2945114.0, 2871484.0]}
      vx: {guess: [-911.9, -1582.5]}
      vy: {guess: [1568.6, 2421.5]}
      vz: {guess: [-497.4, -863.2]}
      m: {guess: [72784.0, 32294.0]}
  - name: second_stage
    time: {final: {guess: 924.0, lower: 262.0, upper: 961.0}}
    dynamics:
      x: vx
      y: vy
      z: vz
      vx: -g*x + T2/m*u1 - drag*wx
      vy: -g*y + T2/m*u2 - drag*wy
      vz: -g*z + T2/m*u3 - drag*wz
      m: -mdot_2
    states:
      x: {guess: [5956295.0, 4562962.0]}
      y: {guess: [1260098.0, 4403660.0]}
      z: {guess: [3040415.0, 2469125.0]}
      vx: {guess: [-1582.5, -5826.7]}
      vy: {guess: [2421.5, 7819.6]}
      vz: {guess: [-863.2, -3178.4]}
      m: {guess: [23464.0, 7500.0]}
links:
  - jump: {m: m - 6*2280.0}
  - jump: {m: m - 3*2280.0}
  - jump: {m: m - 8830.0}
