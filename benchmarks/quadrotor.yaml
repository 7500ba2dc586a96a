# yaml-language-server: $schema=../docs/problem.schema.json
# The benchmarks' large problem (issue 13): a planar quadrotor, 6 states, 2 rotor thrusts
# and 3 uncertain parameters (mass, inertia, drag), flown from rest at the origin toward
# a hover at (1, 1) in 3 s, trading the thrust squared against the distance to it along
# the way and at the end; 100 segments x degree 4, so the C-DOC NLP carries 15 states per
# node (x, lambda, mu), about 6,800 unknowns.
# benchmarks/baseline.py writes the same NLP by hand.
format: 1
name: quadrotor
title: "Planar quadrotor to a hover, uncertain mass, inertia and drag"

time:
  initial: 0.0
  final: 3.0

states:
  x: {initial: 0.0}
  y: {initial: 0.0}
  theta: {initial: 0.0}
  vx: {initial: 0.0}
  vy: {initial: 0.0}
  omega: {initial: 0.0}

controls:
  T1: {lower: 0.0, upper: 20.0, guess: 4.905}
  T2: {lower: 0.0, upper: 20.0, guess: 4.905}

parameters:
  m: {nominal: 1.0, range: [0.9, 1.1]}
  I: {nominal: 0.05, range: [0.045, 0.055]}
  c: {nominal: 0.1, range: [0.05, 0.15]}

constants:
  g: 9.81
  L: 0.25

dynamics:
  x: vx
  y: vy
  theta: omega
  vx: -(T1 + T2)*sin(theta)/m - c*vx
  vy: (T1 + T2)*cos(theta)/m - g - c*vy
  omega: (T1 - T2)*L/I

cost:
  running: 0.05*(T1^2 + T2^2) + 5*((x - 1)^2 + (y - 1)^2)
  terminal: 20*((x - 1)^2 + (y - 1)^2 + vx^2 + vy^2 + theta^2)

desensitize:
  weights: {m: 1.0, I: 1.0, c: 1.0}
  alpha: [0, 1, 10]

montecarlo:
  samples: 1000
  seed: 0

transcription:
  segments: 100
  degree: 4
  refine: false      # a fixed mesh: the benchmark times one NLP
  tolerance: 1.0e-3  # what 100 x 4 resolves of mu_I (1.5e-4); refinement would go on
