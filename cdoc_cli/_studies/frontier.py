"""The paper's Problems 1 and 2 as constraints, beside the alpha sweep that approximates them.

Problem 1: minimise J subject to J_c <= D; Problem 2: minimise J_c subject to J <= J_bar,
with J_c the sensitivity cost (the sweep's `sensitivity`). Every alpha-sweep solution is
feasible for Problem 1 with D = its own J_c, so no sweep point can lie below the frontier.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._numerics.solution import Solution
from .._numerics.transcription import transcribe
from .study import Study


@dataclass
class FrontierPoint:
    bound: float  # D (Problem 1) or J_bar (Problem 2)
    solution: Solution

    @property
    def J(self) -> float:
        return self.solution.J

    @property
    def J_c(self) -> float:
        return self.solution.sensitivity

    @property
    def status(self) -> str:
        return self.solution.status


def bounds_from_sweep(sweep: list[Solution], points: int, bound: str) -> np.ndarray:
    """D over the sweep's sensitivities (geometric), or J_bar over its costs (linear)."""
    solved = [s for s in sweep if s.solved]
    if bound == "sensitivity":
        values = np.array([s.sensitivity for s in solved if s.sensitivity > 0])
        if values.size == 0:
            return np.array([])
        return np.geomspace(values.min(), values.max(), points)
    values = np.array([s.J for s in solved])
    # J_bar = min J admits only the unconstrained optimum (a degenerate NLP): start above.
    return np.linspace(values.min(), values.max(), points + 1)[1:]


def solve_frontier(study: Study, sweep: list[Solution], bounds: np.ndarray,
                   bound: str = "sensitivity", progress=None) -> list[FrontierPoint]:
    """Solve Problem 1 (bound = "sensitivity") or 2 ("cost") at every bound.

    Each solve starts from the sweep solution that satisfies the bound most tightly
    (nearest feasible point of the penalty family), so no guess has to be made up.
    """
    mode = "bound-sensitivity" if bound == "sensitivity" else "bound-cost"
    transcription = transcribe(study.scheme, study.augmented, study.mesh, study.solver,
                               mode=mode)
    solved = [s for s in sweep if s.solved]
    measure = (lambda s: s.sensitivity) if bound == "sensitivity" else (lambda s: s.J)
    result = []
    for value in bounds:
        feasible = [s for s in solved if measure(s) <= value]
        start = (max(feasible, key=measure) if feasible else min(solved, key=measure))
        solution = transcription.solve(float(value), start=transcription.start_from(start))
        result.append(FrontierPoint(bound=float(value), solution=solution))
        if progress:
            progress(1)
    return result
