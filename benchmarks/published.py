"""The table of published problems in docs/numerics.md: each solved from its file (no mesh) with
refinement to 1e-8 (or the looser tolerance tests/test_published.py gives it), beside the
uniform degree-4 mesh a user would need for the same J. Multi-phase problems (PHASED) give
their points over all phases, and their uniform mesh has that many segments in each.

    python benchmarks/published.py [name ...]     # all of them, or only those named

For each problem: cdoc's J, its error against the reference of tests/test_published.py,
the collocation points and the time, then the smallest uniform 20 * 2^k x 4 mesh (up to
10240 points), solved without refinement, whose J is as close to the reference: within
cdoc's error or the tolerance (relative to max(1, |J|)), whichever is larger.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from test_published import PHASED, PUBLISHED, REFERENCES, tolerances  # noqa: E402

import cdoc_cli as cdoc  # noqa: E402


def solve(name: str, **overrides):
    """One alpha = 0 solve through the public API, timed with the problem's build."""
    problem = cdoc.load(PUBLISHED / f"{name}.yaml", **overrides)
    start = time.perf_counter()
    solution = problem.solve(0.0) if isinstance(problem, cdoc.PhasedProblem) else \
        problem.sweep([0.0]).solutions[0]
    return solution, time.perf_counter() - start


def points(solution) -> int:
    """Collocation points of a solution, over every phase of a multi-phase one."""
    phases = getattr(solution, "phases", None)
    return sum(phase.mesh.points for phase in phases) if phases else solution.mesh.points


def main(names: list[str]) -> None:
    references = {**REFERENCES, **PHASED}
    unknown = sorted(set(names) - set(references))
    if unknown:
        sys.exit(f"published.py: no published problem {', '.join(unknown)} "
                 f"(there are {', '.join(sorted(references))})")
    print("| problem | reference J | cdoc J | error | points | time | uniform points for the "
          "same error |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name in sorted(names or references):
        reference = references[name]()
        tolerance, _ = tolerances(name, reference)
        ours, seconds = solve(name, tolerance=tolerance)
        error = abs(ours.J - reference)
        target = max(error, tolerance * max(1.0, abs(reference)))
        uniform = "> 10240"
        segments = 20
        while segments * 4 <= 10240:
            theirs, _ = solve(name, tolerance=tolerance, refine=False, segments=segments)
            if theirs.converged and abs(theirs.J - reference) <= target:
                uniform = str(points(theirs))
                break
            segments *= 2
        label = name if tolerance == 1e-8 else f"{name} (to {tolerance:g})"
        print(f"| {label} | {reference:.10g} | {ours.J:.10g} | {error:.1e} | "
              f"{points(ours)} | {seconds:.2f} s | {uniform} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
