"""Alpha sweeps with continuation, and Monte-Carlo replays of the solved controls.

The sweep runs in order of increasing alpha, each solve warm-started from the last
solved one (a failed warm start is retried cold once). It is sequential on purpose: its
results must not depend on the number of workers. Monte-Carlo draws are made up front
from the seed, the same for every alpha, and each alpha is one task whose numbers depend
only on its control and the draws, so any number of workers (local or on a dask
cluster) gives the same files.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .accuracy import DegreeCheck, control_gaps, estimate
from .collocation import Mesh
from .control_law import ControlLaw, OpenLoop
from .desensitize import KEY_DEFAULTS, METHODS, desensitize
from .errors import InputError
from .fastreplay import choose_fast_replayer, probe_columns
from .freetime import check_free_time, early_stop, tangential_stop
from .problem import Problem, build_problem
from .refine import next_mesh
from .simulate import CompiledReplay, Replayer
from .smoothness import nonsmooth_notes
from .spec import ProblemSpec
from .transcribe import Solution, SolverOptions, Transcription, check_ipopt_options

CHUNK = 2000  # draws replayed at once inside a task (bounds the memory of one call)
SCHEDULER_TIMEOUT = 10.0  # seconds to reach a dask scheduler
MAX_REFINED_SIZE = 300_000  # NLP variables and constraints a refined mesh may reach
FD_STEP = 1e-5  # relative step of the central differences of the replayed cost
CHECK_SOLVER_TOLERANCES = 10  # the degree + 2 check resolves J to 10x IPOPT's tol

Progress = Callable[[int], None]


def method_settings(spec: ProblemSpec) -> dict:
    """The desensitize keys the chosen method takes (see desensitize.METHODS)."""
    return {key: getattr(spec.desensitize, key) for key in KEY_DEFAULTS}


def solver_options(spec: ProblemSpec) -> SolverOptions:
    """IPOPT's options; its tolerance at least ten times tighter than the accuracy asked of
    the mesh (transcription.tolerance), so the NLP never limits the digits."""
    return SolverOptions(tol=min(spec.solver.tol, 0.1 * spec.transcription.tolerance),
                         max_iter=spec.solver.max_iter, ipopt=dict(spec.solver.ipopt))


def file_mesh(spec: ProblemSpec) -> Mesh:
    """The mesh the file asks for: `segments` equal intervals of degree `degree`."""
    t = spec.transcription
    return Mesh.uniform(spec.time.initial, spec.time.final_guess, t.segments, t.degree)


class Study:
    """One problem on one mesh: the problem, its desensitized form and NLP, built once.

    Refuses (InputError) IPOPT options that IPOPT rejects and expressions that are not
    finite at the initial guess, before anything is solved or written."""

    def __init__(self, spec: ProblemSpec, source: str | None = None, mesh: Mesh | None = None):
        if spec.solver.ipopt:
            refused = check_ipopt_options(spec.solver.ipopt)
            if refused:
                raise InputError(source or spec.name, "solver.ipopt", refused)
        self.spec = spec
        self.source = source
        self.problem: Problem = build_problem(spec)
        self.method = METHODS[spec.desensitize.method]
        self.augmented = desensitize(self.problem, self.method.name, method_settings(spec))
        self.notes = check_free_time(self.augmented, spec.alphas, source or spec.name) + \
            nonsmooth_notes(spec) + blind_cost_notes(self.problem, self.method.name)
        self.solver = solver_options(spec)
        self.tolerance = spec.transcription.tolerance
        self.refine = spec.transcription.refine
        self.max_refinements = spec.transcription.max_refinements
        self.transcription = Transcription(self.augmented, mesh or file_mesh(spec),
                                           self.solver)
        self._transcriptions = {self.transcription.mesh: self.transcription}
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
        other.transcription = self.transcription_on(mesh)
        return other

    def reference(self, mesh: Mesh) -> Mesh:
        """The NLP's mesh for a solution's mesh: itself, or for a free final time the
        same layout on [t0, tf guess] (Transcription scales time onto it)."""
        return mesh.rescaled(self.problem.tf) if self.problem.free_time else mesh

    def transcription_on(self, mesh: Mesh, graph: str = "SX") -> Transcription:
        """The NLP on `mesh`, built once per mesh (a sweep revisits its refined meshes);
        `graph` applies when it is first built (Transcription)."""
        if mesh not in self._transcriptions:
            if len(self._transcriptions) >= 16:
                self._transcriptions.pop(next(iter(self._transcriptions)))
            self._transcriptions[mesh] = Transcription(self.augmented, mesh, self.solver,
                                                       graph=graph)
        return self._transcriptions[mesh]

    def sensitivity_of_cost(self, solution: Solution) -> np.ndarray:
        """dJ/dp at p0, as the method obtains it: mu(t0) for C-DOC; for the methods without
        co-states the central difference of the adaptive replay (step 1e-5 max(1, |p|))."""
        problem = self.problem
        if self.method.has_costates:
            return solution.Z[2 * problem.n:, 0].copy()
        p0 = problem.p0
        if not solution.converged:
            return np.full(p0.size, np.nan)
        steps = FD_STEP * np.maximum(1.0, np.abs(p0))
        columns = []
        for q in range(problem.l):
            for sign in (1.0, -1.0):
                p = p0.copy()
                p[q] += sign * steps[q]
                columns.append(p)
        replay, _ = Replayer(problem).run_each(solution.control, np.array(columns).T,
                                               solution.x0)
        J = replay.J
        return (J[0::2] - J[1::2]) / (2 * steps)

    def sweep(self, alphas: Iterable[float], cache=None,
              on_solution: Callable[[list[Solution]], None] | None = None) -> list[Solution]:
        """Solve every alpha in increasing order with continuation; reuse cached ones.
        Each solution's dJ/dp (`mu0`) is computed here, once.

        `cache` has load_solution(alpha) and save_solution(solution); `on_solution` is
        called with the solutions so far after each alpha.
        """
        solutions, previous = [], None
        for alpha in sorted(set(float(a) for a in alphas)):
            solution = cache.load_solution(alpha) if cache is not None else None
            if solution is not None and not self._fits(solution):
                getattr(cache, "note", print)(
                    f"cached solution of alpha={alpha:g} does not fit this problem (its "
                    "arrays have other shapes); solving it again")
                solution = None
            if solution is None:
                solution = self.solve(alpha, warm=previous)
                if cache is not None:
                    cache.save_solution(solution)
            if solution.converged:
                previous = solution
            solutions.append(solution)
            if on_solution:
                on_solution(solutions)
        return solutions

    def _fits(self, solution: Solution) -> bool:
        """Whether a cached solution has the shapes of this problem's solutions."""
        points = solution.mesh.collocation_count
        return (solution.n == self.problem.n and solution.U.shape == (self.problem.m, points)
                and solution.Z.ndim == 2 and solution.Z.shape[1] == points + 1
                and solution.Z.shape[0] == self.transcription.nz
                and np.asarray(solution.mu0).shape == (self.problem.l,))

    def solve(self, alpha: float, warm: Solution | None = None) -> Solution:
        """One alpha: solved on `warm`'s mesh (or the study's), warm-started from it (a
        failed warm start is retried cold once), refined until its error estimate meets
        the tolerance, then checked. Carries its dJ/dp and its error estimate."""
        transcription = self.transcription_on(self._nlp_mesh(warm)) \
            if warm is not None else self.transcription
        solution = transcription.solve(alpha, warm=warm)
        if not solution.converged and warm is not None:
            solution = transcription.solve(alpha)  # retry cold once
        if solution.converged:
            solution = self._refined(solution)
        solution.mu0 = self.sensitivity_of_cost(solution)
        return solution

    def _polished(self, solution: Solution) -> Solution:
        """The solution with its untouched inequalities removed (Transcription.polish)."""
        return self.transcription_on(self._nlp_mesh(solution)).polish(solution)

    def _nlp_mesh(self, solution: Solution) -> Mesh:
        """The NLP mesh `solution` came from; for one read from the cache (which keeps
        only its own mesh), the reference of that mesh."""
        return solution.nlp_mesh if solution.nlp_mesh is not None else \
            self.reference(solution.mesh)

    def _refined(self, solution: Solution) -> Solution:
        """Refine the mesh (accuracy.estimate, refine.next_mesh) until the estimate meets
        the tolerance and J stays put on degree + 2 (`_degree_check`), a limit is
        reached, or a re-solve fails; then judge the result."""
        solution = self._tightened(solution)
        accuracy = estimate(self.augmented, solution, self.problem.p0)
        stopped = "" if self.refine else "refinement is off"
        check = None  # the degree + 2 check of `solution`, once made
        for _ in range(self.max_refinements if self.refine else 0):
            errors = accuracy.errors
            if accuracy.estimate <= self.tolerance:
                check = self._degree_check(solution)
                if check.holds:
                    break
                if check.errors is not None:
                    errors = check.errors  # refine where the two controls differ most
            mesh = next_mesh(solution.mesh, errors, self.tolerance)
            if mesh is None:
                if check is not None:  # J moved, yet the two controls agree everywhere
                    stopped = "refinement stopped: the controls on degree + 2 agree " \
                        "everywhere, so no segment is marked"
                break
            if self._too_large(mesh):
                stopped = (f"refinement stopped: the next mesh ({mesh.describe()}) passes "
                           "the size limit")
                break
            # a refined mesh is usually solved once: cheap to build beats fast to evaluate
            finer = self.transcription_on(self.reference(mesh), graph="MX").solve(
                solution.alpha, warm=solution)
            if not finer.converged:
                stopped = f"refinement stopped: the solve on {mesh.describe()} ended " \
                    f"{finer.status}"
                break
            finer = self._tightened(finer)
            finer.solve_s += solution.solve_s  # the row reports the whole refinement
            finer.iterations += solution.iterations
            solution, accuracy = finer, estimate(self.augmented, finer, self.problem.p0)
            check = None
        else:  # shown only if the result is then not accurate
            if self.refine:
                stopped = f"refinement stopped after {self.max_refinements} refinements " \
                    "(transcription.max_refinements)"
        if check is None and accuracy.estimate <= self.tolerance:
            check = self._degree_check(solution)
        solution, accuracy = self._kept(solution, accuracy, self._polished(solution))
        solution, accuracy = self._kept(solution, accuracy, self._tightened(solution))
        solution.error_estimate = accuracy.estimate
        self._judge(solution, accuracy, stopped, check)
        return solution

    def _kept(self, solution: Solution, accuracy, candidate: Solution):
        """(solution, its estimate): `candidate`, the same solution polished or tightened,
        unless it loses the tolerance the estimate met."""
        if candidate is solution:
            return solution, accuracy
        after = estimate(self.augmented, candidate, self.problem.p0)
        if after.estimate <= self.tolerance or accuracy.estimate > self.tolerance:
            return candidate, after
        return solution, accuracy

    def _tightened(self, solution: Solution) -> Solution:
        """The solution with the gap IPOPT leaves in J at its active inequalities (its
        barrier, and its relaxation of the bounds by 1e-8) brought to a tenth of the
        tolerance where it passed half of it (Transcription.tighten): with hundreds of
        active bounds the gaps add up past what J is meant to resolve (minimum fuel 1.9e-6
        at 1e-6, Bryson-Denham 3.6e-7 at 1e-8). Below half, the solution stays as it is:
        tightened, a control pressed onto its bound overshoots it more between nodes, and
        refinement then chases that (Goddard's boundary arc)."""
        transcription = self.transcription_on(self._nlp_mesh(solution))
        scale = self.tolerance * max(1.0, abs(solution.J))
        if transcription.barrier_gap(solution) <= 0.5 * scale:
            return solution
        return transcription.tighten(solution, 0.1 * scale)

    def _degree_check(self, solution: Solution) -> DegreeCheck:
        """Where the solution touches an inequality, the same alpha solved again with every
        degree raised by 2 (started from it): J and J_s must stay within the tolerance
        (relative to max(1, |J|); at least 10x IPOPT's tol and the two solutions' barrier
        gaps, what IPOPT resolves). A switch or a junction of the control inside a
        segment is smeared by the polynomials without a state error the estimate sees; it
        shows here, because the other degree smears it differently."""
        transcription = self.transcription_on(self._nlp_mesh(solution))
        if not transcription.touches_an_inequality(solution):
            return DegreeCheck(holds=True)
        mesh = self.reference(solution.mesh.finer())
        other = self.transcription_on(mesh, graph="MX").solve(solution.alpha, warm=solution)
        if other.converged:
            other = self._tightened(other)
        if not other.converged:
            return DegreeCheck(holds=False, reason=f"the check on degree + 2 "
                               f"({other.mesh.describe()}) ended {other.status}",
                               errors=np.zeros(solution.mesh.segments))
        moved = max(abs(other.J - solution.J) / max(1.0, abs(solution.J)),
                    abs(other.J_s - solution.J_s) / max(1.0, abs(solution.J_s)))
        # J holds no closer than IPOPT resolves it: its tolerance, and the duality gaps its
        # barrier leaves at the two interior points
        gaps = (transcription.barrier_gap(solution) + self.transcription_on(mesh).barrier_gap(
            other)) / max(1.0, abs(solution.J))
        if moved <= max(self.tolerance, CHECK_SOLVER_TOLERANCES * self.solver.tol, gaps):
            return DegreeCheck(holds=True)
        return DegreeCheck(holds=False, errors=control_gaps(solution, other),
                           reason=f"J moves by {moved:.2g} (relative) on degree + 2, more "
                           "than the tolerance: the control switches or bends inside a "
                           "segment")

    def _too_large(self, mesh: Mesh) -> bool:
        nz = self.transcription.nz
        return nz * (2 * mesh.collocation_count + 1) > MAX_REFINED_SIZE

    def _judge(self, solution: Solution, accuracy, stopped: str = "",
               check: DegreeCheck | None = None) -> None:
        """`solved` only when the estimate meets the tolerance, J holds on degree + 2 and
        the replay of the control on the nominal model reproduces J to it; otherwise
        `inaccurate`, with the estimate and where it is worst."""
        tolerance, problem = self.tolerance, self.problem
        problems = []
        if accuracy.estimate > tolerance:
            problems.append(f"error estimate {accuracy.estimate:.2g} > tolerance "
                            f"{tolerance:g}, {accuracy.worst(solution, self.names)} on "
                            f"{solution.mesh.describe()}")
        elif check is not None and not check.holds:
            problems.append(f"{check.reason} on {solution.mesh.describe()}")
        gap = self.transcription_on(self._nlp_mesh(solution)).barrier_gap(solution)
        if gap > tolerance * max(1.0, abs(solution.J)):
            problems.append(f"IPOPT leaves J up to {gap:.2g} off the optimum of the NLP at "
                            "its active inequalities (its barrier and bound relaxation), "
                            "more than the tolerance")
        replayed = self._nominal_replay().cost(solution.control, problem.p0, solution.x0)
        if not abs(replayed - solution.J) <= tolerance * max(1.0, abs(solution.J)):
            problems.append(f"the replayed control gives J = {replayed:.10g}, the solve "
                            f"{solution.J:.10g}")
        problems += [why for why in (tangential_stop(problem, solution),
                                     early_stop(problem, solution)) if why]
        if problems:
            solution.status = "inaccurate"
            solution.message = "; ".join(problems + ([stopped] if stopped else []))
        else:
            solution.status = "solved"

    def _nominal_replay(self) -> CompiledReplay:
        if getattr(self, "_compiled_replay", None) is None:
            self._compiled_replay = CompiledReplay(
                self.problem, rtol=min(1e-11, self.tolerance / 1000), atol=1e-14)
        return self._compiled_replay

    @property
    def names(self) -> list[str]:
        return self.transcription.augmented_names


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


