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

`METHODS` is the registry: one `Method` entry per formulation holds its name, builder, the
keys it accepts under `desensitize` (the schema refuses them under another method), its
state count, how `show` describes it and how dJ/dp is obtained. Adding a method is one
entry and its builder here, and its tests.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as cs

from .problem import Problem


@dataclass
class Desensitized:
    """A desensitized problem: dynamic states z = [x, extra], parameters held at p0."""

    problem: Problem
    method: str
    extra: cs.SX  # the states added to x
    extra_dot: cs.SX
    extra_names: list[str]
    penalty: cs.SX  # running penalty before alpha, in (x, extra, u, p, t)
    terminal_penalty: cs.SX  # penalty at tf before alpha, in (x(tf), extra(tf), p, t = tf)
    terminal_residual: cs.SX  # == 0 at tf, in (x(tf), extra(tf), u(tf), p, t = tf)
    initial_values: dict[int, float] = field(default_factory=dict)  # extra index -> value
    counted_states: list[str] = field(default_factory=list)  # the method's state count
    stop_factor: cs.SX | None = None  # c of the stopping-condition adjoint (free tf, stop)
    stop_values: cs.SX | None = None  # [lambda; mu](tf) = [phi_x; phi_p] - c [s_x; s_p]

    @property
    def z(self) -> cs.SX:
        return cs.vertcat(self.problem.x, self.extra)

    @property
    def z_dot(self) -> cs.SX:
        return cs.vertcat(self.problem.f, self.extra_dot)

    @property
    def costate_names(self) -> list[str]:
        """Names of the added states (co-states for C-DOC), in the order of `extra`."""
        return self.extra_names

    @property
    def state_names(self) -> list[str]:
        """Every state of the method, as the paper counts them."""
        return self.counted_states

    @property
    def state_count(self) -> int:
        return len(self.state_names)

    @property
    def has_costates(self) -> bool:
        return METHODS[self.method].has_costates

    def dynamics_function(self) -> cs.Function:
        """(z, u, p, t) -> (z', L, penalty) at one time point, its repeated subexpressions
        shared (the co-states differentiate f, and a file repeats what it cannot name: the
        hang glider's relative airspeed appears eight times), which halves the function
        the collocation NLP inlines at every point."""
        m = self.problem
        return cs.Function("desensitized_dynamics", [self.z, m.u, m.p, m.t],
                           cs.cse([self.z_dot, m.running, self.penalty]),
                           ["z", "u", "p", "t"], ["zdot", "L", "penalty"])

    def terminal_function(self) -> cs.Function:
        """(z(tf), u(tf), p, tf) -> (residual, terminal penalty)."""
        m = self.problem
        return cs.Function("desensitized_terminal", [self.z, m.u, m.p, m.t],
                           [self.terminal_residual, self.terminal_penalty])



def augment(model: Problem, settings: dict | None = None) -> Desensitized:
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
        stop_values=values)


def _state_weights(model: Problem, settings: dict) -> cs.DM:
    """Row weights r: 1 for every state unless some are named, then 0 for the others."""
    weights = settings.get("state_weights")
    return cs.DM([1.0 if weights is None else weights.get(s, 0.0) for s in model.states])


def sensitivity_matrix(model: Problem, settings: dict) -> Desensitized:
    """Seywald and Kumar: Phi(tf, t) = dx~(tf)/dx~(t) backwards from the identity."""
    n, l = model.n, model.l
    names = [*model.states, *model.parameters]
    size = n + l
    Phi = cs.SX.sym("Phi", size, size)
    x_tilde = cs.vertcat(model.x, model.p)
    A = cs.jacobian(cs.vertcat(model.f, cs.SX.zeros(l)), x_tilde)
    Phi_dot = -cs.mtimes(Phi, A)
    rows = cs.vertcat(_state_weights(model, settings), cs.DM.zeros(l))  # p(tf) rows constant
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


def sensitivity_function(model: Problem, settings: dict) -> Desensitized:
    """Trajectory sensitivities S = dx/dp from S(t0) = 0, penalised along the path or at tf."""
    n, l = model.n, model.l
    S = cs.SX.sym("S", n, l)
    S_dot = cs.mtimes(cs.jacobian(model.f, model.x), S) + cs.jacobian(model.f, model.p)
    weights = cs.mtimes(_state_weights(model, settings), model.weights.T)  # r_i w_q(t)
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


@dataclass(frozen=True)
class Method:
    """One desensitization formulation, as the rest of cdoc sees it."""

    name: str
    build: Callable[[Problem, dict], Desensitized]
    keys: tuple[str, ...]  # keys under `desensitize` it takes besides weights and alpha
    extra_states: Callable[[int, int], int]  # (n, l) -> states the NLP adds to x
    count: str  # its state count as the paper writes it
    title: str  # what its added equations are, for `show`
    dJ_dp: str  # "costates": mu(t0); "replay": central difference of the replayed cost
    free_time: bool = False  # takes a free final time (time.final as a mapping)

    @property
    def has_costates(self) -> bool:
        """mu(t0) is dJ/dp (C-DOC), and `cdoc check` applies."""
        return self.dJ_dp == "costates"


@dataclass(frozen=True)
class Key:
    """A key under `desensitize` that some methods take; the schema is made from these."""

    name: str
    kind: str  # "state weights": a number >= 0 per declared state; "flag": true or false
    unused: object  # the value that means "not given" (its default)
    meaning: str


KEYS = (
    Key("state_weights", "state weights", None, "row weights r of the final states (all 1 "
        "when omitted, 0 for a state not named)"),
    Key("perturbation_weights", "state weights", {}, "column weights c for perturbations "
        "of x_s(t) (0 for a state not named)"),
    Key("final_only", "flag", False, "penalise the sensitivities at tf only"),
)
KEY_DEFAULTS = {key.name: key.unused for key in KEYS}

METHODS: dict[str, Method] = {method.name: method for method in (
    Method("costate", augment, (), lambda n, l: n + l, "2(n + l)",
           "co-state equations (lambda' = -dH/dx, mu' = -dH/dp)", "costates", True),
    Method("sensitivity-matrix", sensitivity_matrix,
           ("state_weights", "perturbation_weights"), lambda n, l: (n + l) ** 2,
           "(n + l)^2 + n + l",
           "transition matrix Phi(tf, t), backwards: d/dt Phi = -Phi df~/dx~", "replay"),
    Method("sensitivity-function", sensitivity_function, ("state_weights", "final_only"),
           lambda n, l: n * l, "n + n l",
           "trajectory sensitivities S = dx/dp: S' = f_x S + f_p", "replay"),
)}


def desensitize(problem: Problem, method: str, settings: dict | None = None) -> Desensitized:
    """The desensitized problem of `method` with its `settings` (keys of KEY_DEFAULTS)."""
    return METHODS[method].build(problem, settings or {})
