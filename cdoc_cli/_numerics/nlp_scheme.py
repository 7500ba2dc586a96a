"""The IPOPT plumbing every collocation scheme shares: cold, started and warm solves, the
polish, the tightened gap, the barrier gap and whether a solution touches an inequality,
all through the scheme's `NlpPolicy`. A scheme built on `NlpScheme` writes its NLP (and
`policy`), its guess and starts, its `Solution` from an `Outcome`, its estimate and law.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import replace

import numpy as np

from .nlp_policy import NlpPolicy, Outcome
from .solution import Solution
from .transcription import Transcription


class NlpScheme(Transcription):
    """A Transcription whose NLP IPOPT solves through `policy`."""

    policy: NlpPolicy

    @abstractmethod
    def initial_guess(self) -> np.ndarray:
        """The NLP vector of the file's guesses."""

    @abstractmethod
    def _solution(self, alpha: float, par: np.ndarray, outcome: Outcome) -> Solution:
        """The policy's outcome as a Solution on this mesh."""

    @abstractmethod
    def _primal_count(self) -> int:
        """How many of the NLP's variables, first in its vector, are states and controls
        (the bounds `touches_an_inequality` looks at)."""

    def _parameters(self, alpha: float, parameters: np.ndarray | None = None) -> np.ndarray:
        p0 = self.augmented.problem.p0 if parameters is None else \
            np.asarray(parameters, dtype=float)
        return np.concatenate([[alpha], p0])

    def _warm(self, solution: Solution | None) -> bool:
        """Whether `solution` is a primal-dual point of this very NLP."""
        return solution is not None and bool(solution.warm) and \
            solution.reference_mesh == self.mesh

    def solve(self, alpha: float, warm: Solution | None = None,
              parameters: np.ndarray | None = None,
              start: np.ndarray | None = None) -> Solution:
        """Solve at one alpha (or bound), from the user's guess, from the primal point
        `start`, or warm-started (primal and dual) from the solution `warm` on this mesh
        (from its interpolation onto this mesh otherwise)."""
        par = self._parameters(alpha, parameters)
        if warm is not None and self._warm(warm):
            outcome = self.policy.solve(par, warm=warm.warm)
        elif warm is not None:  # a solution on another mesh: a start, capped in iterations
            outcome = self.policy.solve(par, start=self.start_from(warm),
                                        using=self.policy.started_solver)
        else:
            outcome = self.policy.solve(par, start=self.initial_guess() if start is None
                                        else start)
        return self._solution(alpha, par, outcome)

    def polish(self, solution: Solution) -> Solution:
        """The solution again with the inequalities it does not touch removed
        (NlpPolicy.polish); `solution` itself when nothing is inactive or the polish does
        not converge."""
        if not self._warm(solution):
            return solution
        par = self._parameters(solution.alpha)

        def accept(outcome: Outcome) -> Solution | None:
            polished = self._solution(solution.alpha, par, outcome)
            return polished if polished.status == "solved" else None

        result = self.policy.polish(solution.warm, par, accept)
        if result is None:
            return solution
        polished, bounds = result
        return replace(polished, bounds=bounds, solve_s=polished.solve_s + solution.solve_s,
                       iterations=polished.iterations + solution.iterations)

    def tighten(self, solution: Solution, gap: float) -> Solution:
        """The solution again with IPOPT's duality gap driven to about `gap`
        (NlpPolicy.tighten); `solution` itself where that does not converge."""
        if not self._warm(solution):
            return solution
        par = self._parameters(solution.alpha)
        tightened = self._solution(solution.alpha, par, self.policy.tighten(
            solution.warm, par, solution.bounds, gap))
        if tightened.status != "solved":
            return solution
        return replace(tightened, bounds=solution.bounds,
                       solve_s=tightened.solve_s + solution.solve_s,
                       iterations=tightened.iterations + solution.iterations)

    def touches_an_inequality(self, solution: Solution) -> bool:
        """Whether the solution sits on a bound of a state or a control, or on a path
        constraint, anywhere (equalities and the final time's bounds aside): where an
        inequality becomes active the control may switch or bend inside a segment, and
        the collocation polynomials then smear the corner without any state error that
        the estimate would see."""
        if not self._warm(solution):
            return False
        return self.policy.touches(solution.warm, self._parameters(solution.alpha),
                                   self._primal_count())

    def barrier_gap(self, solution: Solution) -> float:
        """NlpPolicy.barrier_gap of the solution; 0 for one of another NLP."""
        if not self._warm(solution):
            return 0.0
        return self.policy.barrier_gap(solution.warm, self._parameters(solution.alpha))