def draw_parameters(spec: ProblemSpec, samples: int, seed: int) -> np.ndarray:
    """Independent draws per parameter, (l, samples), from one seeded generator
    (numpy's default_rng(seed); a negative seed s stands for 2^64 + s)."""
    rng = np.random.default_rng(seed if seed >= 0 else 2**64 + seed)
    draws = []
    for parameter in spec.parameters.values():
        if spec.montecarlo.distribution == "uniform":
            assert parameter.range is not None  # the spec requires it for uniform draws
            low, high = parameter.range
            draws.append(rng.uniform(low, high, samples))
        else:
            assert parameter.std is not None  # the spec requires it for normal draws
            draws.append(rng.normal(parameter.nominal, parameter.std, samples))
    return np.vstack(draws)


@lru_cache(maxsize=8)
def _spec(spec_json: str) -> ProblemSpec:
    return ProblemSpec.model_validate(json.loads(spec_json))


@lru_cache(maxsize=8)
def _problem(spec_json: str) -> Problem:
    return build_problem(_spec(spec_json))


# "nan_cost", not "nan": pandas and most CSV readers take a bare "nan" for a missing value.
DRAW_OK, DRAW_NAN, DRAW_DIVERGED, DRAW_NO_STOP = "ok", "nan_cost", "diverged", "no_stop"
ADAPTIVE = "adaptive"  # how a replay went where the fast one does not converge


