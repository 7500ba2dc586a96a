"""Closed-loop Monte-Carlo: each solved control tracked by its feedback law (`feedback`,
`_replay.closedloop.TVLQR`) on the same draws as the open loop, one task per alpha.

A task carries the validated problem, the alpha's control signal, the draws and x(t0);
the worker designs the law (reference and Riccati) and replays every draw, so any number
of workers gives the same files.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._model.spec import ProblemSpec
from .._numerics import deadline
from .._numerics.control_signal import ControlSignal
from .._numerics.solution import Solution
from .._replay.simulate import Replayer
from .._replay.violations import ViolationCheck, limits
from ..lifetime import end_with_parent
from .montecarlo import (
    CHUNK,
    DRAW_OK,
    _problem,
    draw_status,
    failed_counts,
    run_tasks,
    worker_parent,
)

if TYPE_CHECKING:
    from .study import Study

DESIGN_FAILED = "design_failed"  # a draw's status where the law itself could not be made


@dataclass
class ClosedLoopAlpha:
    """The closed-loop replays of one alpha over the draws, and its law's gains."""

    J: np.ndarray  # (S,)
    x_final: np.ndarray  # (n, S)
    effort: np.ndarray
    track: np.ndarray
    miss: np.ndarray  # (n, S)
    sat_time: np.ndarray
    status: np.ndarray  # (S,) ok, diverged, nan_cost, design_failed
    J_nominal: float  # the closed-loop replay at p0 (the reference's cost)
    mu0: np.ndarray  # (l,) closed-loop dJ/dp at p0
    gain_times: np.ndarray  # (T,)
    gains: np.ndarray  # (T, m, n)
    message: str = ""  # why the law could not be designed
    # limit name -> (S,) each draw's largest excess over it (_replay/violations.py)
    violation: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def design_failed(cls, problem, samples: int, message: str) -> ClosedLoopAlpha:
        """Every draw `design_failed` (NaN numbers): the law could not be made."""
        n = problem.n
        nan = np.full(samples, np.nan)
        return cls(J=nan, x_final=np.full((n, samples), np.nan), effort=nan, track=nan,
                   miss=np.full((n, samples), np.nan), sat_time=nan,
                   status=np.full(samples, DESIGN_FAILED, dtype=object),
                   J_nominal=float("nan"), mu0=np.full(problem.l, np.nan),
                   gain_times=np.zeros(0), gains=np.zeros((0, problem.m, n)),
                   message=message)


@dataclass
class ClosedLoopResult:
    draws: np.ndarray  # (l, S)
    alphas: list[float]
    per_alpha: dict[float, ClosedLoopAlpha] = field(default_factory=dict)

    def failed_draws(self) -> dict[float, dict[str, int]]:
        """alpha -> {status: count} of the draws that did not replay, where any did not."""
        return failed_counts({alpha: one.status for alpha, one in self.per_alpha.items()})


def closed_loop_alpha(spec: ProblemSpec, signal: ControlSignal, draws: np.ndarray,
                      x0: np.ndarray, parent: int | None = None) -> ClosedLoopAlpha:
    """Worker task: design the alpha's law and replay it at p0 and on every draw, all
    within the alpha's budget (transcription.max_seconds): a design that cannot finish
    in it is `design_failed`, a draw that cannot `diverged`."""
    if parent is not None:
        end_with_parent(parent)
    with deadline.within(spec.transcription.max_seconds):
        return _closed_loop_alpha(spec, signal, draws, x0)


def _closed_loop_alpha(spec: ProblemSpec, signal: ControlSignal, draws: np.ndarray,
                       x0: np.ndarray) -> ClosedLoopAlpha:
    from .._replay.closedloop import TVLQR

    problem = _problem(spec)
    assert problem.feedback is not None, "a closed loop needs the feedback block"
    samples = draws.shape[1]
    try:
        law = TVLQR(signal, problem, problem.feedback, x0)
        nominal = law.replay(problem.p0.reshape(-1, 1))
        mu0 = law.cost_gradient()
        times, gains = law.gain_table()
    except (FloatingPointError, ValueError, OverflowError, np.linalg.LinAlgError) as error:
        return ClosedLoopAlpha.design_failed(problem, samples, str(error))
    parts = [law.replay(draws[:, start:start + CHUNK])
             for start in range(0, samples, CHUNK)]

    def joined(name):
        return np.concatenate([getattr(part, name) for part in parts], axis=-1)

    J, x_final = joined("J"), joined("x_final")
    status = draw_status(J, x_final, joined("failed"))
    bad = status != DRAW_OK
    values = {name: joined(name) for name in ("effort", "track", "sat_time")}
    for array in (J, *values.values()):
        array[bad] = np.nan
    violation = {}
    if limits(problem):
        check = ViolationCheck(problem, Replayer(problem), law, x0)
        violation = check.in_chunks(draws, x_final, np.full(samples, law.tf), ~bad, CHUNK)
    return ClosedLoopAlpha(J=J, x_final=x_final, miss=joined("miss"), status=status,
                           J_nominal=float(nominal.J[0]), mu0=mu0, gain_times=times,
                           gains=gains, violation=violation, **values)


def closed_loop(study: Study, solutions: list[Solution], draws: np.ndarray, jobs: int = 1,
                progress: Callable[[int], None] | None = None,
                scheduler: str | None = None) -> ClosedLoopResult:
    """Every converged alpha's closed loop on the draws: in this process (jobs = 1), on
    local joblib workers, or on the dask cluster at `scheduler`."""
    solved = [s for s in solutions if s.converged]
    parent = worker_parent(jobs, scheduler, len(solved))
    tasks = [(study.spec, s.control, draws, s.x0, parent) for s in solved]
    results = run_tasks(closed_loop_alpha, tasks, jobs, scheduler)
    outcome = ClosedLoopResult(draws=draws, alphas=[s.alpha for s in solved])
    for solution, result in zip(solved, results):
        outcome.per_alpha[solution.alpha] = result
        if progress:
            progress(draws.shape[1] + 1)
    return outcome
