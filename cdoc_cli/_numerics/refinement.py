"""Refinement of one solved alpha until it is accurate, and the judgement of its status.

The driver beside `refine.next_mesh` (where the next mesh goes) and the scheme's error
estimate (`Transcription.estimate`, how far off a solution is): it re-solves on finer
meshes until the estimate meets the tolerance and J holds on degree + 2, tightens IPOPT's
gap at active inequalities, keeps a polish only when it keeps the tolerance, and says
`solved` only when every check holds (`judge`). It works to one frozen
`RefinementSettings`, on a scheme's NLPs (`transcription.Nlps`) and their moves, and
judges against the nominal replays it is given (`Judges`): it knows neither a study nor
a scheme.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .._model.freetime import early_stop, tangential_stop
from . import deadline
from .accuracy import DegreeCheck
from .control_law import ControlLaw
from .mesh import Mesh
from .singular import affine_controls, arcs_note, singular_arcs
from .solution import Solution
from .transcription import Nlps

# mu(t0) is judged at this many times transcription.tolerance: IPOPT's own tolerance is a
# tenth of it, and the co-states' defects it leaves add up along the horizon into mu(t0)
# (lqr_a_stable on 300 segments at alpha = 1: 1.7e-6 at tolerance 1e-6, the mesh exact)
MU0_TOLERANCE = 10.0

PROGRESS_AFTER = 10.0  # seconds of one alpha's work after which each pass is reported
MAX_REFINED_SIZE = 300_000  # NLP variables and constraints a refined mesh may reach
CHECK_SOLVER_TOLERANCES = 10  # the degree + 2 check resolves J to 10x IPOPT's tol
EXCESS_FLOOR = 1e-9  # a control polynomial past its bound by more (relative) is marked
JUNCTION_PASSES = 6  # passes of one alpha that may move its junctions (corners.py)


@dataclass(frozen=True)
class RefinementSettings:
    """What refinement must reach and within what (the file's `transcription` block)."""

    tolerance: float = 1e-6  # transcription.tolerance
    refine: bool = True  # transcription.refine
    max_refinements: int = 25  # transcription.max_refinements
    max_seconds: float = 900.0  # transcription.max_seconds: the alpha's budget
    max_nodes: int = 20_000  # transcription.max_nodes


@dataclass(frozen=True)
class Judges:
    """The nominal replays a solution is judged by: J and dJ/dp of a control law
    replayed with parameters p from x(t0) (a study's CVODES replays)."""

    cost: Callable[[ControlLaw, np.ndarray, np.ndarray], float]
    gradient: Callable[[ControlLaw, np.ndarray, np.ndarray], np.ndarray]


class Refinement:
    """Refines and judges solutions on a scheme's NLPs (`nlps`), to `settings`, against
    `judges`; `listener` is told about each pass of a long alpha."""

    def __init__(self, settings: RefinementSettings, nlps: Nlps, judges: Judges,
                 listener: Callable[[str], None] | None = None):
        self.settings, self.nlps, self.judges = settings, nlps, judges
        self.scheme = nlps.first  # whose moves refine (any of its NLPs makes the same)
        self.problem, self.augmented = nlps.problem, nlps.augmented
        self.listener = listener
        self._replays_of: dict[int, tuple[Solution, float]] = {}  # id -> (it, its replay)
        self._affine = affine_controls(nlps.augmented)  # where singular arcs can be

    def _estimate(self, solution: Solution):
        """The scheme's error estimate of `solution` (Transcription.estimate)."""
        return self.scheme.estimate(solution)

    def _polished(self, solution: Solution) -> Solution:
        """The solution with its untouched inequalities removed (Transcription.polish)."""
        return self.nlps.of(solution).polish(solution)

    def refined(self, solution: Solution, started: float | None = None) -> Solution:
        """Refine the mesh (Transcription.estimate, .refined_mesh) until the estimate meets
        the tolerance and J stays put on degree + 2 (`degree_check`), a limit is
        reached (the alpha's budgets of time since `started`, a time.monotonic(), and of
        nodes), or a re-solve fails; then judge the result."""
        started = time.monotonic() if started is None else started
        solution = self._tightened(solution)
        accuracy = self._estimate(solution)
        stopped = "" if self.settings.refine else "refinement is off"
        check = None  # the degree + 2 check of `solution`, once made
        junction_passes = 0
        for _ in range(self.settings.max_refinements if self.settings.refine else 0):
            errors = accuracy.errors
            if deadline.expired():
                stopped = self._out_of_time(started)
                break
            if accuracy.estimate <= self.settings.tolerance:
                check = self.degree_check(solution)
                if deadline.expired():  # the check itself may have spent the budget
                    stopped = self._out_of_time(started)
                    break
                if check.holds:
                    excess = self._applied_excess(solution)
                    if excess is None:
                        break
                    errors = excess  # refine where the polynomial passes its bounds
                elif check.errors is not None:
                    errors = check.errors  # refine where the two controls differ most
            placed = self.scheme.junctions(solution) \
                if junction_passes < JUNCTION_PASSES else solution.mesh
            if placed is not solution.mesh:  # switches moved onto junctions: solve there
                junction_passes += 1
                mesh: Mesh | None = placed
            else:
                mesh = self.scheme.refined_mesh(solution.mesh, errors, self.settings.tolerance)
            if mesh is None:
                if check is not None:  # J moved, yet the two controls agree everywhere
                    stopped = "refinement stopped: the controls on degree + 2 agree " \
                        "everywhere, so no segment is marked"
                break
            if self._too_large(mesh):
                stopped = (f"refinement stopped: the next mesh ({mesh.describe()}) passes "
                           "the size limit")
                break
            if self.scheme.points(mesh) > self.settings.max_nodes:
                stopped = (f"refinement stopped: the next mesh ({mesh.describe()}) passes "
                           f"{self.settings.max_nodes:,} nodes (transcription.max_nodes)")
                break
            if deadline.expired() or time.monotonic() - started > self.settings.max_seconds:
                stopped = self._out_of_time(started)
                break
            # a refined mesh is usually solved once: cheap to build beats fast to evaluate
            finer = self.nlps.on(self.nlps.reference(mesh), graph="MX").solve(
                solution.alpha, warm=solution)
            if not finer.converged:
                stopped = f"refinement stopped: the solve on {mesh.describe()} ended " \
                    f"{finer.status}"
                if finer.status == "time_limit":
                    stopped = self._out_of_time(started)
                break
            finer = self._tightened(finer)
            finer = replace(finer, solve_s=finer.solve_s + solution.solve_s,  # the whole
                            iterations=finer.iterations + solution.iterations)  # refinement
            finer_accuracy = self._estimate(finer)
            if _adds_junctions(mesh, solution.mesh) and \
                    finer_accuracy.estimate > accuracy.estimate:
                # junctions that make the estimate worse are not where a switch is: go on
                # without them (h-refinement from the solution before); a pass that only
                # frees breakpoints where no switch is left always stands
                junction_passes = JUNCTION_PASSES
                solution = replace(solution, solve_s=finer.solve_s,
                                   iterations=finer.iterations)
                continue
            solution, accuracy = finer, finer_accuracy
            check = None
            self._report(solution, accuracy, started)
        else:  # shown only if the result is then not accurate
            if self.settings.refine:
                stopped = f"refinement stopped after {self.settings.max_refinements} refinements " \
                    "(transcription.max_refinements)"
        if check is None and accuracy.estimate <= self.settings.tolerance:
            check = self.degree_check(solution)
        if not deadline.expired():
            solution, accuracy = self._kept(solution, accuracy, self._polished(solution))
            solution, accuracy = self._kept(solution, accuracy, self._tightened(solution))
        elif not stopped:
            stopped = self._out_of_time(started)
        solution = replace(solution, error_estimate=accuracy.estimate)
        return self.judge(solution, accuracy, stopped, check)

    def _out_of_time(self, started: float) -> str:
        spent = time.monotonic() - started
        return (f"refinement stopped: the alpha used {spent:.0f} s of its "
                f"{self.settings.max_seconds:g} s (transcription.max_seconds)")

    def _replayed(self, solution: Solution) -> float:
        """J of the control replayed on the nominal model as an actuator applies it, held
        to its bounds (Transcription.replay_law); each solution replayed once (the loop,
        the polish and tightening checks and the judgement ask again)."""
        known = self._replays_of.get(id(solution))
        if known is not None and known[0] is solution:
            return known[1]
        applied = self.scheme.replay_law(solution)
        replayed = self.judges.cost(applied, self.problem.p0, solution.x0)
        self._replays_of[id(solution)] = (solution, replayed)
        return replayed

    def _mu0_error(self, solution: Solution) -> np.ndarray:
        """Solution.mu0_error: mu(t0) against dJ/dp of the control replayed on the nominal
        model, held to its bounds (forward sensitivities, no mesh, no barrier), as the
        error of J's first-order change for p_q moved by its size s_q = max(|p_q|, its
        standard deviation), relative to |J| or to that change, whichever is larger (free
        of units); empty for a method without co-states."""
        rows = self.augmented.mu_rows
        if not rows:
            return np.zeros(0)
        problem = self.problem
        gradient = self.judges.gradient(self.scheme.replay_law(solution), problem.p0,
                                        solution.x0)
        self._gradient = (solution, gradient)
        return mu0_error(solution.Z[rows, 0], gradient, problem, solution.J)

    def _replays(self, solution: Solution, replayed: float) -> bool:
        return abs(replayed - solution.J) <= self.settings.tolerance * max(1.0, abs(solution.J))

    def _applied_excess(self, solution: Solution) -> np.ndarray | None:
        """None when the control held to its bounds replays J to the tolerance, or when
        it does not but no control polynomial passes a bound (the judge says so); else
        errors that mark the segments where one does (accuracy.control_excess): between
        its points a polynomial can leave its bound by little enough for the estimate and
        still move J, as a bound exit just after a breakpoint does."""
        if self._replays(solution, self._replayed(solution)):
            return None
        excess = self.scheme.control_excess(solution)
        marked = excess > EXCESS_FLOOR
        if not marked.any():
            return None
        return np.where(marked, 10.0 * self.settings.tolerance, 0.0)

    def _report(self, solution: Solution, accuracy, started: float) -> None:
        """Tell the listener (a study's on_refinement) about a pass, once the alpha has
        taken PROGRESS_AFTER seconds: a long refinement is not silent."""
        listener = self.listener
        spent = time.monotonic() - started
        if listener is not None and spent >= PROGRESS_AFTER:
            listener(f"alpha={solution.alpha:g}: refined to {solution.mesh.describe()}, "
                     f"estimate {accuracy.estimate:.2g} (tolerance {self.settings.tolerance:g}) "
                     f"after {spent:.0f} s")

    def _kept(self, solution: Solution, accuracy, candidate: Solution):
        """(solution, its estimate): `candidate`, the same solution polished or tightened,
        unless it loses the tolerance the estimate met, or a replay of J that held (a
        control pressed harder onto its bound can overshoot it between the points)."""
        if candidate is solution:
            return solution, accuracy
        after = self._estimate(candidate)
        tolerance = self.settings.tolerance
        if after.estimate > tolerance >= accuracy.estimate:
            return solution, accuracy
        if after.estimate <= tolerance and \
                not self._replays(candidate, self._replayed(candidate)) and \
                self._replays(solution, self._replayed(solution)):
            return solution, accuracy
        return candidate, after

    def _tightened(self, solution: Solution) -> Solution:
        """The solution with the gap IPOPT leaves in J at its active inequalities (its
        barrier, and its relaxation of the bounds by 1e-8) brought to a tenth of the
        tolerance where it passed half of it (Transcription.tighten): with hundreds of
        active bounds the gaps add up past what J is meant to resolve (minimum fuel 1.9e-6
        at 1e-6, Bryson-Denham 3.6e-7 at 1e-8). Below half, the solution stays as it is:
        tightened, a control pressed onto its bound overshoots it more between nodes, and
        refinement then chases that (Goddard's boundary arc)."""
        transcription = self.nlps.of(solution)
        scale = self.settings.tolerance * max(1.0, abs(solution.J))
        if deadline.expired() or transcription.barrier_gap(solution) <= 0.5 * scale:
            return solution
        return transcription.tighten(solution, 0.1 * scale)

    def degree_check(self, solution: Solution) -> DegreeCheck:
        """Where the solution touches an inequality, the same alpha solved again with every
        degree raised by 2 (started from it): J and J_s must stay within the tolerance
        (relative to max(1, |J|); at least 10x IPOPT's tol and the two solutions' barrier
        gaps, what IPOPT resolves). (mu(t0) is not judged so: on tests/problems/
        blowup.yaml it moves by 2e-6 to 1.2e-5 on degree + 2 from 2,000 to 15,500
        points without settling, the barrier's bias near the bounds, and refinement
        judging it ran to the size limit.) A switch or a junction of the control inside a
        segment is smeared by the polynomials without a state error the estimate sees; it
        shows here, because the other degree smears it differently."""
        transcription = self.nlps.of(solution)
        if not transcription.touches_an_inequality(solution):
            return DegreeCheck(holds=True)
        if deadline.expired():
            return DegreeCheck(holds=False, reason="the check on degree + 2 was not made: "
                               "the alpha's budget (transcription.max_seconds) ran out",
                               errors=np.zeros(solution.mesh.segments))
        mesh = self.nlps.reference(self.scheme.check_mesh(solution.mesh))
        other = self.nlps.on(mesh, graph="MX").solve(solution.alpha, warm=solution)
        if other.converged:
            other = self._tightened(other)
        if not other.converged:
            ended = "was stopped at the alpha's budget (transcription.max_seconds)" \
                if other.status == "time_limit" else f"ended {other.status}"
            return DegreeCheck(holds=False, reason=f"the check on degree + 2 "
                               f"({other.mesh.describe()}) {ended}",
                               errors=np.zeros(solution.mesh.segments))
        moved = max(abs(other.J - solution.J) / max(1.0, abs(solution.J)),
                    abs(other.J_s - solution.J_s) / max(1.0, abs(solution.J_s)))
        # J holds no closer than IPOPT resolves it: its tolerance, and the duality gaps its
        # barrier leaves at the two interior points
        gaps = (transcription.barrier_gap(solution) +
                self.nlps.on(mesh).barrier_gap(other)) / max(1.0, abs(solution.J))
        resolved = CHECK_SOLVER_TOLERANCES * self.nlps.solver.tol
        if moved <= max(self.settings.tolerance, resolved, gaps):
            return DegreeCheck(holds=True)
        return DegreeCheck(holds=False, errors=self.scheme.control_gaps(solution, other),
                           reason=f"J moves by {moved:.2g} (relative) on degree + 2, more "
                           "than the tolerance: the control switches or bends inside a "
                           "segment")

    def _too_large(self, mesh: Mesh) -> bool:
        return self.scheme.unknowns(mesh) > MAX_REFINED_SIZE

    def judge(self, solution: Solution, accuracy, stopped: str = "",
               check: DegreeCheck | None = None) -> Solution:
        """The judged solution: `solved` only when the estimate meets the tolerance, J
        holds on degree + 2 and the replay of the control on the nominal model, held to its
        bounds as an actuator would (`Clipped`), reproduces J to it; otherwise
        `inaccurate`, with the estimate and where it is worst."""
        tolerance, problem = self.settings.tolerance, self.problem
        problems = []
        if accuracy.estimate > tolerance:
            problems.append(f"error estimate {accuracy.estimate:.2g} > tolerance "
                            f"{tolerance:g}, {accuracy.worst(solution, self.nlps.names)} on "
                            f"{solution.mesh.describe()}")
        elif check is not None and not check.holds:
            problems.append(f"{check.reason} on {solution.mesh.describe()}")
        gap = self.nlps.of(solution).barrier_gap(solution)
        if gap > tolerance * max(1.0, abs(solution.J)):
            problems.append(f"IPOPT leaves J up to {gap:.2g} off the optimum of the NLP at "
                            "its active inequalities (its barrier and bound relaxation), "
                            "more than the tolerance")
        replayed = self._replayed(solution)
        if not self._replays(solution, replayed):
            problems.append(f"the replayed control (held to its bounds) gives J = "
                            f"{replayed:.10g}, the solve {solution.J:.10g}")
        solution = replace(solution, mu0_error=self._mu0_error(solution))
        worst = int(np.argmax(solution.mu0_error)) if solution.mu0_error.size and \
            np.all(np.isfinite(solution.mu0_error)) else None
        if worst is not None and solution.mu0_error[worst] > MU0_TOLERANCE * tolerance:
            q = problem.parameters[worst]
            mu = solution.Z[self.augmented.mu_rows[worst], 0]
            problems.append(
                f"mu_{q}(t0) = {mu:.10g} from the solve, {self._gradient[1][worst]:.10g} from "
                f"the replayed control's sensitivity (mu0_error_{q} "
                f"{solution.mu0_error[worst]:.2g} > {MU0_TOLERANCE:g} x the tolerance "
                f"{tolerance:g})")
        problems += [why for why in (tangential_stop(problem, solution),
                                     early_stop(problem, solution)) if why]
        singular = arcs_note(singular_arcs(problem, solution, self._affine))
        if problems:
            return replace(solution, status="inaccurate", message="; ".join(
                problems + [why for why in (stopped, singular) if why]))
        return replace(solution, status="solved", message=singular)


def mu0_error(mu0: np.ndarray, gradient: np.ndarray, problem, J: float) -> np.ndarray:
    """How far mu(t0) is from a replayed dJ/dp, per parameter: the error of J's first-order
    change for p_q moved by its size s_q = max(|p_q|, its standard deviation), relative to
    |J| or to that change, whichever is larger (free of units)."""
    variance = problem.parameter_variance if problem.parameter_variance.size == \
        problem.l else np.zeros(problem.l)
    size = np.maximum(np.abs(problem.p0), np.sqrt(variance))
    change = np.abs(gradient) * size  # J's first-order change for p_q moved by its size
    difference = np.abs(mu0 - gradient) * size
    return difference / np.maximum(np.maximum(abs(J), change), 1e-300)


def _adds_junctions(mesh: Mesh, before: Mesh) -> bool:
    """Whether `mesh` has a free junction at a time where `before` has none."""
    old = {float(before.boundaries[j]) for j in before.free}
    return any(float(mesh.boundaries[j]) not in old for j in mesh.free)