def draw_status(J: np.ndarray, x_final: np.ndarray, failed: np.ndarray,
                no_stop: np.ndarray | None = None) -> np.ndarray:
    """Per draw: `ok`; `diverged` when the replay failed or its final state is not finite
    (a blow-up); `nan_cost` when the final state is finite but the cost is not (a cost
    undefined at that draw, such as the log of a negative number); `no_stop` when an
    event-stopped replay did not reach its stop by the replay limit."""
    status = np.full(J.shape, DRAW_OK, dtype=object)
    status[~np.isfinite(J)] = DRAW_NAN
    status[np.isinf(J) | ~np.all(np.isfinite(x_final), axis=0) | failed] = DRAW_DIVERGED
    if no_stop is not None:
        status[no_stop & ~failed] = DRAW_NO_STOP
    return status


def replay_alpha(spec_json: str, law: ControlLaw, draws: np.ndarray,
                 x0: np.ndarray, parent: int | None = None, compiled_in: str | None = None):
    """Worker task: one alpha's control, applied by `law` (control_law: open loop, or a
    law of the caller's), replayed from x0 at p0 and on every draw.

    Uses the fast replay validated on probe draws, or the adaptive one where that does not
    converge, and replays in fixed chunks. Every number depends only on the alpha's control
    and the draws, never on the worker that computes it; a draw that fails is marked, not
    raised. `parent`, for a local worker process, is the pid whose death ends it. With
    `compiled_in` (a folder) the fast replay is compiled there when solver.compile asks.
    Returns (J, x_final, J at p0, how it replayed (FastReplayer.label, or ADAPTIVE for the
    adaptive replay), draw status, the final time of each draw: its stop time, or the
    solved tf without a stop, and why a wanted compile did not happen, or "").
    """
    if parent is not None:
        _end_with_parent(parent)
    problem = _problem(spec_json)
    control = law
    fast = choose_fast_replayer(problem, control, probe_columns(problem.p0, draws), x_start=x0)
    why = ""
    if fast is not None and compiled_in is not None:
        from .compiled import AUTO_MAX_SOURCE, wants_compile

        setting = _spec(spec_json).solver.compile
        if wants_compile(setting, draws.shape[1] * fast.work):
            why = fast.compile(compiled_in, AUTO_MAX_SOURCE if setting == "auto" else None)
    adaptive = Replayer(problem)

    def replay(P):
        if fast is not None:
            with np.errstate(all="ignore"):
                return fast.run(control, P, x0), np.zeros(P.shape[1], dtype=bool)
        return adaptive.run_each(control, P, x0)

    nominal = replay(problem.p0.reshape(-1, 1))[0].J
    parts = [replay(draws[:, start:start + CHUNK]) for start in range(0, draws.shape[1], CHUNK)]
    J = np.concatenate([part.J for part, _ in parts])
    x_final = np.hstack([part.x_final for part, _ in parts])
    failed = np.concatenate([mask for _, mask in parts])
    t_final = np.concatenate([part.t_final if part.t_final is not None else
                              np.full(part.J.shape, control.tf) for part, _ in parts])
    no_stop = np.concatenate([part.no_stop for part, _ in parts])
    status = draw_status(J, x_final, failed, no_stop)
    J[status != DRAW_OK] = np.nan  # a failed draw has no cost to report
    t_final[status != DRAW_OK] = np.nan
    return (J, x_final, float(nominal[0]), ADAPTIVE if fast is None else fast.label,
            status, t_final, why)


