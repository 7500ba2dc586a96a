"""The optimal control problem with uncertain parameters, explicit: what the numerics need.

x' = f(x, u, p, t) on [t0, tf], J = phi(x(tf), p, tf) + integral of L(x, u, p, t) dt, with
tf fixed or free (then between bounds, and optionally set by a stopping condition s = 0),
bounds, fixed initial and final values, guesses, labelled constraints, the nominal
parameters p0 and the desensitization weights w(t). `build_problem` makes it once from
a validated spec; nothing below this module (desensitize, radau, simulate,
fastreplay, verify) reads the spec. How the problem is discretised is not its business.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as cs
import numpy as np

from .expr import TERMINAL_RELATIONS, relation_bounds, split_relation, to_casadi

if TYPE_CHECKING:
    from .spec import ProblemSpec

Guess = float | tuple[float, float]  # a constant, or linear in time from start to end


MAX_REPLAY_SPAN = 10.0  # a replay that has not stopped ends by t0 + 10 (tf - t0)


@dataclass(frozen=True)
class TerminalConstraint:
    """lower <= psi(x(tf), p, tf) <= upper: an equality (both 0) or an inequality (one
    of them infinite); `label` is the relation as the user wrote it."""

    label: str
    expression: cs.SX
    lower: float = 0.0
    upper: float = 0.0
    name: str = ""  # c1, c2, ...: constraints.path in order, then constraints.terminal
    margin: float = 0.0  # k: the limit holds by k first-order standard deviations


@dataclass(frozen=True)
class PathConstraint:
    """lower <= g(x, u, p, t) <= upper along the path."""

    label: str
    expression: cs.SX
    lower: float
    upper: float
    name: str = ""  # c1, c2, ...: constraints.path in order, then constraints.terminal
    margin: float = 0.0  # k: the limit holds by k first-order standard deviations


@dataclass(frozen=True)
class FeedbackWeights:
    """The tracking weights of a feedback law (feedback:): Q (n, n) >= 0, R (m, m) > 0,
    Qf (n, n) >= 0, and whether the law is clipped at the controls' bounds."""

    Q: np.ndarray
    R: np.ndarray
    Qf: np.ndarray
    saturate: bool = True


