"""Monte-Carlo replays of the solved controls, one task per alpha, in this process, on
local joblib workers or on a dask cluster.

The draws are made up front from the seed, the same for every alpha, and each alpha is one
task whose numbers depend only on its control law and the draws, so any number of workers
(local or on a dask cluster) gives the same files. A task carries the validated problem
(pickled, never validated again; built once per worker) and the alpha's `ControlLaw`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._model.laws import LAWS
from .._model.problem import Problem, build_problem
from .._model.spec import ProblemSpec
from .._numerics import deadline
from .._numerics.control_law import ControlLaw, law_label
from .._numerics.solution import Solution
from .._replay.fastreplay import TOLERANCE as FAST_TOLERANCE
from .._replay.fastreplay import choose_fast_replayer, probe_columns
from .._replay.limits import TrustRegion
from .._replay.simulate import Replayer
from .._replay.violations import ViolationCheck
from ..lifetime import end_with_parent

if TYPE_CHECKING:
    from .study import Study

# Local workers for fewer replays (draws x alphas) than this cost more than they save: a
# worker's start (CasADi imported, the problem built) takes about a second, the paper's
# 100 draws an alpha a tenth of that; they would also take the cores the figures use.
POOL_FROM_DRAWS = 2000
CHUNK = 2000  # draws replayed at once inside a task (bounds the memory of one call)
SCHEDULER_TIMEOUT = 10.0  # seconds to reach a dask scheduler

Progress = Callable[[int], None]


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


_PROBLEMS: dict[str, Problem] = {}  # in a worker: each problem built once, for all alphas


def _problem(spec: ProblemSpec) -> Problem:
    """The problem of a validated spec (the task carries it as it was validated, never
    re-validated), built once per process."""
    key = spec.model_dump_json()
    if key not in _PROBLEMS:
        if len(_PROBLEMS) >= 8:
            _PROBLEMS.clear()
        _PROBLEMS[key] = build_problem(spec)
    return _PROBLEMS[key]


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


def replay_alpha(spec: ProblemSpec, law: ControlLaw, draws: np.ndarray,
                 x0: np.ndarray, parent: int | None = None, compiled_in: str | None = None,
                 nominal_path: np.ndarray | None = None):
    """Worker task: one alpha's control, applied by `law` (control_law: open loop, or a
    law of the caller's), replayed from x0 at p0 and on every draw.

    Uses the fast replay validated on probe draws, or the adaptive one where that does not
    converge, and replays in fixed chunks. Every number depends only on the alpha's control
    and the draws, never on the worker that computes it; a draw that fails is marked, not
    raised. `parent`, for a local worker process, is the pid whose death ends it. With
    `compiled_in` (a folder) the fast replay is compiled there when solver.compile asks.
    `nominal_path` (n, T), the solved states, sets the trusted region (limits.TrustRegion;
    by default the adaptive replay at p0 draws it). Returns (J, x_final, J at p0, how it
    replayed (FastReplayer.label, or ADAPTIVE for the adaptive replay), draw status, the
    final time of each draw (its stop time, or the solved tf without a stop), and why a
    wanted compile did not happen, or "").
    """
    if parent is not None:
        end_with_parent(parent)
    with deadline.within(spec.transcription.max_seconds):
        return _replay_alpha(spec, law, draws, x0, compiled_in, nominal_path)


def _replay_alpha(spec: ProblemSpec, law: ControlLaw, draws: np.ndarray, x0: np.ndarray,
                  compiled_in: str | None, nominal_path: np.ndarray | None):
    problem = _problem(spec)
    control = law
    fast = choose_fast_replayer(problem, control, probe_columns(problem.p0, draws), x_start=x0)
    why = ""
    if fast is not None and compiled_in is not None:
        from .._replay.compiled import AUTO_MAX_SOURCE, wants_compile

        setting = spec.solver.compile
        if wants_compile(setting, draws.shape[1] * fast.work):
            why = fast.compile(compiled_in, AUTO_MAX_SOURCE if setting == "auto" else None,
                               control, x0)
    adaptive = Replayer(problem)
    region = TrustRegion(nominal_path) if nominal_path is not None else \
        nominal_region(adaptive, control, problem, x0)
    draws_out = _Draws.of(fast, adaptive, control, draws, x0)
    if fast is not None and not draws_out.agrees_with(adaptive, control, draws, x0,
                                                      fast.references):
        fast = None  # the fast replay missed its tolerance where the draws are hardest
        draws_out = _Draws.of(None, adaptive, control, draws, x0)
    elif fast is not None:  # a draw the fast replay lost is the adaptive replay's to judge
        draws_out.replay_again(draws_out.lost(region), adaptive, control, draws, x0)
    nominal = _Draws.of(fast, adaptive, control, problem.p0.reshape(-1, 1), x0).J
    J, x_final, t_final = draws_out.J, draws_out.x_final, draws_out.t_final
    status = draw_status(J, x_final, draws_out.failed | region.outside(x_final),
                         draws_out.no_stop)
    check = ViolationCheck(problem, adaptive, control, x0)  # replays only for path limits
    violation = check.in_chunks(draws, x_final, t_final, status == DRAW_OK, CHUNK) \
        if check.limits else {}
    J[status != DRAW_OK] = np.nan  # a failed draw has no cost to report
    t_final[status != DRAW_OK] = np.nan
    return (J, x_final, float(nominal[0]), ADAPTIVE if fast is None else fast.label,
            status, t_final, why, violation)


SPOT_CHECKS = 2  # draws of an alpha the adaptive replay confirms: the lowest and highest J


@dataclass
class _Draws:
    """One alpha's replays of the draws (fast or adaptive), in fixed chunks."""

    J: np.ndarray
    x_final: np.ndarray
    failed: np.ndarray
    t_final: np.ndarray
    no_stop: np.ndarray
    tolerance: float = 0.0  # the fast replay's, relative to max(1, |J|); 0 if adaptive

    @classmethod
    def of(cls, fast, adaptive: Replayer, control: ControlLaw, draws: np.ndarray,
           x0: np.ndarray) -> _Draws:
        parts = []
        for start in range(0, draws.shape[1], CHUNK):
            P = draws[:, start:start + CHUNK]
            if fast is not None:
                with np.errstate(all="ignore"):
                    parts.append((fast.run(control, P, x0), np.zeros(P.shape[1], dtype=bool)))
            else:
                parts.append(adaptive.run_each(control, P, x0))
        return cls(J=np.concatenate([part.J for part, _ in parts]),
                   x_final=np.hstack([part.x_final for part, _ in parts]),
                   failed=np.concatenate([mask for _, mask in parts]),
                   t_final=np.concatenate([part.t_final if part.t_final is not None else
                                           np.full(part.J.shape, control.tf)
                                           for part, _ in parts]),
                   no_stop=np.concatenate([part.no_stop for part, _ in parts]),
                   tolerance=FAST_TOLERANCE if fast is not None else 0.0)

    def lost(self, region: TrustRegion) -> np.ndarray:
        """The draws this replay could not give: failed, not finite, outside the region."""
        finite = np.isfinite(self.J) & np.all(np.isfinite(self.x_final), axis=0)
        return np.flatnonzero((self.failed | ~finite | region.outside(self.x_final)) &
                              ~self.no_stop)

    def replay_again(self, which: np.ndarray, adaptive: Replayer, control: ControlLaw,
                     draws: np.ndarray, x0: np.ndarray) -> None:
        if not which.size:
            return
        again = _Draws.of(None, adaptive, control, draws[:, which], x0)
        for name in ("J", "failed", "t_final", "no_stop"):
            getattr(self, name)[which] = getattr(again, name)
        self.x_final[:, which] = again.x_final

    def agrees_with(self, adaptive: Replayer, control: ControlLaw, draws: np.ndarray,
                    x0: np.ndarray, known: dict | None = None) -> bool:
        """Whether the adaptive replay confirms this one's J (and stop time) on the draws
        with the lowest and highest J, to 10 x its tolerance: the fast replay checks itself
        where its draws ended, not only at the probes it was chosen on. `known`: the
        adaptive (J, tf) of draws already replayed, by their parameters' bytes (the
        probes: with J monotone in p, the extremes are probes)."""
        finite = np.flatnonzero(np.isfinite(self.J))
        if not finite.size:
            return True
        spots = np.unique(finite[[np.argmin(self.J[finite]), np.argmax(self.J[finite])]])
        spots = spots[:SPOT_CHECKS]
        known = known or {}
        new = np.array([j for j in spots if draws[:, j].tobytes() not in known], dtype=int)
        check_J = {draws[:, j].tobytes(): known[draws[:, j].tobytes()] for j in spots
                   if draws[:, j].tobytes() in known}
        if new.size:  # a draw the probes did not already replay adaptively
            check = _Draws.of(None, adaptive, control, draws[:, new], x0)
            if check.failed.any():
                return False
            for i, j in enumerate(new):
                check_J[draws[:, j].tobytes()] = (check.J[i], check.t_final[i])
        for j in spots:
            J, t_final = check_J[draws[:, j].tobytes()]
            if not (abs(J - self.J[j]) <= 10 * self.tolerance * max(1.0, abs(J)) and
                    abs(t_final - self.t_final[j]) <=
                    10 * self.tolerance * max(1.0, abs(t_final))):
                return False
        return True


