"""Theorem 1 on the solved control: the co-states are the gradients of the cost-to-go.

For a time t_j and a parameter q, the cost-to-go from t_j is replayed with p_q changed by
+-h from t_j on (central difference); its slope must equal mu_q(t_j). Likewise a change
of the state x_s at t_j must give lambda_s(t_j). The replays use the collocation
polynomial of the control and an adaptive integrator, never the NLP's own states.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._numerics.control_signal import ControlSignal
from .._numerics.solution import Solution
from .._replay.simulate import Replayer

if TYPE_CHECKING:
    from .study import Study

STEP = 1e-5


def check_times(solution: Solution, count: int) -> np.ndarray:
    """`count` times spread evenly over [t0, tf) of the solution's own grid."""
    mesh = solution.mesh
    return mesh.t0 + (mesh.tf - mesh.t0) * np.arange(count) / count


def relative_error(estimate: float, reference: float, floor: float) -> float:
    """NaN when either value is not finite: a check that cannot be made does not pass."""
    if not (np.isfinite(estimate) and np.isfinite(reference)):
        return float("nan")
    return abs(estimate - reference) / max(abs(estimate), abs(reference), floor)


def check_costates(study: Study, solution: Solution, times: np.ndarray,
                   replayer: Replayer | None = None) -> list[dict]:
    """Rows `alpha, t, name, costate, finite_difference, rel_error` for every t and name."""
    problem = study.problem
    replayer = replayer or Replayer(problem)
    control = solution.control
    n, l = problem.n, problem.l
    p0 = problem.p0
    names = [*problem.parameters, *problem.states]
    augmented = study.augmented
    costate_rows = [*augmented.mu_rows, *augmented.lambda_rows]  # the co-states, in z
    costate_names = [[*problem.states, *augmented.extra_names][row] for row in costate_rows]
    rows = []
    for t in times:
        z = solution.states_at(t)[:, 0]
        costates = z[costate_rows]
        try:
            x_t = replayer.integrate(control, p0[:, None], solution.x0, None, t)[:n, 0]
        except FloatingPointError:  # the nominal replay itself fails: nothing to compare
            x_t = np.full(n, np.nan)
        columns_x, columns_p, steps = [], [], []
        for index in range(l + n):
            base = p0[index] if index < l else x_t[index - l]
            step = STEP * max(1.0, abs(base))
            steps.append(step)
            for sign in (1.0, -1.0):
                p, x = p0.copy(), x_t.copy()
                if index < l:
                    p[index] += sign * step
                else:
                    x[index - l] += sign * step
                columns_p.append(p)
                columns_x.append(x)
        replay = _replay_each(replayer, control, np.array(columns_p).T,
                              np.array(columns_x).T, t)
        for index, name in enumerate(names):
            difference = (replay[2 * index] - replay[2 * index + 1]) / (2 * steps[index])
            rows.append({"alpha": solution.alpha, "t": float(t), "name": name,
                         "costate": float(costates[index]),
                         "finite_difference": float(difference),
                         "costate_name": costate_names[index]})
    _add_errors(rows, solution.J)
    return rows


CHECK_COLUMNS = ["alpha", "t", "name", "costate", "finite_difference", "rel_error",
                 "costate_name"]


def check_table(study: Study, solutions: list[Solution], times: int, tol: float,
                advance=None):
    """check.csv as a frame: every converged alpha at `times` check times, and `passed`
    (rel_error <= tol; NaN, a failed replay, does not pass). `advance(1)` after each."""
    import pandas as pd

    rows = []
    for solution in (s for s in solutions if s.converged):
        rows += check_costates(study, solution, check_times(solution, times))
        if advance is not None:
            advance(1)
    frame = pd.DataFrame(rows, columns=CHECK_COLUMNS)
    frame["passed"] = frame["rel_error"] <= tol
    return frame


def _replay_each(replayer: Replayer, control: ControlSignal, P, X, t) -> np.ndarray:
    """Costs-to-go J from (X[:, j], t) under P[:, j]; NaN where a replay fails."""
    try:
        return replayer.run(control, P, X, t).J
    except FloatingPointError:
        J = np.full(P.shape[1], np.nan)
        for j in range(P.shape[1]):
            if np.all(np.isfinite(X[:, j])):
                try:
                    J[j] = replayer.run(control, P[:, j:j + 1], X[:, j:j + 1], t).J[0]
                except FloatingPointError:
                    pass
        return J


def _add_errors(rows: list[dict], cost: float) -> None:
    """Relative errors against the larger of the two values. Where a co-state passes
    through zero (mu(tf) = 0) the NLP resolves it only to its tolerance, so the
    denominator is at least 1e-3 of that co-state's largest magnitude over the checked
    times, and 1e-6 of the cost (the finite difference's own resolution)."""
    largest: dict[str, float] = {}
    for row in rows:
        size = np.nanmax([abs(row["costate"]), abs(row["finite_difference"]), 0.0])
        largest[row["name"]] = max(largest.get(row["name"], 0.0), size)
    for row in rows:
        floor = max(1e-3 * largest[row["name"]], 1e-6 * max(1.0, abs(cost)))
        row["rel_error"] = relative_error(row["finite_difference"], row["costate"], floor)