_watched: set[int] = set()


def _end_with_parent(parent: int) -> None:
    """In a local worker process: exit as soon as the cdoc process that started the
    workers is gone (killed with SIGKILL it cannot stop them itself)."""
    import os
    import threading
    import time

    if parent in _watched or os.getpid() == parent:
        return
    _watched.add(parent)

    def watch():
        while True:
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                pass
            if os.getppid() == 1:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, name="cdoc-parent-watch", daemon=True).start()


@dataclass
class MonteCarlo:
    """Replayed costs and final states of every solved alpha over the same draws."""

    draws: np.ndarray  # (l, S)
    alphas: list[float]
    J: dict[float, np.ndarray]  # alpha -> (S,)
    x_final: dict[float, np.ndarray]  # alpha -> (n, S)
    J_replay_nominal: dict[float, float]
    replay: dict[float, str]  # alpha -> FastReplayer.label, or ADAPTIVE
    status: dict[float, np.ndarray]  # alpha -> (S,) per draw: ok, nan_cost, diverged, no_stop
    t_final: dict[float, np.ndarray]  # alpha -> (S,) where each replay ended
    notes: list[str] = field(default_factory=list)  # why a wanted compile did not happen

    def failed_draws(self) -> dict[float, dict[str, int]]:
        """alpha -> {status: count} of the draws that did not replay, where any did not."""
        failed = {}
        for alpha, status in self.status.items():
            kinds, counts = np.unique(status[status != DRAW_OK], return_counts=True)
            if counts.size:
                failed[alpha] = {str(k): int(c) for k, c in zip(kinds, counts)}
        return failed