@dataclass
class Problem:
    """The original problem; p enters as the nominal p0 (the uncertain parameters)."""

    name: str
    title: str
    states: list[str]
    controls: list[str]
    parameters: list[str]
    x: cs.SX
    u: cs.SX
    p: cs.SX
    t: cs.SX
    f: cs.SX
    running: cs.SX
    terminal: cs.SX  # phi, in x (final values), p and t (= tf)
    weights: cs.SX  # w_q(t), the diagonal of Q(t) before alpha
    t0: float
    tf: float
    p0: np.ndarray
    x0: np.ndarray  # fixed initial values, NaN where x(t0) is free
    xf: np.ndarray  # fixed final values, NaN where x(tf) is free
    state_lower: np.ndarray  # path bounds, -inf / inf where none
    state_upper: np.ndarray
    control_lower: np.ndarray
    control_upper: np.ndarray
    state_guess: list[Guess]
    control_guess: list[Guess]
    terminal_constraints: list[TerminalConstraint] = field(default_factory=list)
    path_constraints: list[PathConstraint] = field(default_factory=list)
    free_time: bool = False  # tf is a decision variable; then `tf` is its guess
    tf_lower: float = np.nan
    tf_upper: float = np.nan
    replay_limit: float = np.nan  # free time: where an event-stopped replay gives up
    # t0 is a decision variable (a phase after a free join, phases.py); then `t0` is its guess
    free_start: bool = False
    t0_lower: float = np.nan
    t0_upper: float = np.nan
    stop: cs.SX | None = None  # s(x, p, t): a replay ends at its first zero after t0
    feedback: FeedbackWeights | None = None  # the tracking law of closed-loop replays
    # Var p_q of the Monte-Carlo distribution: (high - low)^2 / 12 uniform, std^2 normal
    parameter_variance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dispersion: dict[str, float] = field(default_factory=dict)  # state -> 3 sigma at tf
    margin_loop: str = "open"  # whose spread a margin bounds: the open loop or the feedback's
    margin_method: str = "linear"  # first-order sigma_g, or the flights at p0 +- k sigma
    # the file's `scale:` of each state and control, NaN where the NLP scales it itself
    state_scale: np.ndarray | None = None
    control_scale: np.ndarray | None = None

    def replay_end(self, tf: float) -> float:
        """Where a replay that has not reached its stop gives up (status `no_stop`): the
        problem's replay limit (time.final.upper, or t0 + 3 (guess - t0) without one), but
        never past t0 + MAX_REPLAY_SPAN (tf - t0), tf the solved final time."""
        return max(tf, min(self.replay_limit, self.t0 + MAX_REPLAY_SPAN * (tf - self.t0)))

    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def m(self) -> int:
        return len(self.controls)

    @property
    def l(self) -> int:  # noqa: E743 - the paper's parameter count
        return len(self.parameters)

    def ode_function(self) -> cs.Function:
        """(x, u, p, t) -> (f, L): what a replay integrates."""
        return cs.Function("ode", [self.x, self.u, self.p, self.t], [self.f, self.running],
                           ["x", "u", "p", "t"], ["xdot", "L"])

    def terminal_function(self, tf: float | None = None) -> cs.Function:
        """(x(tf), p) -> phi at the final time `tf` (default: the problem's tf, which for
        a free final time is its guess: pass the solved one)."""
        final = self.tf if tf is None else float(tf)
        return cs.Function("phi", [self.x, self.p], [cs.substitute(self.terminal, self.t,
                                                                    final)], ["x", "p"],
                           ["phi"])

    def terminal_function_of_time(self) -> cs.Function:
        """(x(tf), p, tf) -> phi, for a free final time."""
        return cs.Function("phi", [self.x, self.p, self.t], [self.terminal])

    def stop_function(self) -> cs.Function:
        """(x, p, t) -> s, the stopping condition (free final time with `stop` only)."""
        assert self.stop is not None, "a stop function needs time.stop"
        return cs.Function("stop", [self.x, self.p, self.t], [self.stop])

    def stop_rate_function(self) -> cs.Function:
        """(x, u, p, t) -> sdot = s_x f + s_t."""
        return cs.Function("stop_rate", [self.x, self.u, self.p, self.t], [self.stop_rate])

    @property
    def stop_rate(self) -> cs.SX:
        """ds/dt along the path, s_x f + s_t, in (x, u, p, t)."""
        assert self.stop is not None, "a stop rate needs time.stop"
        return cs.mtimes(cs.jacobian(self.stop, self.x), self.f) + cs.jacobian(self.stop,
                                                                               self.t)

    @property
    def cost_sees_parameters(self) -> bool:
        """Whether J of a fixed control can depend on p: through L or phi directly, through
        the states they read (which p drives), or through a stop that moves tf. When it
        cannot, mu = 0 for every control and desensitizing J changes nothing (a transfer
        to fixed final states costed by the control alone: the miss is not part of J)."""
        terms = cs.vertcat(self.running, self.terminal)
        return self.stop is not None or cs.depends_on(terms, cs.vertcat(self.x, self.p))

    @property
    def cost_rate_at_stop(self) -> cs.SX:
        """d/dt of phi + the running cost accrued, phi_x f + phi_t + L, in (x, u, p, t):
        how fast J grows when a replay runs on past its final time."""
        return (cs.mtimes(cs.jacobian(self.terminal, self.x), self.f)
                + cs.jacobian(self.terminal, self.t) + self.running)


def _value(number) -> float:
    return np.nan if number is None else float(number)


def _bound(number, default: float) -> float:
    return default if number is None else float(number)


def _state_guess(state) -> Guess:
    if state.guess is not None:
        return state.guess
    if state.initial is not None and state.final is not None:
        return (state.initial, state.final)
    if state.initial is not None:
        return state.initial
    if state.final is not None:
        return state.final
    return 0.0


