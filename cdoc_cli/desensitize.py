"""Model -> the augmented C-DOC problem of the paper (section 3).

The parameters p are elevated to states with p' = 0 held at p0; the co-states of x and p
join the state vector with the adjoint equations derived by automatic differentiation:

    H = L + lambda^T f,   lambda' = -dH/dx,   mu' = -dH/dp,
    lambda(tf) = dphi/dx,  mu(tf) = dphi/dp,

and the running cost gains alpha * sum_q w_q(t) mu_q^2. The collocation NLP carries
z = [x, lambda, mu] as variables and p as fixed NLP parameters (p' = 0, p(t0) = p0 makes
them constants), so `state_names` lists all 2(n + l) states of the paper's count.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from .model import Model


@dataclass
class Augmented:
    """The C-DOC problem: dynamic states z = [x, lambda, mu], parameters held at p0."""

    model: Model
    lam: cs.SX
    mu: cs.SX
    lam_dot: cs.SX
    mu_dot: cs.SX
    lam_final: cs.SX  # dphi/dx at (x(tf), p)
    mu_final: cs.SX  # dphi/dp at (x(tf), p)
    penalty: cs.SX  # sum_q w_q(t) mu_q^2, before alpha

    @property
    def z(self) -> cs.SX:
        return cs.vertcat(self.model.x, self.lam, self.mu)

    @property
    def z_dot(self) -> cs.SX:
        return cs.vertcat(self.model.f, self.lam_dot, self.mu_dot)

    @property
    def costate_names(self) -> list[str]:
        return ([f"lambda_{s}" for s in self.model.states]
                + [f"mu_{q}" for q in self.model.parameters])

    @property
    def state_names(self) -> list[str]:
        """All states of the augmented problem, the paper's 2(n + l)."""
        m = self.model
        return [*m.states, *m.parameters, *self.costate_names]

    @property
    def state_count(self) -> int:
        return len(self.state_names)

    def dynamics_function(self) -> cs.Function:
        """(z, u, p, t) -> (z', L, penalty) at one time point."""
        m = self.model
        return cs.Function("cdoc_dynamics", [self.z, m.u, m.p, m.t],
                           [self.z_dot, m.running, self.penalty],
                           ["z", "u", "p", "t"], ["zdot", "L", "penalty"])


def augment(model: Model) -> Augmented:
    """Build the co-state equations and the penalty of the C-DOC problem."""
    lam = cs.vertcat(*[cs.SX.sym(f"lambda_{s}") for s in model.states])
    mu = cs.vertcat(*[cs.SX.sym(f"mu_{q}") for q in model.parameters])
    hamiltonian = model.running + cs.dot(lam, model.f)
    lam_dot = -cs.gradient(hamiltonian, model.x)
    mu_dot = -cs.gradient(hamiltonian, model.p)
    phi = cs.substitute(model.terminal, model.t, model.tf)
    lam_final = cs.gradient(phi, model.x)
    mu_final = cs.gradient(phi, model.p)
    penalty = cs.sum1(model.weights * mu**2)
    return Augmented(model=model, lam=lam, mu=mu, lam_dot=lam_dot, mu_dot=mu_dot,
                     lam_final=lam_final, mu_final=mu_final, penalty=penalty)
