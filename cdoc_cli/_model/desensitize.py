"""Problem -> a desensitized optimal control problem, by one of three methods.

`costate` (default) is the paper's C-DOC (section 3): the parameters p are elevated to
states with p' = 0 held at p0, the co-states of x and p join the state vector,

    H = L + lambda^T f,   lambda' = -dH/dx,   mu' = -dH/dp,
    lambda(tf) = dphi/dx,  mu(tf) = dphi/dp,

and the running cost gains alpha * sum_q w_q(t) mu_q^2: 2(n + l) states.

`sensitivity-matrix` is Seywald and Kumar's desensitization of the final state: with
x~ = [x, p] and A = df~/dx~, the transition matrix Phi(tf, t) = dx~(tf)/dx~(t) runs in the
adjoint direction, d/dt Phi(tf, t) = -Phi(tf, t) A, Phi(tf, tf) = I (nothing inverted),
and the penalty is sum_ij r_i c_j Phi_ij^2 with r the state weights of the final states
and c the column weights (perturbation_weights of the states, weights of the
parameters): (n + l)^2 + n + l states as the paper counts them.

`sensitivity-function` is the trajectory sensitivity S = dx/dp, S' = f_x S + f_p,
S(t0) = 0, penalised as sum_iq r_i w_q S_iq^2 along the path or, with final_only, at tf
only: n + n l states (p enters as a constant, not as a state).

The collocation NLP carries z = [x, extra states] as variables and p as fixed NLP
parameters (p' = 0, p(t0) = p0 makes them constants); `state_names` lists every state of
the method's own count.

Each method is one module of `formulations` (its builder) and one entry of the registry
`formulations.METHODS`, which the schema reads without CasADi. What they build, the
`Desensitized` problem, is in augmented.py; this module's `desensitize` calls a method's
builder.
"""

from __future__ import annotations

from .augmented import Desensitized
from .formulations import METHODS
from .problem import Problem


def desensitize(problem: Problem, method: str, settings: dict | None = None) -> Desensitized:
    """The desensitized problem of `method` with its `settings` (keys of KEY_DEFAULTS)."""
    return METHODS[method].build(problem, settings or {})