def build_problem(spec: ProblemSpec) -> Problem:
    """Turn a validated spec into the explicit problem (CasADi symbols and numbers)."""
    states, controls, parameters = list(spec.states), list(spec.controls), list(spec.parameters)
    x = cs.vertcat(*[cs.SX.sym(name) for name in states])
    u = cs.vertcat(*[cs.SX.sym(name) for name in controls])
    p = cs.vertcat(*[cs.SX.sym(name) for name in parameters])
    t = cs.SX.sym("t")
    symbols: dict[str, cs.SX | float] = {name: x[i] for i, name in enumerate(states)}
    symbols.update({name: u[i] for i, name in enumerate(controls)})
    symbols.update({name: p[i] for i, name in enumerate(parameters)})
    symbols.update({name: value for name, value in spec.constants.items()})
    symbols["t"] = t

    def sx(text):
        return cs.SX(to_casadi(text, symbols))

    for name, text in spec.definitions.items():  # in order: each may use those above
        symbols[name] = sx(text)

    path_constraints = []
    for limit in spec.constraints.path_limits():
        left, op, right = split_relation(limit.constraint, ("<=", ">=", "=="))
        path_constraints.append(PathConstraint(limit.constraint, sx(left) - sx(right),
                                               *relation_bounds(op), name=str(limit.name),
                                               margin=limit.margin))
    terminal_constraints = []
    for limit in spec.constraints.terminal_limits():
        left, op, right = split_relation(limit.constraint, TERMINAL_RELATIONS)
        terminal_constraints.append(TerminalConstraint(limit.constraint, sx(left) - sx(right),
                                                       *relation_bounds(op),
                                                       name=str(limit.name),
                                                       margin=limit.margin))
    state_specs = [spec.states[s] for s in states]
    control_specs = [spec.controls[c] for c in controls]
    return Problem(
        name=spec.name, title=spec.display_title, states=states, controls=controls,
        parameters=parameters, x=x, u=u, p=p, t=t,
        f=cs.vertcat(*[sx(spec.dynamics[s]) for s in states]),
        running=sx(spec.cost.running), terminal=sx(spec.cost.terminal),
        weights=cs.vertcat(*[sx(spec.weight(q)) for q in parameters]),
        t0=float(spec.time.initial), tf=float(spec.time.final_guess),
        p0=np.array([spec.parameters[q].nominal for q in parameters]),
        x0=np.array([_value(s.initial) for s in state_specs]),
        xf=np.array([_value(s.final) for s in state_specs]),
        state_lower=np.array([_bound(s.lower, -np.inf) for s in state_specs]),
        state_upper=np.array([_bound(s.upper, np.inf) for s in state_specs]),
        control_lower=np.array([_bound(c.lower, -np.inf) for c in control_specs]),
        control_upper=np.array([_bound(c.upper, np.inf) for c in control_specs]),
        state_guess=[_state_guess(s) for s in state_specs],
        control_guess=[c.guess if c.guess is not None else 0.0 for c in control_specs],
        terminal_constraints=terminal_constraints, path_constraints=path_constraints,
        free_time=spec.time.free, tf_lower=spec.time.final_lower,
        tf_upper=spec.time.final_upper, replay_limit=spec.time.replay_limit,
        stop=sx(spec.time.stop) if spec.time.stop is not None else None,
        feedback=_feedback(spec, states, controls),
        dispersion=dict(spec.constraints.dispersion),
        margin_loop=spec.constraints.margin_loop,
        margin_method=spec.constraints.margin_method,
        parameter_variance=np.array([_variance(spec, spec.parameters[q]) for q in parameters]),
        state_scale=np.array([_value(s.scale) for s in state_specs]),
        control_scale=np.array([_value(c.scale) for c in control_specs]))


def _variance(spec: ProblemSpec, parameter) -> float:
    if spec.montecarlo.distribution == "uniform":
        low, high = parameter.range
        return (high - low) ** 2 / 12.0
    return float(parameter.std) ** 2


def _feedback(spec: ProblemSpec, states: list[str], controls: list[str]
              ) -> FeedbackWeights | None:
    from .spec import weight_matrix

    feedback = spec.feedback
    if feedback is None:
        return None
    return FeedbackWeights(Q=weight_matrix(feedback.Q, states),
                           R=weight_matrix(feedback.R, controls),
                           Qf=weight_matrix(feedback.Qf, states), saturate=feedback.saturate)
