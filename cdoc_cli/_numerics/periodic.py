"""Controls that enter the problem only through periodic functions (a thrust angle seen
through its sine and cosine), and their solved values made continuous.

The NLP sees a control at its collocation points only, so IPOPT may return an angle that
differs by a multiple of 2 pi from one point to the next: every point is as good as its
neighbours, but the polynomial through them swings through whole turns and a replay of
it is another control (orbit raising: J -1.26 replayed for the solve's -1.5253). A
control whose every function (the desensitized dynamics, the running cost and penalty,
the path constraints, the terminal conditions) is the same at u and u + 2 pi, at the
solution's own points, is unwrapped: its values shifted by whole turns so that no two
neighbouring points differ by more than pi, where that keeps them within its bounds.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from .._model.augmented import Desensitized

PERIOD = 2 * np.pi
SAME = 1e-10  # relative: the functions agree at u and u + 2 pi to about rounding


def periodic_controls(augmented: Desensitized, Z: np.ndarray, U: np.ndarray,
                      P: np.ndarray, times: np.ndarray) -> list[int]:
    """The controls whose functions are 2 pi periodic at the points (Z at the collocation
    points, U, p, the times): those a whole turn changes nothing for."""
    problem = augmented.problem
    if not (np.all(np.isfinite(Z)) and np.all(np.isfinite(U))):
        return []
    points = U.shape[1]
    outputs = [augmented.z_dot, problem.running, augmented.penalty,
               *[c.expression for c in problem.path_constraints],
               augmented.terminal_residual, augmented.terminal_penalty]
    function = cs.Function("periodic_check", [augmented.z, problem.u, problem.p, problem.t],
                           [cs.vertcat(*outputs)]).map(points)
    arguments = (Z, U, np.tile(P[:, None], (1, points)), times)
    reference = np.asarray(function(*arguments))
    size = 1.0 + np.abs(reference)
    found = []
    for i in range(problem.m):
        if not np.any(cs.depends_on(cs.vertcat(*outputs), problem.u[i])):
            continue  # a control nothing reads is nobody's angle
        same = True
        for turn in (PERIOD, -PERIOD):
            shifted = U.copy()
            shifted[i] += turn
            values = np.asarray(function(Z, shifted, *arguments[2:]))
            if not np.all(np.abs(values - reference) <= SAME * size):
                same = False
                break
        if same:
            found.append(i)
    return found


def unwrapped(U: np.ndarray, periodic: list[int], lower: np.ndarray,
              upper: np.ndarray) -> np.ndarray:
    """U with each periodic control's values (in time order) shifted by whole turns so that
    neighbours differ by at most pi, the whole row moved by the turns that bring its mean
    nearest its original one, and kept as it was where that leaves its bounds."""
    if not periodic:
        return U
    U = U.copy()
    for i in periodic:
        row = np.unwrap(U[i], period=PERIOD)
        row -= PERIOD * np.round((row.mean() - U[i].mean()) / PERIOD)
        if np.all(row >= lower[i]) and np.all(row <= upper[i]):
            U[i] = row
    return U
