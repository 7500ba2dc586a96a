# yaml-language-server: $schema=../../docs/problem.schema.json
# The Goddard rocket in three phases, its bang-singular-bang thrust as three arcs: the
# greatest altitude a rocket launched vertically against drag and gravity reaches (the
# data, bounds and phases of yapss's src/yapss/examples/goddard_problem_3_phase.py, whose
# tests assert h(tf) = 18550.8718638 ft to 1e-8). Feet, slugs, seconds.
# - boost at full thrust Tm until the singular surface S = m g - (1 + v/c) D = 0: the
#   phase ends at that event (time.stop), so S = 0 where the singular arc begins;
# - the singular arc, its thrust set by S' = 0 (a path equality: S stays 0), within
#   1 % and 99 % of Tm as in yapss (yapss imposes S = 0 itself on its Lobatto points;
#   its rate, which reads the thrust, is what a Radau point can hold without ringing);
# - coasting with the engine off to the free final time; all the fuel burnt, m(tf) = 1.
# The drag D carries a factor kd (1 as published) as the uncertain parameter: alpha = 0
# is the published problem. (With the drag coefficient sigma = 5.49e-5 itself as the
# parameter, mu_sigma grows to 1e8 and IPOPT does not converge from this guess.)
# The event join's stopping-condition factor reads the thrust of the singular arc at the
# join, so alpha > 0 is refused (docs/phases.md).
format: 1
name: goddard_three_phase
title: Goddard rocket in three phases, boost, singular arc, coast (drag factor uncertain)
time: {initial: 0.0}
states:
  h: {initial: 0.0, lower: 0.0, upper: 20000.0, guess: [0.0, 18000.0]}
  v: {initial: 0.0, lower: 0.0, upper: 10000.0, guess: 500.0}
  m: {initial: 3.0, final: 1.0, lower: 1.0, upper: 3.0, guess: [3.0, 1.0]}
controls:
  T: {lower: 1.93044, upper: 191.11356, guess: 100.0}
parameters:
  kd: {nominal: 1.0, range: [0.9, 1.1]}
constants: {sigma: 5.49153484923381010e-05, Tm: 193.044, g: 32.174,
            c: 1580.9425279876559, h0: 23800.0}
definitions:
  D: kd*sigma*v^2*exp(-h/h0)
  S_v: -D/c - (1 + v/c)*2*kd*sigma*v*exp(-h/h0)  # dS/dv
  S_dot: (1 + v/c)*D/h0*v + S_v*((T - D)/m - g) - g*T/c  # S_h h' + S_v v' + S_m m'
dynamics:
  h: v
  v: (T - D)/m - g
  m: -T/c
cost: {terminal: -h}
desensitize:
  weights: {kd: 1.0}
  alpha: [0]
phases:
  - name: boost
    time: {final: {guess: 10.0, lower: 1.0, upper: 40.0}, stop: m*g - (1 + v/c)*D}
    controls:
      T: {lower: 193.044, upper: 193.044, guess: 193.044}
    states:
      h: {guess: [0.0, 5000.0]}
      v: {guess: [0.0, 790.0]}
      m: {guess: [3.0, 1.32]}
  - name: singular
    time: {final: {guess: 22.0, lower: 10.5, upper: 60.0}}
    constraints:
      path: [S_dot == 0]
    controls:
      T: {lower: 1.93044, upper: 191.11356, guess: 60.0}
    states:
      h: {guess: [5000.0, 11000.0]}
      v: {guess: [790.0, 788.0]}
      m: {guess: [1.32, 1.0]}
  - name: coast
    time: {final: {guess: 42.0, lower: 22.5, upper: 100.0}}
    controls:
      T: {lower: 0.0, upper: 0.0, guess: 0.0}
    states:
      h: {guess: [11000.0, 18550.0]}
      v: {guess: [788.0, 0.0]}
      m: {guess: 1.0}