def nominal_region(replayer: Replayer, control: ControlLaw, problem: Problem,
                   x0: np.ndarray) -> TrustRegion:
    """The region a replay of `control` is trusted in (limits.TrustRegion), around its
    adaptive replay at p0 (10 points a segment); around x0 alone where that fails."""
    try:
        _, path = replayer.trajectories(control, problem.p0.reshape(-1, 1), x_start=x0)
    except (FloatingPointError, ValueError, OverflowError):
        path = np.asarray(x0, dtype=float).reshape(-1, 1)
    return TrustRegion(path.reshape(problem.n, -1))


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
    # alpha -> limit name -> (S,) each draw's largest excess over it (violations.py)
    violation: dict[float, dict[str, np.ndarray]] = field(default_factory=dict)
    law: dict[float, str] = field(default_factory=dict)  # alpha -> the law applied (label)

    def failed_draws(self) -> dict[float, dict[str, int]]:
        """alpha -> {status: count} of the draws that did not replay, where any did not."""
        return failed_counts(self.status)


def failed_counts(status: dict[float, np.ndarray]) -> dict[float, dict[str, int]]:
    """alpha -> {status: count} of the draws whose status is not `ok`, where any is not."""
    failed = {}
    for alpha, each in status.items():
        kinds, counts = np.unique(each[each != DRAW_OK], return_counts=True)
        if counts.size:
            failed[alpha] = {str(k): int(c) for k, c in zip(kinds, counts)}
    return failed


