# The two-stage ascent (problems/two_stage_ascent.yaml) staging at burnout: the boost
# ends where the mass left reaches 0.95 (time.stop), so a perturbed flight stages at its
# own burnout and mu(t0) carries the join's stopping-condition terms (docs/phases.md).
# c reads the thrust at the join, so alpha = 0 only (alpha > 0 is refused).
format: 1
name: two_stage_burnout
time: {initial: 0.0}
states:
  h: {initial: 0.0}
  v: {initial: 0.0}
  m: {initial: 1.0, lower: 0.1}
controls:
  u: {guess: 1.0}
parameters:
  c2: {nominal: 1.0, range: [0.9, 1.1]}
  d: {nominal: 0.3, range: [0.25, 0.35]}
  k: {nominal: 0.05, range: [0.045, 0.055]}
constants: {g: 0.5, c1: 1.2}
dynamics:
  h: v
  v: c1*u/m - g
  m: -k*u
cost:
  terminal: -h
  running: 0.5*u^2
desensitize:
  weights: {c2: 1.0, d: 1.0, k: 1.0}
  alpha: [0]
transcription: {tolerance: 1.0e-8}
montecarlo: {samples: 50, seed: 0}
phases:
  - name: boost
    time: {final: {guess: 1.0, lower: 0.2, upper: 1.5}, stop: m - 0.95}
  - name: sustain
    time: {final: 2.0}
    dynamics: {h: v, v: c2*u/m - g, m: -0.05*u}
links:
  - jump: {m: m - d}
