"""C-DOC, the paper's method: co-states of x and p as states, alpha * sum_q w_q mu_q^2."""

from __future__ import annotations

import casadi as cs

from ..augmented import Desensitized
from ..formulations import ShowText
from ..problem import Problem


def build(model: Problem, settings: dict | None = None) -> Desensitized:
    """C-DOC: the co-state equations and the penalty alpha * sum_q w_q mu_q^2.

    With a stopping condition s(x, p, t) = 0 that ends a replay, a perturbation moves the
    final time too, and the co-states end on Bryson and Ho's stopping-condition adjoint:
    lambda(tf) = phi_x - c s_x, mu(tf) = phi_p - c s_p, c = (phi_x f + phi_t + L) / sdot,
    sdot = s_x f + s_t, all at tf with u(tf). Without one (fixed tf, or a free tf whose
    replays end at the nominal tf), lambda(tf) = phi_x and mu(tf) = phi_p."""
    lam = cs.vertcat(*[cs.SX.sym(f"lambda_{s}") for s in model.states])
    mu = cs.vertcat(*[cs.SX.sym(f"mu_{q}") for q in model.parameters])
    hamiltonian = model.running + cs.dot(lam, model.f)
    phi = model.terminal
    residual = cs.vertcat(lam - cs.gradient(phi, model.x), mu - cs.gradient(phi, model.p))
    factor = values = None
    if model.stop is not None:
        # imposed times sdot, so that a guess with sdot = 0 is not a division by zero
        rate, cost_rate = model.stop_rate, model.cost_rate_at_stop
        factor = cost_rate / rate
        s_z = cs.vertcat(cs.gradient(model.stop, model.x), cs.gradient(model.stop, model.p))
        residual = rate * residual + cost_rate * s_z
        values = cs.vertcat(cs.gradient(phi, model.x), cs.gradient(phi, model.p)) \
            - factor * s_z
    names = [f"lambda_{s}" for s in model.states] + [f"mu_{q}" for q in model.parameters]
    return Desensitized(
        problem=model, method="costate", extra=cs.vertcat(lam, mu),
        extra_dot=cs.vertcat(-cs.gradient(hamiltonian, model.x),
                             -cs.gradient(hamiltonian, model.p)),
        extra_names=names, penalty=cs.sum1(model.weights * mu**2),
        terminal_penalty=cs.SX(0.0),
        terminal_residual=residual,
        counted_states=[*model.states, *model.parameters, *names], stop_factor=factor,
        stop_values=values, lambda_rows=list(range(model.n, 2 * model.n)),
        mu_rows=list(range(2 * model.n, 2 * model.n + model.l)))


def show(problem: Desensitized, text) -> ShowText:
    """The Hamiltonian, the transversality conditions, the penalty in mu and the paper's
    count 2(n + l) of `cdoc show`."""
    model = problem.problem
    n, l = model.n, model.l
    hamiltonian = model.running + cs.dot(problem.extra[:n], model.f)
    return ShowText(
        preamble=("", f"H = L + lambda^T f = {text(hamiltonian)}"),
        terminal_title="transversality conditions (lambda(tf) = dphi/dx, mu(tf) = dphi/dp)",
        penalty="penalty: alpha * integral of sum_q w_q(t) mu_q^2 dt, w * mu^2 = "
                f"{text(problem.penalty)}",
        count=f"augmented states 2(n + l) = 2({n} + {l}) = {problem.state_count}: "
              + ", ".join(problem.state_names))


augment = build  # the name the paper's section 3 gives it
