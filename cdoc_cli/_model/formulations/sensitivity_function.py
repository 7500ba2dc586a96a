"""Trajectory sensitivities S = dx/dp as states, penalised along the path or at tf."""

from __future__ import annotations

import casadi as cs

from ..augmented import Desensitized, state_weights
from ..problem import Problem


def build(model: Problem, settings: dict) -> Desensitized:
    """Trajectory sensitivities S = dx/dp from S(t0) = 0, penalised along the path or at tf."""
    n, l = model.n, model.l
    S = cs.SX.sym("S", n, l)
    S_dot = cs.mtimes(cs.jacobian(model.f, model.x), S) + cs.jacobian(model.f, model.p)
    weights = cs.mtimes(state_weights(model, settings), model.weights.T)  # r_i w_q(t)
    weighted = cs.sum1(cs.sum2(weights * S**2))
    flat = cs.vec(S)
    extra_names = [f"d{model.states[i]}_d{model.parameters[q]}" for q in range(l)
                   for i in range(n)]
    final_only = bool(settings.get("final_only"))
    terminal = weighted if final_only else cs.SX(0.0)
    return Desensitized(
        problem=model, method="sensitivity-function", extra=flat, extra_dot=cs.vec(S_dot),
        extra_names=extra_names, penalty=cs.SX(0.0) if final_only else weighted,
        terminal_penalty=terminal, terminal_residual=cs.SX(0, 1),
        initial_values={i: 0.0 for i in range(n * l)},
        counted_states=[*model.states, *extra_names])  # the paper's n + n l: p not needed
