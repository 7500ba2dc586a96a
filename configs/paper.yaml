# The paper's section 4 as one study: all five examples, their alphas, 100 Monte-Carlo
# draws each (uniform over the ranges of the problem files), as in the paper.
# Run: cdoc batch configs/paper.yaml
out: results/paper
jobs: 2
plots: true
problems:
  - file: ../problems/zermelo.yaml
  - file: ../problems/lqr_b.yaml
  - file: ../problems/lqr_a_stable.yaml
  - file: ../problems/lqr_a_unstable.yaml
  - file: ../problems/lqr_a_marginal.yaml
