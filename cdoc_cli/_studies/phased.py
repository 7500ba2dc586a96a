"""Multi-phase studies: each alpha solved on the joined NLP (phased_nlp), refined phase by
phase, judged against replays that run phase after phase through the links, and its
Monte-Carlo draws replayed the same way (docs/phases.md).

Each phase is a `Study` of its own (its problem, desensitized form, scheme and replays);
the joined NLP is built once per tuple of phase meshes. Refinement moves each phase's
mesh by its own estimate (the scheme's moves), within the alpha's budgets over all
phases; the judgement is the single-phase one: the estimate of every phase within the
tolerance, J reproduced by the replay of the controls held to their bounds, and mu(t0)
matching dJ/dp of that replay (central differences through every phase and jump).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

import casadi as cs
import numpy as np

from .._model.expr import ExpressionError, to_casadi
from .._model.freetime import early_stop, tangential_stop
from .._model.joins import check_event_join
from .._model.phases import PhasedSpec
from .._model.problem import Problem
from .._numerics import deadline
from .._numerics.control_law import Clipped
from .._numerics.phased_nlp import PhasedNlp, PhasedSolution
from .._numerics.refinement import JUNCTION_PASSES, MU0_TOLERANCE
from .._numerics.refinement import mu0_error as mu0_errors
from .._replay.simulate import Replayer
from ..errors import InputError
from .montecarlo import DRAW_DIVERGED, DRAW_NAN, DRAW_NO_STOP, DRAW_OK
from .study import Study, blind_cost_notes, central_gradient, continued


def jump_function(problem: Problem, link, constants: dict, source: str,
                  index: int) -> cs.Function:
    """x+ = g(x-, p) of a link: the states it names by their expressions, the others
    carried over."""
    symbols: dict = {name: problem.x[i] for i, name in enumerate(problem.states)}
    symbols.update({name: problem.p[i] for i, name in enumerate(problem.parameters)})
    symbols.update(constants)
    after = []
    for i, name in enumerate(problem.states):
        if name not in link.jump:
            after.append(problem.x[i])
            continue
        try:
            after.append(cs.SX(to_casadi(link.jump[name], symbols)))
        except ExpressionError as error:
            raise InputError(source, f"links[{index}].jump.{name}",
                             f"{error} (a jump may use the states and parameters)") from None
    return cs.Function("jump", [problem.x, problem.p], [cs.vertcat(*after)])


@dataclass
class PhasedReplay:
    """Draws replayed through every phase: J, x(tf) (n, S) and each draw's status (`ok`,
    `diverged`, `nan_cost`, `no_stop`: its phase's stop not reached by the replay limit),
    the index of the phase a failed draw stopped in (-1 where it replayed), the time each
    draw passed each join (its own event where a phase ends at its stop) and where it
    ended; NaN for a failed draw."""

    J: np.ndarray
    x_final: np.ndarray
    status: np.ndarray
    failed_phase: np.ndarray
    joins: list[np.ndarray]
    t_final: np.ndarray


def largest(errors: list[np.ndarray]) -> float:
    """The largest error estimate over every phase's segments."""
    return max(float(np.max(e)) for e in errors)