def montecarlo(study: Study, solutions: list[Solution], draws: np.ndarray, jobs: int = 1,
               progress: Progress | None = None, scheduler: str | None = None,
               compiled_in: str | None = None,
               control_law: Callable[[Solution], ControlLaw] | None = None) -> MonteCarlo:
    """Replay each solved control on every draw (and once at p0), one task per alpha,
    applied by `control_law(solution)` (default: the transcription's open-loop law).

    Tasks run in this process (jobs = 1, or fewer than POOL_FROM_DRAWS replays in all),
    on `jobs` local joblib workers, or, with a
    dask.distributed `scheduler` address, on that cluster through joblib's Dask backend.
    `compiled_in` is the folder of compiled replays (solver.compile; never on a cluster,
    whose workers do not share it).
    """
    solved = [s for s in solutions if s.converged]
    if scheduler is None and draws.shape[1] * len(solved) < POOL_FROM_DRAWS:
        jobs = 1  # less than a worker's start costs: replayed here
    parent = worker_parent(jobs, scheduler, len(solved))
    folder = None if scheduler is not None or compiled_in is None else str(compiled_in)
    make_law = control_law if control_law is not None else _file_law(study)
    n = study.problem.n
    laws = {s.alpha: make_law(s) for s in solved}
    tasks = [(study.spec, laws[s.alpha], draws, s.x0, parent, folder, s.Z[:n]) for s in solved]
    results = []
    for result in run_tasks(replay_alpha, tasks, jobs, scheduler):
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
                      notes=sorted({r[6] for r in results if r[6]}),
                      violation={a: r[7] for a, r in zip(alphas, results)},
                      law={a: law_label(laws[a]) for a in alphas})


def _file_law(study: Study) -> Callable[[Solution], ControlLaw]:
    """The law the file names (montecarlo.law; open: the transcription's own)."""
    settings = study.spec.montecarlo
    if settings.law == "open":
        return study.transcription.control_law
    return lambda solution: LAWS[settings.law].make(solution.control, settings)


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


def _local_pool(jobs: int, scheduler: str | None, count: int) -> bool:
    return scheduler is None and jobs > 1 and count > 1


def worker_parent(jobs: int, scheduler: str | None, count: int) -> int | None:
    """The pid local workers watch (run_tasks starts a pool for `count` tasks), or None
    where the tasks run in this process or on a cluster."""
    import os

    return os.getpid() if _local_pool(jobs, scheduler, count) else None


def run_tasks(function, tasks: list, jobs: int, scheduler: str | None):
    """function(*task) for each task, in order: in this process when one worker (or one
    task) is enough, else on `jobs` local joblib workers or the dask cluster at
    `scheduler`."""
    if not _local_pool(jobs, scheduler, len(tasks)) and scheduler is None:
        return (function(*task) for task in tasks)
    return _parallel(function, tasks, jobs, scheduler)


def _parallel(function, tasks, jobs: int, scheduler: str | None):
    """Results of `function` over the tasks, in order, from joblib workers (local, or on
    the dask cluster at `scheduler`)."""
    from joblib import Parallel, delayed, parallel_config

    calls = (delayed(function)(*task) for task in tasks)
    if scheduler is None:
        yield from Parallel(n_jobs=min(jobs, len(tasks)), return_as="generator")(calls)
        return
    from distributed import Client  # the cdoc-cli[dask] extra

    with Client(scheduler, set_as_default=False, timeout=SCHEDULER_TIMEOUT) as client, \
            parallel_config(backend="dask", client=client):
        yield from Parallel(n_jobs=-1, return_as="generator")(calls)
