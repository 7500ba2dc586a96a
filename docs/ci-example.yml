# An example CI job (GitHub Actions) for a project that keeps its problems and a baseline
# of their results in its repository: it runs the paper's batch, shows report.md as the
# job summary, fails when a number moved beyond the tolerance from the committed baseline
# (cdoc batch --baseline, as cdoc diff), and keeps the results as an artifact either way.
#
# Make the baseline once, review it, and commit it:
#   cdoc batch configs/paper.yaml --out baseline/paper --no-plots
# After a change that is meant to move numbers, re-make it in the same commit.
name: cdoc regression
on: [push, pull_request]
jobs:
  paper:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: pip install .
      - name: Run the paper batch against the baseline
        run: cdoc batch configs/paper.yaml --out results/paper --baseline baseline/paper --rtol 1e-6
      - name: Job summary
        if: always()
        run: cat results/paper/report.md >> "$GITHUB_STEP_SUMMARY"
      - uses: actions/upload-artifact@v4
        if: always()
        with: {name: cdoc-results, path: results/paper}