def montecarlo(study: Study, solutions: list[Solution], draws: np.ndarray, jobs: int = 1,
               progress: Progress | None = None, scheduler: str | None = None,
               compiled_in: str | None = None,
               control_law: Callable[[Solution], ControlLaw] | None = None) -> MonteCarlo:
    """Replay each solved control on every draw (and once at p0), one task per alpha,
    applied by `control_law(solution)` (default: open loop, OpenLoop(solution.control)).

    Tasks run in this process (jobs = 1), on `jobs` local joblib workers, or, with a
    dask.distributed `scheduler` address, on that cluster through joblib's Dask backend.
    `compiled_in` is the folder of compiled replays (solver.compile; never on a cluster,
    whose workers do not share it).
    """
    import os

    spec_json = study.spec.model_dump_json()
    solved = [s for s in solutions if s.converged]
    local_pool = scheduler is None and jobs > 1 and len(solved) > 1
    parent = os.getpid() if local_pool else None
    folder = None if scheduler is not None or compiled_in is None else str(compiled_in)
    make_law = control_law if control_law is not None else (lambda s: OpenLoop(s.control))
    tasks = [(spec_json, make_law(s), draws, s.x0, parent, folder) for s in solved]
    results = []
    if not local_pool and scheduler is None:
        for task in tasks:
            results.append(replay_alpha(*task))
            if progress:
                progress(draws.shape[1] + 1)
    else:
        for result in _parallel(tasks, jobs, scheduler):
            results.append(result)
            if progress:
                progress(draws.shape[1] + 1)
    alphas = [s.alpha for s in solved]
    return MonteCarlo(draws=draws, alphas=alphas,
                      J={a: r[0] for a, r in zip(alphas, results)},
                      x_final={a: r[1] for a, r in zip(alphas, results)},
                      J_replay_nominal={a: r[2] for a, r in zip(alphas, results)},
                      replay={a: r[3] for a, r in zip(alphas, results)},
                      status={a: r[4] for a, r in zip(alphas, results)},
                      t_final={a: r[5] for a, r in zip(alphas, results)},
                      notes=sorted({r[6] for r in results if r[6]}))


