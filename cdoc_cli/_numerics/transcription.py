"""The transcription interface: what a study and refinement ask of a scheme that turns the
desensitized problem on a mesh into an NLP, and the registry `transcription.method`
chooses from.

A scheme is one class implementing `Transcription` (most build on `nlp_scheme.NlpScheme`,
the IPOPT plumbing they share) and one `schemes.SCHEMES` entry. It owns where its
unknowns sit on a mesh (`layout_on`, a `Layout`), its error estimate and its refinement
moves (the next mesh, the check's mesh, junctions, where two controls differ, the law a
replay applies); the refinement driver (`refinement`) and mesh sequencing know no scheme
and ask only for these. cdoc's scheme is hp Legendre-Gauss-Radau collocation (`radau`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from copy import copy

import numpy as np

from .._model.augmented import Desensitized
from .._model.schemes import SCHEMES
from . import accuracy
from .accuracy import Accuracy
from .control_law import Clipped, ControlLaw, OpenLoop
from .corners import place_junctions
from .layout import Layout
from .mesh import Mesh
from .nlp_policy import SolverOptions
from .solution import Solution


class Transcription(ABC):
    """The NLP of one desensitized problem on one mesh, solvable for any alpha.

    `mode` "penalty" minimises J + alpha J_c; "bound-sensitivity" and "bound-cost" are the
    paper's Problems 1 (min J, J_c <= alpha) and 2 (min J_c, J <= alpha)."""

    MODES = ("penalty", "bound-sensitivity", "bound-cost")

    augmented: Desensitized
    mesh: Mesh
    layout: Layout  # the scheme's unknowns on `mesh`
    nz: int  # augmented states per node
    augmented_names: list[str]
    variable_count: int
    constraint_count: int

    @abstractmethod
    def __init__(self, augmented: Desensitized, mesh: Mesh, solver: SolverOptions | None = None,
                 mode: str = "penalty", graph: str = "SX"):
        """The NLP of `augmented` on `mesh` in `mode`; `graph` "SX" or "MX" says how a
        scheme that builds CasADi graphs builds them (cheap to evaluate, or to build)."""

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

    @classmethod
    @abstractmethod
    def layout_on(cls, mesh: Mesh) -> Layout:
        """Where this scheme's unknowns sit on `mesh` (a cached solution is read back
        with it)."""

    # The scheme's refinement moves (refinement.Refinement asks for nothing else of it).

    @abstractmethod
    def refined_mesh(self, mesh: Mesh, errors: np.ndarray, tolerance: float) -> Mesh | None:
        """The next mesh where the segments' `errors` pass `tolerance`; None when none
        does."""

    @abstractmethod
    def check_mesh(self, mesh: Mesh) -> Mesh:
        """The mesh the check of a solution on `mesh` solves again on (J must hold)."""

    def junctions(self, solution: Solution) -> Mesh:
        """The solution's mesh with free junctions on its controls' switches
        (corners.place_junctions); the mesh itself where there is nothing to move."""
        return place_junctions(self.augmented.problem, solution)

    def control_gaps(self, solution: Solution, other: Solution) -> np.ndarray:
        """Per segment of `solution`, where its control and `other`'s differ
        (accuracy.control_gaps)."""
        return accuracy.control_gaps(solution, other)

    def control_excess(self, solution: Solution) -> np.ndarray:
        """Per segment, how far the control passes its bounds (accuracy.control_excess)."""
        return accuracy.control_excess(self.augmented.problem, solution)

    def points(self, mesh: Mesh) -> int:
        """The control points of this scheme on `mesh` (transcription.max_nodes)."""
        return self.layout_on(mesh).control_count

    def unknowns(self, mesh: Mesh) -> int:
        """About how many NLP variables this scheme has on `mesh`."""
        layout = self.layout_on(mesh)
        return self.nz * layout.node_count + self.nz * layout.control_count

    def control_law(self, solution: Solution) -> ControlLaw:
        """The open-loop law a replay applies for this solution: its control signal."""
        return OpenLoop(solution.control)

    def replay_law(self, solution: Solution) -> ControlLaw:
        """The law that confirms a solved J: the control law held to the bounds, as an
        actuator applies it (`Clipped`)."""
        problem = self.augmented.problem
        return Clipped(self.control_law(solution).signal, problem.control_lower,
                       problem.control_upper)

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


def scheme_class(method: str) -> type[Transcription]:
    """The Transcription class of the registered scheme `method`."""
    return SCHEMES[method].load()


def transcribe(method: str, augmented: Desensitized, mesh: Mesh,
               solver: SolverOptions | None = None, mode: str = "penalty",
               graph: str = "SX") -> Transcription:
    """The `method` scheme's NLP of `augmented` on `mesh`."""
    return scheme_class(method)(augmented, mesh, solver, mode=mode, graph=graph)


class Nlps:
    """The NLPs of one desensitized problem under one scheme, one per mesh, each built
    when first asked for (a sweep revisits its refined meshes; at most KEPT are kept)."""

    KEPT = 16

    def __init__(self, scheme: type[Transcription], augmented: Desensitized, mesh: Mesh,
                 solver: SolverOptions):
        self.scheme, self.augmented, self.solver = scheme, augmented, solver
        self.problem = augmented.problem
        self.first = scheme(augmented, mesh, solver)
        self._built: dict[Mesh, Transcription] = {mesh: self.first}

    def on(self, mesh: Mesh, graph: str = "SX") -> Transcription:
        """The NLP on `mesh`; `graph` applies when it is first built (SX or MX)."""
        if mesh not in self._built:
            if len(self._built) >= self.KEPT:
                self._built.pop(next(iter(self._built)))
            self._built[mesh] = self.scheme(self.augmented, mesh, self.solver, graph=graph)
        return self._built[mesh]

    def starting_on(self, mesh: Mesh) -> Nlps:
        """The same NLPs (built ones shared) with the one on `mesh` first."""
        other = copy(self)
        other.first = self.on(mesh)
        return other

    def reference(self, mesh: Mesh) -> Mesh:
        """The NLP's mesh for a solution's mesh: itself, or for a free final (or initial)
        time the same layout on [t0 guess, tf guess] (the scheme scales time onto it)."""
        problem = self.problem
        if problem.free_start:
            return mesh.spanned(problem.t0, problem.tf)
        return mesh.rescaled(problem.tf) if problem.free_time else mesh

    def nlp_mesh(self, solution: Solution) -> Mesh:
        """The NLP mesh `solution` came from; for one read from the cache (which keeps
        only its own mesh), the reference of that mesh."""
        return solution.nlp_mesh if solution.nlp_mesh is not None else \
            self.reference(solution.mesh)

    def of(self, solution: Solution) -> Transcription:
        """The NLP `solution` came from."""
        return self.on(self.nlp_mesh(solution))

    @property
    def names(self) -> list[str]:
        return self.first.augmented_names
