"""Feedback-aware desensitization (Georgia Tech DCSL's feedback DOC): the TV-LQR Riccati
matrix P and the closed-loop sensitivity S as states, penalising the expected tracking
cost of the closed loop to first order.

With A = df/dx, B = df/du, f_p = df/dp at the NLP's path and p0, the tracking weights
Q, R, Qf of the file's `feedback` block and K = R^-1 B'P:

    -P' = A'P + PA - P B R^-1 B'P + Q,  P(tf) = Qf   (P symmetric: n(n + 1)/2 states)
     S' = (A - B K) S + f_p,            S(t0) = 0    (n x l states)

and the penalty alpha [integral of tr((Q + K'RK) S Sigma S') dt + tr(Qf S(tf) Sigma S(tf)')],
Sigma = diag(w_q Var p_q): with unit weights, the closed loop's mean `track` over the
draws, to first order in the spread (docs/closed-loop.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from ..augmented import Desensitized
from ..problem import FeedbackWeights, Problem


@dataclass(frozen=True)
class Riccati:
    """The TV-LQR Riccati matrix P as states (its upper triangle), and the gain it makes."""

    pairs: list[tuple[int, int]]  # (i, j), i <= j: the entries of P that are states
    names: list[str]  # P_<a>_<b>
    upper: cs.SX  # the states, in the order of pairs
    P: cs.SX  # (n, n), symmetric, in those states
    P_dot: cs.SX  # the states' rates, in the order of pairs
    K: cs.SX  # (m, n) = R^-1 B' P
    final: np.ndarray  # P(tf) = Qf, in the order of pairs


def riccati(model: Problem, weights: FeedbackWeights, prefix: str = "P") -> Riccati:
    """-P' = A'P + PA - P B R^-1 B'P + Q, P(tf) = Qf, along the problem's (x, u, p0, t)."""
    n = model.n
    pairs = [(i, j) for i in range(n) for j in range(i, n)]
    names = [f"{prefix}_{model.states[i]}_{model.states[j]}" for i, j in pairs]
    upper = cs.vertcat(*[cs.SX.sym(name) for name in names])
    P = cs.SX(n, n)
    for index, (i, j) in enumerate(pairs):
        P[i, j] = upper[index]
        P[j, i] = upper[index]
    Q, R = cs.DM(weights.Q), cs.DM(weights.R)
    R_inv = cs.DM(cs.inv(R))
    A = cs.jacobian(model.f, model.x)
    B = cs.jacobian(model.f, model.u)
    K = cs.mtimes([R_inv, B.T, P])
    P_dot = -(cs.mtimes(A.T, P) + cs.mtimes(P, A) - cs.mtimes([P, B, R_inv, B.T, P]) + Q)
    return Riccati(pairs, names, upper, P, cs.vertcat(*[P_dot[i, j] for i, j in pairs]), K,
                   np.array([float(weights.Qf[i, j]) for i, j in pairs]))


def build(model: Problem, settings: dict) -> Desensitized:
    """The Riccati matrix and closed-loop sensitivity as states, the expected tracking
    cost as the penalty."""
    weights = model.feedback
    if weights is None:
        raise ValueError("desensitize.method feedback needs the feedback block")
    n, l = model.n, model.l
    law = riccati(model, weights)
    pairs, names, upper, K = law.pairs, law.names, law.upper, law.K
    sensitivity_names = [f"S_{model.states[i]}_{model.parameters[q]}" for q in range(l)
                         for i in range(n)]
    S = cs.reshape(cs.vertcat(*[cs.SX.sym(name) for name in sensitivity_names]), n, l)
    Q, R, Qf = (cs.DM(weights.Q), cs.DM(weights.R), cs.DM(weights.Qf))
    A = cs.jacobian(model.f, model.x)
    B = cs.jacobian(model.f, model.u)
    S_dot = cs.mtimes(A - cs.mtimes(B, K), S) + cs.jacobian(model.f, model.p)
    Sigma = cs.diag(model.weights * cs.DM(model.parameter_variance))
    spread = cs.mtimes([S, Sigma, S.T])  # first-order covariance of the tracking error
    penalty = cs.trace(cs.mtimes(Q + cs.mtimes([K.T, R, K]), spread))
    terminal = cs.trace(cs.mtimes(Qf, spread))
    extra = cs.vertcat(upper, cs.vec(S))
    rates = cs.Function("feedback_rates", [model.x, upper, cs.vec(S), model.u, model.p, model.t],
                        [law.P_dot, cs.vec(S_dot)])

    def guess(times, path):
        """P integrated backwards from Qf and S forwards from 0 along the guessed path
        (x, u) = path(t): a consistent start, where zeros would leave the Riccati
        equation's boundary layer at tf to IPOPT."""
        from scipy.integrate import solve_ivp

        p0 = model.p0
        count = len(pairs)
        final = law.final

        def backwards(t, y):
            x, u = path(t)
            return np.asarray(rates(x, y, np.zeros(n * l), u, p0, t)[0]).ravel()

        backward = solve_ivp(backwards, (times[-1], times[0]), final, method="LSODA",
                             dense_output=True, rtol=1e-8, atol=1e-10)

        def forward(t, y):
            x, u = path(t)
            return np.asarray(rates(x, backward.sol(t), y, u, p0, t)[1]).ravel()

        onward = solve_ivp(forward, (times[0], times[-1]), np.zeros(n * l), method="LSODA",
                           dense_output=True, rtol=1e-8, atol=1e-10)
        if not (backward.success and onward.success):
            return np.zeros((count + n * l, times.size))
        return np.vstack([backward.sol(times), onward.sol(times)])

    return Desensitized(
        problem=model, method="feedback", extra=extra,
        extra_dot=cs.vertcat(law.P_dot, cs.vec(S_dot)),
        extra_names=[*names, *sensitivity_names], penalty=penalty,
        terminal_penalty=terminal,
        terminal_residual=upper - cs.vertcat(*[Qf[i, j] for i, j in pairs]),
        initial_values={len(pairs) + k: 0.0 for k in range(n * l)},
        counted_states=[*model.states, *model.parameters, *names, *sensitivity_names],
        guess_extra=guess)
