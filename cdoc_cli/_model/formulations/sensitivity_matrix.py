"""Seywald and Kumar's desensitization of the final state by its transition matrix."""

from __future__ import annotations

import casadi as cs

from ..augmented import Desensitized, state_weights
from ..problem import Problem


def build(model: Problem, settings: dict) -> Desensitized:
    """Seywald and Kumar: Phi(tf, t) = dx~(tf)/dx~(t) backwards from the identity."""
    n, l = model.n, model.l
    names = [*model.states, *model.parameters]
    size = n + l
    Phi = cs.SX.sym("Phi", size, size)
    x_tilde = cs.vertcat(model.x, model.p)
    A = cs.jacobian(cs.vertcat(model.f, cs.SX.zeros(l)), x_tilde)
    Phi_dot = -cs.mtimes(Phi, A)
    rows = cs.vertcat(state_weights(model, settings), cs.DM.zeros(l))  # p(tf) rows constant
    perturbation = settings.get("perturbation_weights") or {}
    columns = cs.vertcat(cs.DM([perturbation.get(s, 0.0) for s in model.states]),
                         model.weights)
    penalty = cs.sum1(cs.sum2(cs.mtimes(cs.diag(rows), Phi**2) * cs.repmat(columns.T, size, 1)))
    flat = cs.vec(Phi)  # column-major: entry (i, j) at j * size + i
    extra_names = [f"Phi_{names[i]}_{names[j]}" for j in range(size) for i in range(size)]
    return Desensitized(
        problem=model, method="sensitivity-matrix", extra=flat, extra_dot=cs.vec(Phi_dot),
        extra_names=extra_names, penalty=penalty, terminal_penalty=cs.SX(0.0),
        terminal_residual=flat - cs.vec(cs.DM.eye(size)),
        counted_states=[*names, *extra_names])