def reach_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> str | None:
    """Why the dask scheduler at `address` cannot be used, or None when it answers its
    identity within `timeout` seconds. Asked before any solve, so a bad address costs no
    work; the whole exchange is under the deadline (a server that accepts and never
    answers, or speaks another protocol, is refused, not waited for)."""
    import asyncio

    async def identity():
        from distributed.comm import connect

        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    try:
        reply = asyncio.run(identity())
    except (asyncio.TimeoutError, TimeoutError):
        return f"no dask scheduler answered at {address} within {timeout:g} s"
    except MemoryError:  # what the dask framing makes of, say, an HTTP reply
        return f"{address} does not speak the dask protocol"
    except Exception as error:  # refused, malformed address, another protocol
        text = " ".join(str(error).split())[:160] or type(error).__name__
        return f"cannot use {address} as a dask scheduler ({text})"
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        return f"{address} answered, but not as a dask scheduler"
    if not reply.get("workers"):
        return f"the dask scheduler at {address} has no workers (start some with dask worker)"
    return None


def _parallel(tasks, jobs: int, scheduler: str | None):
    """Results of replay_alpha over the tasks, in order, from joblib workers."""
    from joblib import Parallel, delayed, parallel_config

    calls = (delayed(replay_alpha)(*task) for task in tasks)
    if scheduler is None:
        yield from Parallel(n_jobs=min(jobs, len(tasks)), return_as="generator")(calls)
        return
    from distributed import Client  # the cdoc-cli[dask] extra

    with Client(scheduler, set_as_default=False, timeout=SCHEDULER_TIMEOUT) as client, \
            parallel_config(backend="dask", client=client):
        yield from Parallel(n_jobs=-1, return_as="generator")(calls)
