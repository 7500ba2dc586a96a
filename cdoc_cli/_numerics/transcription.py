"""The transcription interface: what a study asks of a scheme that turns the desensitized
problem on a mesh into an NLP, and the registry `transcription.method` chooses from.

A scheme is one class implementing `Transcription` and one `schemes.SCHEMES` entry; IPOPT
itself is driven by `nlp_policy.NlpPolicy`, which knows no scheme, and the refinement
driver (`refinement`) asks the scheme only for these methods. cdoc has one scheme today,
hp Legendre-Gauss-Radau collocation (`radau`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from .._model.augmented import Desensitized
from .._model.schemes import SCHEMES
from .accuracy import Accuracy
from .collocation import Mesh
from .control_law import ControlLaw
from .nlp_policy import SolverOptions
from .solution import Solution


class Transcription(ABC):
    """The NLP of one desensitized problem on one mesh, solvable for any alpha.

    `mode` "penalty" minimises J + alpha J_c; "bound-sensitivity" and "bound-cost" are the
    paper's Problems 1 (min J, J_c <= alpha) and 2 (min J_c, J <= alpha)."""

    MODES = ("penalty", "bound-sensitivity", "bound-cost")

    augmented: Desensitized
    mesh: Mesh
    nz: int  # augmented states per node
    augmented_names: list[str]
    variable_count: int
    constraint_count: int

    @abstractmethod
    def solve(self, alpha: float, warm: Solution | None = None,
              parameters: np.ndarray | None = None,
              start: np.ndarray | None = None) -> Solution:
        """Solve at one alpha from the file's guess, from the primal point `start`
        (`start_from`), or warm-started from `warm` (primal-dual on the same mesh)."""

    @abstractmethod
    def start_from(self, solution: Solution) -> np.ndarray:
        """A primal starting point from a solution on any mesh."""

    @abstractmethod
    def check_guess(self) -> tuple[str, str] | None:
        """(YAML path, message) of the first expression not finite at the guess, or None."""

    @abstractmethod
    def estimate(self, solution: Solution) -> Accuracy:
        """The scheme's own error estimate of a solution of this scheme on any mesh, per
        segment of its mesh."""

    @abstractmethod
    def control_law(self, solution: Solution) -> ControlLaw:
        """The open-loop law a replay applies for this solution."""

    # The NLP refinements: each returns `solution` itself where it does not apply.

    @abstractmethod
    def polish(self, solution: Solution) -> Solution:
        """The solution with the inequalities it does not touch removed."""

    @abstractmethod
    def tighten(self, solution: Solution, gap: float) -> Solution:
        """The solution with IPOPT's duality gap driven down to about `gap`."""

    @abstractmethod
    def barrier_gap(self, solution: Solution) -> float:
        """How far IPOPT's interior point leaves the objective from the NLP's optimum."""

    @abstractmethod
    def touches_an_inequality(self, solution: Solution) -> bool:
        """Whether the solution sits on a state or control bound or a path constraint."""


def transcribe(method: str, augmented: Desensitized, mesh: Mesh,
               solver: SolverOptions | None = None, mode: str = "penalty",
               graph: str = "SX") -> Transcription:
    """The `method` scheme's NLP of `augmented` on `mesh`."""
    return SCHEMES[method].load()(augmented, mesh, solver, mode=mode, graph=graph)