class PhasedStudy:
    """A multi-phase problem, built once: a Study per phase and the joined NLPs."""

    def __init__(self, spec: PhasedSpec):
        self.spec = spec
        self.source = spec.source
        last = len(spec.phases) - 1
        self.studies = [Study(phase, spec.source, free_start=start, joined=k < last)
                        for k, (phase, start) in enumerate(zip(spec.phases, spec.starts))]
        self.problems = [study.problem for study in self.studies]
        self.jumps = [jump_function(self.problems[j], link, dict(spec.phases[j].constants),
                                    spec.source, j)
                      for j, link in enumerate(spec.links)]
        self._join_notes = [note for j, jump in enumerate(self.jumps)
                            if self.problems[j].stop is not None
                            for note in check_event_join(self.problems[j], self.problems[j + 1],
                                                         jump, spec.alphas, spec.source, j)]
        self._jumps_mapped: dict[tuple[int, int], cs.Function] = {}
        self.settings = self.studies[0].settings
        self.solver = self.studies[0].solver
        self._nlps: dict[tuple, PhasedNlp] = {}
        self._replayers = [Replayer(problem) for problem in self.problems]
        self.on_refinement: Callable[[str], None] | None = None

    @property
    def parameters(self) -> list[str]:
        return self.problems[0].parameters

    @property
    def notes(self) -> list[str]:
        """Every phase's notes, once; the note that J cannot see p only when no phase's
        cost does (the phases before the last carry no terminal cost of their own)."""
        blind = {note for problem in self.problems
                 for note in blind_cost_notes(problem, "costate")}
        sees = any(problem.cost_sees_parameters for problem in self.problems)
        return sorted({note for study in self.studies for note in study.notes
                       if not (sees and note in blind)} | set(self._join_notes))

    @property
    def p0(self) -> np.ndarray:
        return self.problems[0].p0

    def nlp_on(self, meshes: tuple) -> PhasedNlp:
        """The joined NLP on one mesh per phase (built once per tuple of meshes)."""
        if meshes not in self._nlps:
            if len(self._nlps) >= 8:
                self._nlps.pop(next(iter(self._nlps)))
            self._nlps[meshes] = PhasedNlp(
                [study.transcription_on(study.reference(mesh))
                 for study, mesh in zip(self.studies, meshes)], self.jumps, self.solver,
                self.spec.durations)
        return self._nlps[meshes]

    @property
    def first_meshes(self) -> tuple:
        return tuple(study.mesh for study in self.studies)

    # -- solving ------------------------------------------------------------------------

    def sweep(self, alphas: Iterable[float],
              on_solution: Callable[[list[PhasedSolution]], None] | None = None
              ) -> list[PhasedSolution]:
        """Every alpha in increasing order, each warm-started from the last converged."""
        return continued(alphas, self.solve, on_solution)

    def solve(self, alpha: float, warm: PhasedSolution | None = None) -> PhasedSolution:
        """One alpha: solved (from `warm`'s meshes and point, or the file's), refined phase
        by phase until every estimate meets the tolerance, then judged."""
        started = time.monotonic()
        settings = self.settings
        with deadline.within(settings.max_seconds):
            meshes = tuple(s.mesh for s in warm.phases) if warm is not None else \
                self.first_meshes
            nlp = self.nlp_on(tuple(study.reference(mesh)
                                    for study, mesh in zip(self.studies, meshes)))
            solution = nlp.solve(alpha, warm=warm, start=None if warm is None else
                                 nlp.start_from(warm))
            if not solution.converged and warm is not None and not deadline.expired():
                solution = nlp.solve(alpha)  # retry cold once
            if not solution.converged:
                return replace(solution, mu0=np.full(len(self.parameters), np.nan))
            stopped = ""
            errors = self._estimates(solution)
            check: str | None = None  # why J does not hold on the check meshes, once made
            marks = errors  # where the next meshes refine
            junction_passes = 0
            for _ in range(settings.max_refinements if settings.refine else 0):
                if largest(errors) <= settings.tolerance:
                    solution, errors = self._tightened(solution, errors)
                    check, gaps = self.degree_check(solution)
                    if check is None:
                        break
                    marks = gaps  # refine where the two solutions' controls differ
                else:
                    marks, check = errors, None
                if deadline.expired() or time.monotonic() - started > settings.max_seconds:
                    stopped = (f"refinement stopped: the alpha used its "
                               f"{settings.max_seconds:g} s (transcription.max_seconds)")
                    break
                current = tuple(s.mesh for s in solution.phases)
                placed = tuple(study.transcription.junctions(s) for study, s
                               in zip(self.studies, solution.phases)) \
                    if junction_passes < JUNCTION_PASSES else current
                moved = any(p is not c for p, c in zip(placed, current))
                if moved:  # switches moved onto free junctions of their phase: solve there
                    junction_passes += 1
                    meshes = placed
                else:
                    meshes = tuple(
                        (study.transcription.refined_mesh(s.mesh, e, settings.tolerance)
                         or s.mesh) for study, s, e in zip(self.studies, solution.phases, marks))
                if meshes == current:
                    stopped = "refinement stopped: no segment is marked"
                    break
                points = sum(study.transcription.points(mesh)
                             for study, mesh in zip(self.studies, meshes))
                if points > settings.max_nodes:
                    stopped = (f"refinement stopped: the next meshes pass "
                               f"{settings.max_nodes:,} nodes (transcription.max_nodes)")
                    break
                finer_nlp = self.nlp_on(tuple(study.reference(mesh) for study, mesh
                                              in zip(self.studies, meshes)))
                finer = finer_nlp.solve(alpha, start=finer_nlp.start_from(solution))
                if not finer.converged:
                    stopped = f"refinement stopped: a re-solve ended {finer.status}"
                    break
                finer = replace(finer, iterations=finer.iterations + solution.iterations,
                                solve_s=finer.solve_s + solution.solve_s)
                finer_errors = self._estimates(finer)
                if moved and largest(finer_errors) > \
                        largest(errors):
                    # junctions that make the estimate worse are not on a switch: go on
                    # without them, refining the solution before (as in one phase)
                    junction_passes = JUNCTION_PASSES
                    solution = replace(solution, iterations=finer.iterations,
                                       solve_s=finer.solve_s)
                    continue
                solution, errors = finer, finer_errors
                check = None
                self._report(solution, errors, started)
            else:
                if settings.refine:
                    stopped = (f"refinement stopped after {settings.max_refinements} "
                               "refinements (transcription.max_refinements)")
            if check is None and largest(errors) <= settings.tolerance:
                solution, errors = self._tightened(solution, errors)
                check, _ = self.degree_check(solution)
            return self.judge(solution, errors, stopped, check)

    def _tightened(self, solution: PhasedSolution, errors: list[np.ndarray]
                   ) -> tuple[PhasedSolution, list[np.ndarray]]:
        """(solution, its estimates) with the gap IPOPT leaves in J at the active
        inequalities of every phase brought to a tenth of the tolerance where it passed
        half of it, as Refinement._tightened does in one phase (Bryson-Denham's arc across
        a join: 3.4e-7 to 2e-12); the solution as it was where the tightened one does not
        converge or its estimate no longer meets the tolerance."""
        scale = self.settings.tolerance * max(1.0, abs(solution.J))
        meshes = solution.warm.get("meshes") if solution.warm else None
        if meshes is None or deadline.expired() or \
                not self.touches_an_inequality(solution):
            return solution, errors
        nlp = self.nlp_on(meshes)
        if nlp.barrier_gap(solution) <= 0.5 * scale:
            return solution, errors
        tightened = nlp.tighten(solution, 0.1 * scale)
        if tightened is solution:
            return solution, errors
        after = self._estimates(tightened)
        if largest(after) > max(self.settings.tolerance, largest(errors)):
            return solution, errors
        return tightened, after

    def degree_check(self, solution: PhasedSolution) -> tuple[str | None, list]:
        """(None, []) where no phase touches an inequality or J holds when every phase is
        solved again on its scheme's check mesh (degree + 2 for Radau, started from the
        solution); else (why, per phase where the two controls differ). A switch or a
        bound arc smeared inside a segment shows here and not in the estimate."""
        if not self.touches_an_inequality(solution):
            return None, []
        meshes = tuple(study.reference(study.transcription.check_mesh(s.mesh))
                       for study, s in zip(self.studies, solution.phases))
        nlp = self.nlp_on(meshes)
        other = nlp.solve(solution.alpha, start=nlp.start_from(solution))
        if other.converged:
            other, _ = self._tightened(other, self._estimates(other))
        gaps = [study.transcription.control_gaps(s, o) for study, s, o in
                zip(self.studies, solution.phases, other.phases)] if other.converged else \
            [np.zeros(s.mesh.segments) for s in solution.phases]
        if not other.converged:
            return f"the check on degree + 2 ended {other.status}", gaps
        moved = abs(other.J - solution.J) / max(1.0, abs(solution.J))
        if moved <= max(self.settings.tolerance, 10 * self.solver.tol):
            return None, []
        return (f"J moves by {moved:.2g} (relative) on degree + 2, more than the tolerance: "
                "a control switches or bends inside a segment"), gaps

    def touches_an_inequality(self, solution: PhasedSolution) -> bool:
        """Whether any phase sits on a bound or a path constraint anywhere."""
        return any(study.nlps.of(s).touches_an_inequality(s)
                   for study, s in zip(self.studies, solution.phases))

    def _estimates(self, solution: PhasedSolution) -> list[np.ndarray]:
        """Each phase's error estimate per segment (its scheme's)."""
        return [study.transcription.estimate(s).errors
                for study, s in zip(self.studies, solution.phases)]

    def _report(self, solution: PhasedSolution, errors, started: float) -> None:
        spent = time.monotonic() - started
        if self.on_refinement is not None and spent >= 10.0:
            meshes = ", ".join(s.mesh.describe() for s in solution.phases)
            self.on_refinement(f"alpha={solution.alpha:g}: refined to {meshes}, estimate "
                               f"{largest(errors):.2g} after "
                               f"{spent:.0f} s")

    def judge(self, solution: PhasedSolution, errors, stopped: str = "",
              check: str | None = None) -> PhasedSolution:
        """`solved` when every phase's estimate meets the tolerance, the replay through
        every phase reproduces J and mu(t0) matches its dJ/dp; `inaccurate` otherwise."""
        tolerance = self.settings.tolerance
        estimate = largest(errors)
        problems = []
        if estimate > tolerance:
            worst = int(np.argmax([float(np.max(e)) for e in errors]))
            problems.append(f"error estimate {estimate:.2g} > tolerance {tolerance:g} in "
                            f"phase {self.spec.phase_names[worst]}")
        elif check is not None:
            problems.append(check)
        touches = self.touches_an_inequality(solution)
        solved_on = solution.warm.get("meshes") if solution.warm else None
        gap = self.nlp_on(solved_on).barrier_gap(solution) if solved_on else 0.0
        if touches and gap > tolerance * max(1.0, abs(solution.J)):
            # left where the tightening (_tightened) did not converge: said, not hidden
            problems.append(f"IPOPT's barrier leaves J up to {gap:.2g} from the NLP's "
                            f"optimum at its active bounds, more than the tolerance")
        for problem, phase in zip(self.problems, solution.phases):  # where a phase stops
            problems += [why for why in (tangential_stop(problem, phase),
                                         early_stop(problem, phase)) if why]
        replayed = float(self.replay(solution, self.p0[:, None], clipped=True)[0][0])
        if not abs(replayed - solution.J) <= tolerance * max(1.0, abs(solution.J)):
            problems.append(f"the replayed controls (held to their bounds) give J = "
                            f"{replayed:.10g}, the solve {solution.J:.10g}")
        mu0 = self.mu0(solution)
        gradient = self.replayed_gradient(solution)
        mu0_error = mu0_errors(mu0, gradient, self.problems[0], solution.J)
        if mu0_error.size and not np.all(mu0_error <= MU0_TOLERANCE * tolerance):
            q = int(np.argmax(np.where(np.isfinite(mu0_error), mu0_error, np.inf)))
            problems.append(f"mu_{self.parameters[q]}(t0) = {mu0[q]:.10g} from the solve, "
                            f"{gradient[q]:.10g} from central differences of the replay "
                            f"(mu0_error {mu0_error[q]:.2g})")
        status = "inaccurate" if problems else "solved"
        message = "; ".join(problems + ([stopped] if stopped and problems else []))
        return replace(solution, status=status, message=message, mu0=mu0,
                       mu0_error=mu0_error, error_estimate=estimate)

    def mu0(self, solution: PhasedSolution) -> np.ndarray:
        """dJ/dp at p0 from the first phase's co-states: mu(t0)."""
        rows = self.studies[0].augmented.mu_rows
        return solution.phases[0].Z[rows, 0].copy()

    # -- replays through the phases -----------------------------------------------------

    def _jump(self, j: int, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Join j's jump on the columns of x and P, its map built once per width."""
        key = (j, P.shape[1])
        if key not in self._jumps_mapped:
            self._jumps_mapped[key] = self.jumps[j].map(P.shape[1])
        return np.asarray(self._jumps_mapped[key](x, P))

    def replay(self, solution: PhasedSolution, P: np.ndarray, clipped: bool = False
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(J, x(tf), failed) of the solved controls replayed phase after phase on the
        parameter columns P (l, S): each phase from the jump of the state the phase
        before ended in, with the draw's parameters."""
        flights = self.replay_draws(solution, P, clipped)
        return flights.J, flights.x_final, flights.status != DRAW_OK

    def replay_draws(self, solution: PhasedSolution, P: np.ndarray, clipped: bool = False
                     ) -> PhasedReplay:
        """Every draw replayed from x(t0) through every phase (PhasedReplay)."""
        P = np.atleast_2d(np.asarray(P, dtype=float))
        x = np.repeat(solution.phases[0].x0[:, None], P.shape[1], axis=1)
        return self._flown(solution, P, x, 0, None, clipped)

    def cost_to_go(self, solution: PhasedSolution, t: float, x: np.ndarray,
                   P: np.ndarray) -> np.ndarray:
        """J from time t on (x (n, S) at t, the parameter columns P), the controls held
        fixed, through the phases after t and their jumps (and their events)."""
        P = np.atleast_2d(np.asarray(P, dtype=float))
        k = next(i for i, phase in enumerate(solution.phases)
                 if t < phase.tf or i == len(solution.phases) - 1)
        return self._flown(solution, P, np.asarray(x, dtype=float), k,
                           np.full(P.shape[1], float(t)), False).J

    def _flown(self, solution: PhasedSolution, P: np.ndarray, x: np.ndarray, first: int,
               t_first: np.ndarray | None, clipped: bool) -> PhasedReplay:
        """The draws from x at t_first (default: phase `first`'s solved start) through
        phase `first` and every one after it: each phase entered where the one before
        ended, at its solved end or, where it ends at its stop, at each draw's own
        event."""
        samples = P.shape[1]
        J = np.zeros(samples)
        status = np.full(samples, DRAW_OK, dtype=object)
        phase_of = np.full(samples, -1)
        joins: list[np.ndarray] = []
        starts = t_first
        t_final = np.full(samples, np.nan)
        for k in range(first, len(solution.phases)):
            phase, problem = solution.phases[k], self.problems[k]
            law = Clipped(phase.control, problem.control_lower, problem.control_upper) \
                if clipped else phase.control
            # a censored draw goes on from the phase's solved start, its numbers unused:
            # a NaN column would send every draw of the phase to one-by-one replays
            x = np.where((status == DRAW_OK)[None, :], x, phase.x0[:, None])
            replay, broke = self._replayers[k].run_each(law, P, x, starts)
            J += replay.J
            fresh = phase_of < 0
            status[fresh & broke] = DRAW_DIVERGED
            status[fresh & ~broke & replay.no_stop] = DRAW_NO_STOP
            status[fresh & ~broke & ~replay.no_stop & ~np.isfinite(replay.J)] = DRAW_NAN
            phase_of[fresh & (status != DRAW_OK)] = k
            x = replay.x_final
            assert replay.t_final is not None
            t_final = replay.t_final if problem.stop is not None else np.full(samples,
                                                                             phase.tf)
            if k < len(self.jumps):
                x = self._jump(k, np.where(np.isfinite(x), x, 0.0), P)
                joins.append(t_final.copy())
                starts = t_final.copy() if problem.stop is not None else None
                if starts is not None:  # a censored draw enters the next phase nowhere
                    starts[status != DRAW_OK] = phase.tf
        x[:, status != DRAW_OK] = np.nan
        J[status != DRAW_OK] = np.nan
        t_final = np.where(status == DRAW_OK, t_final, np.nan)
        for times in joins:
            times[status != DRAW_OK] = np.nan
        return PhasedReplay(J=J, x_final=x, status=status, failed_phase=phase_of,
                            joins=joins, t_final=t_final)

    def replayed_gradient(self, solution: PhasedSolution) -> np.ndarray:
        """dJ/dp of the controls held fixed (to their bounds), by central differences of
        the replay through every phase (study.central_gradient)."""
        events = any(problem.stop is not None for problem in self.problems[:-1])
        return central_gradient(self.p0, lambda P: self.replay(solution, P, clipped=True)[0],
                                extrapolated=events)

    def montecarlo(self, solutions: list[PhasedSolution], draws: np.ndarray) -> dict:
        """alpha -> (J per draw, failed per draw) of each converged solution."""
        return {s.alpha: self.replay(s, draws)[::2] for s in solutions if s.converged}
