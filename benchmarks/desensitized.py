"""The desensitized rows of the published table in docs/numerics.md: alpha > 0 sweeps with
a switch, a bound arc or a free final time, each refined to the
default tolerance 1e-6 from the file (no mesh) or from the mesh named, with its points,
IPOPT's time per alpha (all its refinement's solves) and the whole sweep's time.

    python benchmarks/desensitized.py

The error column is against Pontryagin's conditions for the desensitized minimum time
(tests/test_junctions.py) and against the same file solved to 1e-8 for the damped plant
(tests/problems/damped_limit.yaml).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from test_junctions import desensitized_optimum  # noqa: E402
from test_published import PUBLISHED  # noqa: E402

import cdoc_cli as cdoc  # noqa: E402

DAMPED = ROOT / "tests" / "problems" / "damped_limit.yaml"


def desensitized_J(alpha: float) -> float:
    return desensitized_optimum(alpha)[0]


def damped_J(alpha: float, cache: dict = {}) -> float:  # noqa: B006 - a memo
    """The damped plant's J solved to 1e-8 from 40 segments: a second discretisation."""
    if not cache:
        fine = cdoc.load(DAMPED, segments=40, tolerance=1e-8).sweep([0.0, 10.0])
        cache.update({s.alpha: s.J for s in fine.solutions})
    return cache[alpha]


CASES = [  # (problem file, alphas, mesh overrides, J per alpha or None)
    (PUBLISHED / "desensitized_min_time.yaml", [0.0, 1.0, 2.0],
     {"segments": 30, "degree": 8}, desensitized_J),
    (PUBLISHED / "desensitized_min_time.yaml", [0.0, 1.0, 2.0], {}, desensitized_J),
    (DAMPED, [0.0, 10.0], {"segments": 20}, damped_J),
    (DAMPED, [0.0, 10.0], {"segments": 40}, damped_J),
]


def main() -> None:
    print("| problem | start mesh | alpha | status | J | error of J | J_s | points | "
          "IPOPT time | sweep time |")
    print("| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for path, alphas, mesh, reference in CASES:
        problem, name = cdoc.load(path, **mesh), path.stem
        start = f"{mesh['segments']} x {mesh.get('degree', 4)}" if mesh else "none (20 x 4)"
        clock = time.perf_counter()
        solutions = problem.sweep(alphas).solutions
        wall = time.perf_counter() - clock
        for solution in solutions:
            error = "" if reference is None else \
                f"{abs(solution.J - reference(solution.alpha)):.1e}"
            print(f"| {name} | {start} | {solution.alpha:g} | {solution.status} | "
                  f"{solution.J:.10g} | {error} | {solution.J_s:.10g} | "
                  f"{solution.mesh.points} | {solution.solve_s:.2f} s | "
                  f"{wall:.1f} s |", flush=True)


if __name__ == "__main__":
    main()
