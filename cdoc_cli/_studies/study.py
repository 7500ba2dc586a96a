"""Alpha sweeps with continuation: a `Study` is one problem on one mesh, built once.

The sweep runs in order of increasing alpha, each solve warm-started from the last
solved one (a failed warm start is retried cold once). It is sequential on purpose: its
results must not depend on the number of workers. Each solved alpha is refined and judged
by `refinement`; its Monte-Carlo replays are `montecarlo`'s.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np

from .._model.desensitize import desensitize
from .._model.formulations import KEY_DEFAULTS, METHODS
from .._model.freetime import check_free_time
from .._model.margins import with_margins
from .._model.problem import Problem, build_problem
from .._model.smoothness import nonsmooth_notes
from .._model.spec import ProblemSpec
from .._numerics import deadline
from .._numerics.mesh import Mesh
from .._numerics.nlp_policy import SolverOptions, check_ipopt_options
from .._numerics.refinement import Judges, Refinement, RefinementSettings
from .._numerics.sequencing import first_solve
from .._numerics.solution import Solution
from .._numerics.transcription import Nlps, Transcription, scheme_class
from .._replay.gradient import CostGradient
from .._replay.simulate import CompiledReplay, Replayer
from ..errors import InputError

FD_STEP = 1e-5  # relative step of the central differences of the replayed cost

def central_gradient(p0: np.ndarray, cost: Callable[[np.ndarray], np.ndarray],
                     extrapolated: bool = False) -> np.ndarray:
    """dJ/dp at p0 by central differences (step FD_STEP max(1, |p_q|)); `cost` gives J for
    parameter columns, each p_q moved up and then down. `extrapolated`: the steps h,
    h/2 and h/4 combined by Richardson's extrapolation, first of an O(h) term and then of
    an O(h^2) one, for a J whose second derivative jumps at p0 (a replay that stages at
    its own event holds one phase's control on one side and the other's on the other, so
    D(h) = dJ/dp + O(h) where the controls differ at the join)."""
    steps = FD_STEP * np.maximum(1.0, np.abs(p0))
    fractions = (1.0, 0.5, 0.25) if extrapolated else (1.0,)
    columns = []
    for fraction in fractions:
        for q in range(p0.size):
            for sign in (1.0, -1.0):
                p = np.array(p0, dtype=float)
                p[q] += sign * fraction * steps[q]
                columns.append(p)
    J = cost(np.array(columns).T).reshape(len(fractions), p0.size, 2)  # [step, q, up/down]
    D = [(J[i, :, 0] - J[i, :, 1]) / (2 * fraction * steps)
         for i, fraction in enumerate(fractions)]
    if not extrapolated:
        return D[0]
    first, second = 2 * D[1] - D[0], 2 * D[2] - D[1]  # O(h) gone
    return (4 * second - first) / 3  # and O(h^2)


def method_settings(spec: ProblemSpec) -> dict:
    """The desensitize keys the chosen method takes (see desensitize.METHODS)."""
    return {key: getattr(spec.desensitize, key) for key in KEY_DEFAULTS}


def solver_options(spec: ProblemSpec) -> SolverOptions:
    """IPOPT's options; its tolerance at least ten times tighter than the accuracy asked of
    the mesh (transcription.tolerance), so the NLP never limits the digits."""
    return SolverOptions(tol=min(spec.solver.tol, 0.1 * spec.transcription.tolerance),
                         max_iter=spec.solver.max_iter, ipopt=dict(spec.solver.ipopt),
                         max_seconds=spec.transcription.max_seconds,
                         scaling=spec.transcription.scaling)


def file_mesh(spec: ProblemSpec) -> Mesh:
    """The mesh the file asks for: `segments` equal intervals of degree `degree`."""
    t = spec.transcription
    return Mesh.uniform(spec.time.initial, spec.time.final_guess, t.segments, t.degree)


class Study:
    """One problem on one mesh: the problem, its desensitized form and NLP, built once.

    Refuses (InputError) IPOPT options that IPOPT rejects and expressions that are not
    finite at the initial guess, before anything is solved or written."""

    def __init__(self, spec: ProblemSpec, source: str | None = None, mesh: Mesh | None = None,
                 free_start: tuple[float, float] | None = None, joined: bool = False):
        """`free_start`: (lower, upper) of a free initial time (a phase after a free join;
        spec.time.initial is its guess). `joined`: a phase before the last, whose end
        conditions are its join's (phased.py), so a free final time's checks do not
        apply to it."""
        if spec.solver.ipopt:
            refused = check_ipopt_options(spec.solver.ipopt)
            if refused:
                raise InputError(source or spec.name, "solver.ipopt", refused)
        self.spec = spec
        self.source = source
        self.problem: Problem = build_problem(spec)
        if free_start is not None:
            self.problem = replace(self.problem, free_start=True, t0_lower=free_start[0],
                                   t0_upper=free_start[1])
        self.method = METHODS[spec.desensitize.method]
        self.augmented = with_margins(desensitize(self.problem, self.method.name,
                                                  method_settings(spec)))
        self.notes = (check_free_time(self.augmented, spec.alphas, source or spec.name)
                      if not (joined and self.problem.stop is not None) else []) + \
            nonsmooth_notes(spec) + blind_cost_notes(self.problem, self.method.name)
        self.solver = solver_options(spec)
        given = spec.transcription
        self.settings = RefinementSettings(
            tolerance=given.tolerance, refine=given.refine,
            max_refinements=given.max_refinements, max_seconds=given.max_seconds,
            max_nodes=given.max_nodes)
        # told about each refinement pass of a long alpha (Refinement._report)
        self.on_refinement: Callable[[str], None] | None = None
        self.scheme = spec.transcription.method
        self.nlps = Nlps(scheme_class(self.scheme), self.augmented, mesh or file_mesh(spec),
                         self.solver)
        self.transcription = self.nlps.first
        problem = self.transcription.check_guess()
        if problem is not None:
            raise InputError(source or spec.name, *problem)

    @property
    def mesh(self) -> Mesh:
        return self.transcription.mesh

    def on_mesh(self, mesh: Mesh) -> Study:
        """The same problem transcribed on another mesh (nothing else is rebuilt)."""
        other = object.__new__(Study)
        other.__dict__.update(self.__dict__)
        other.nlps = self.nlps.starting_on(mesh)
        other.transcription = other.nlps.first
        return other

    def reference(self, mesh: Mesh) -> Mesh:
        """The NLP's mesh for a solution's mesh (Nlps.reference)."""
        return self.nlps.reference(mesh)

    def transcription_on(self, mesh: Mesh, graph: str = "SX") -> Transcription:
        """The NLP on `mesh`, built once per mesh (Nlps.on)."""
        return self.nlps.on(mesh, graph)

    def refinement(self) -> Refinement:
        """The refinement of this study's solutions: its settings, its scheme's NLPs and
        its nominal replays."""
        return Refinement(self.settings, self.nlps, Judges(
            cost=lambda law, p, x0: self.nominal_replay.cost(law, p, x0),
            gradient=lambda law, p, x0: self.cost_gradient.gradient(law, p, x0)),
            self.on_refinement)

    def sensitivity_of_cost(self, solution: Solution) -> np.ndarray:
        """dJ/dp at p0, as the method obtains it: mu(t0) for C-DOC; for the methods without
        co-states the central difference of the adaptive replay (step 1e-5 max(1, |p|))."""
        problem = self.problem
        if self.method.has_costates:
            return solution.Z[self.augmented.mu_rows, 0].copy()
        if not solution.converged:
            return np.full(problem.p0.size, np.nan)
        replayer = Replayer(problem)
        return central_gradient(problem.p0, lambda P: replayer.run_each(
            solution.control, P, solution.x0)[0].J)

    def sweep(self, alphas: Iterable[float], cache=None,
              on_solution: Callable[[list[Solution]], None] | None = None) -> list[Solution]:
        """Solve every alpha in increasing order with continuation; reuse cached ones.
        Each solution's dJ/dp (`mu0`) is computed here, once.

        `cache` has load_solution(alpha, layout_on) and save_solution(solution);
        `on_solution` is called with the solutions so far after each alpha.
        """
        def solved(alpha: float, previous: Solution | None) -> Solution:
            solution = cache.load_solution(alpha, self.transcription.layout_on) \
                if cache is not None else None
            if solution is not None and not self._fits(solution):
                getattr(cache, "note", print)(
                    f"cached solution of alpha={alpha:g} does not fit this problem (its "
                    "arrays have other shapes); solving it again")
                solution = None
            if solution is None:
                solution = self.solve(alpha, warm=previous)
                if cache is not None:
                    cache.save_solution(solution)
            return solution

        return continued(alphas, solved, on_solution)

    def _fits(self, solution: Solution) -> bool:
        """Whether a cached solution has the shapes of this problem's solutions."""
        points = solution.layout.control_count
        return (solution.n == self.problem.n and solution.U.shape == (self.problem.m, points)
                and solution.Z.ndim == 2
                and solution.Z.shape[1] == solution.layout.node_count
                and solution.Z.shape[0] == self.transcription.nz
                and np.asarray(solution.mu0).shape == (self.problem.l,))

    def solve(self, alpha: float, warm: Solution | None = None) -> Solution:
        """One alpha: solved on `warm`'s mesh, warm-started from it (a failed warm start is
        retried cold once), or on the study's (sequencing.first_solve), refined until its
        error estimate meets the tolerance, then checked. Carries its dJ/dp and its error
        estimate."""
        started = time.monotonic()  # the alpha's budget, transcription.max_seconds
        with deadline.within(self.settings.max_seconds):  # asked by IPOPT at every iteration
            if warm is None:
                solution = first_solve(self.nlps, alpha)  # through coarser meshes if large
            else:
                transcription = self.transcription_on(self.nlp_mesh(warm))
                solution = transcription.solve(alpha, warm=warm)
                if not solution.converged and not deadline.expired():
                    solution = transcription.solve(alpha)  # retry cold once
            if solution.converged:
                solution = self.refinement().refined(solution, started)
        return replace(solution, mu0=self.sensitivity_of_cost(solution))

    def nlp_mesh(self, solution: Solution) -> Mesh:
        """The NLP mesh `solution` came from (Nlps.nlp_mesh)."""
        return self.nlps.nlp_mesh(solution)

    @property
    def nominal_replay(self) -> CompiledReplay:
        """The CVODES replay that confirms a solved J (built once per study)."""
        if getattr(self, "_compiled_replay", None) is None:
            self._compiled_replay = CompiledReplay(
                self.problem, rtol=min(1e-11, self.settings.tolerance / 1000), atol=1e-14)
        return self._compiled_replay

    @property
    def cost_gradient(self) -> CostGradient:
        """dJ/dp of a replayed control by forward sensitivities, which judges mu(t0)
        (built once per study)."""
        if getattr(self, "_cost_gradient", None) is None:
            self._cost_gradient = CostGradient(
                self.problem, rtol=min(1e-11, self.settings.tolerance / 1000), atol=1e-14)
        return self._cost_gradient

    @property
    def names(self) -> list[str]:
        return self.transcription.augmented_names


def continued(alphas: Iterable[float], solve: Callable, on_solution: Callable | None = None
              ) -> list:
    """Every alpha once, in increasing order, each by `solve(alpha, previous)` with the
    last converged solution (continuation); `on_solution` gets the solutions so far after
    each alpha."""
    solutions, previous = [], None
    for alpha in sorted(set(float(a) for a in alphas)):
        solution = solve(alpha, previous)
        if solution.converged:
            previous = solution
        solutions.append(solution)
        if on_solution:
            on_solution(solutions)
    return solutions


def blind_cost_notes(problem: Problem, method: str) -> list[str]:
    """The note for a cost no parameter can reach (Problem.cost_sees_parameters), where
    the penalty is the cost's own sensitivity."""
    if method != "costate" or problem.cost_sees_parameters:
        return []
    return ["J reads neither the states nor the parameters (cost.running and "
            "cost.terminal use only controls and t), so for any control it does not depend "
            "on p: mu = 0, every alpha gives the same solution and the Monte-Carlo spread "
            "of J is 0 (a miss of fixed final states is not part of J: "
            "desensitize.method sensitivity-matrix or sensitivity-function penalises the "
            "final states' sensitivity instead)"]
