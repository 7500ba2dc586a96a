# A quick study for CI: two problems, three and two alphas, 40 draws, coarse meshes.
# Run: cdoc batch configs/smoke.yaml
out: results/smoke
jobs: 1
plots: true
overrides:
  samples: 40
  seed: 7
problems:
  - {file: ../problems/zermelo.yaml, alpha: [0, 100, 10000], segments: 10}
  - {file: ../problems/lqr_b.yaml, alpha: [0, 1000], segments: 10, degree: 8}
