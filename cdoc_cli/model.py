"""Validated specification -> the optimal control problem as CasADi functions."""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from .expr import split_relation, to_casadi
from .spec import ProblemSpec


@dataclass
class Model:
    """The original problem: x' = f(x, u, p, t), J = phi(x(tf), p, tf) + integral of L."""

    spec: ProblemSpec
    states: list[str]
    controls: list[str]
    parameters: list[str]
    x: cs.SX
    u: cs.SX
    p: cs.SX
    t: cs.SX
    f: cs.SX
    running: cs.SX
    terminal: cs.SX
    weights: cs.SX
    terminal_constraints: list[cs.SX] = field(default_factory=list)
    path_constraints: list[tuple[cs.SX, float, float]] = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def m(self) -> int:
        return len(self.controls)

    @property
    def l(self) -> int:  # noqa: E743 - the paper's parameter count
        return len(self.parameters)

    @property
    def t0(self) -> float:
        return self.spec.time.initial

    @property
    def tf(self) -> float:
        return self.spec.time.final

    @property
    def p0(self) -> np.ndarray:
        return np.array([self.spec.parameters[q].nominal for q in self.parameters])

    @property
    def x0(self) -> np.ndarray:
        """Initial states; NaN where x(t0) is free."""
        return np.array([_or_nan(self.spec.states[s].initial) for s in self.states])

    def ode_function(self) -> cs.Function:
        """(x, u, p, t) -> (f, L): what a replay integrates."""
        return cs.Function("ode", [self.x, self.u, self.p, self.t], [self.f, self.running],
                           ["x", "u", "p", "t"], ["xdot", "L"])

    def terminal_function(self) -> cs.Function:
        """(x(tf), p) -> phi."""
        return cs.Function("phi", [self.x, self.p], [cs.substitute(self.terminal, self.t,
                                                                    self.tf)], ["x", "p"],
                           ["phi"])


def _or_nan(value):
    return np.nan if value is None else float(value)


def build_model(spec: ProblemSpec) -> Model:
    """Turn the expressions of a validated spec into CasADi symbols and functions."""
    states, controls, parameters = list(spec.states), list(spec.controls), list(spec.parameters)
    x = cs.vertcat(*[cs.SX.sym(name) for name in states])
    u = cs.vertcat(*[cs.SX.sym(name) for name in controls])
    p = cs.vertcat(*[cs.SX.sym(name) for name in parameters])
    t = cs.SX.sym("t")
    symbols = {name: x[i] for i, name in enumerate(states)}
    symbols.update({name: u[i] for i, name in enumerate(controls)})
    symbols.update({name: p[i] for i, name in enumerate(parameters)})
    symbols.update({name: value for name, value in spec.constants.items()})
    symbols["t"] = t

    def sx(text):
        return cs.SX(to_casadi(text, symbols))

    f = cs.vertcat(*[sx(spec.dynamics[s]) for s in states])
    weights = cs.vertcat(*[sx(spec.weight(q)) for q in parameters])
    terminal_constraints = []
    for text in spec.constraints.terminal:
        left, _, right = split_relation(text, ("==",))
        terminal_constraints.append(sx(left) - sx(right))
    path_constraints = []
    for text in spec.constraints.path:
        left, op, right = split_relation(text, ("<=", ">="))
        g = sx(left) - sx(right)
        path_constraints.append((g, -np.inf, 0.0) if op == "<=" else (g, 0.0, np.inf))
    return Model(spec=spec, states=states, controls=controls, parameters=parameters,
                 x=x, u=u, p=p, t=t, f=f, running=sx(spec.cost.running),
                 terminal=sx(spec.cost.terminal), weights=weights,
                 terminal_constraints=terminal_constraints, path_constraints=path_constraints)
