"""Closed-loop Monte-Carlo across phases: each converged alpha's controls tracked by the
file's feedback law, phase by phase (_replay/phased_closedloop.py), on the open loop's
draws, in the single phase's closed-loop tables (tables.py) with the phase each
censored draw stopped in."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .._numerics import deadline
from .._numerics.phased_nlp import PhasedSolution
from .._replay.phased_closedloop import PhasedTVLQR
from .closedloop import ClosedLoopAlpha, ClosedLoopResult
from .montecarlo import CHUNK, DRAW_OK, draw_status
from .phased import PhasedStudy


@dataclass
class PhasedClosedLoop:
    """The closed loop of every alpha, and per alpha the phase each failed draw stopped
    in (-1 where it replayed) and each phase's gains (t, K)."""

    result: ClosedLoopResult
    failed_phase: dict[float, np.ndarray] = field(default_factory=dict)
    gains: dict[float, list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)


def phased_closed_loop(study: PhasedStudy, solutions: list[PhasedSolution],
                       draws: np.ndarray, advance=lambda n=1: None) -> PhasedClosedLoop:
    """Design each converged alpha's chained law and replay it at p0 and on the draws,
    within the alpha's budget (transcription.max_seconds)."""
    solved = [s for s in solutions if s.converged]
    outcome = PhasedClosedLoop(ClosedLoopResult(draws=draws, alphas=[s.alpha for s in solved]))
    for solution in solved:
        with deadline.within(study.settings.max_seconds):
            one, where, gains = _alpha(study, solution, draws)
        outcome.result.per_alpha[solution.alpha] = one
        outcome.failed_phase[solution.alpha] = where
        outcome.gains[solution.alpha] = gains
        advance(1)
    return outcome


def _alpha(study: PhasedStudy, solution: PhasedSolution, draws: np.ndarray):
    problems = study.problems
    n, samples = problems[0].n, draws.shape[1]
    try:
        law = PhasedTVLQR([phase.control for phase in solution.phases], problems,
                          study.jumps, solution.phases[0].x0)
        nominal, _ = law.replay(study.p0[:, None])
        mu0 = law.cost_gradient()
        gains = law.gain_tables()
    except (FloatingPointError, ValueError, OverflowError, np.linalg.LinAlgError) as error:
        return (ClosedLoopAlpha.design_failed(problems[0], samples, str(error)),
                np.full(samples, -1), [])
    parts = [law.replay(draws[:, start:start + CHUNK]) for start in range(0, samples, CHUNK)]
    where = np.concatenate([w for _, w in parts])

    def joined(name):
        return np.concatenate([getattr(part, name) for part, _ in parts], axis=-1)

    J, x_final = joined("J"), joined("x_final")
    status = draw_status(J, x_final, joined("failed"))
    values = {name: joined(name) for name in ("effort", "track", "sat_time")}
    for array in (J, *values.values()):
        array[status != DRAW_OK] = np.nan
    where[status == DRAW_OK] = -1
    if len({K.shape[1:] for _, K in gains}) == 1:  # the same controls in every phase
        times, K = np.concatenate([t for t, _ in gains]), np.concatenate([K for _, K in gains])
    else:
        times, K = np.zeros(0), np.zeros((0, problems[0].m, n))
    one = ClosedLoopAlpha(J=J, x_final=x_final, miss=joined("miss"), status=status,
                          J_nominal=float(nominal.J[0]), mu0=mu0, gain_times=times,
                          gains=K, **values)
    return one, where, gains


def gains_frame(study: PhasedStudy, loop: PhasedClosedLoop) -> pd.DataFrame:
    """gains.csv across phases: alpha, phase, t, K_<control>_<state> in each phase's
    controls (a control a phase does not have is empty), each phase's ends included."""
    names = study.spec.phase_names
    frames = []
    for alpha, tables in loop.gains.items():
        for k, (t, K) in enumerate(tables):
            problem = study.problems[k]
            columns = [f"K_{c}_{s}" for c in problem.controls for s in problem.states]
            frame = pd.DataFrame(K.reshape(t.size, len(columns)), columns=columns)
            frame.insert(0, "t", t)
            frame.insert(0, "phase", names[k])
            frame.insert(0, "alpha", alpha)
            frames.append(frame)
    if not frames:
        return pd.DataFrame(columns=["alpha", "phase", "t"])
    return pd.concat(frames, ignore_index=True)
