"""The desensitized problem every method builds (formulations/) and every transcription
solves: dynamic states z = [x, extra], parameters held at p0 (desensitize.py says what
each method adds)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as cs

from .formulations import METHODS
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
    final_values: dict[int, float] = field(default_factory=dict)  # extra index -> at tf
    # extra index -> the state whose scale it takes (a copy of x flown at other p)
    scale_like: dict[int, int] = field(default_factory=dict)
    counted_states: list[str] = field(default_factory=list)  # the method's state count
    stop_factor: cs.SX | None = None  # c of the stopping-condition adjoint (free tf, stop)
    stop_values: cs.SX | None = None  # [lambda; mu](tf) = [phi_x; phi_p] - c [s_x; s_p]
    # the method's read-outs, as rows of z = [x, extra]: where the co-states of the
    # parameters (mu, whose value at t0 is dJ/dp) and of the states (lambda) are, if any
    mu_rows: list[int] = field(default_factory=list)
    lambda_rows: list[int] = field(default_factory=list)
    # the added states along a path, as a transcription's first guess: (times, path) ->
    # (extra states, len(times)), path(t) -> (x, u); None: zero (the default)
    guess_extra: Callable[..., Any] | None = None
    # the margins' rows (margins.py), (label, expression <= 0): along the path in
    # (z, u, p, t), at tf in (z(tf), u(tf), p, t = tf)
    robust_path: list[tuple[str, cs.SX]] = field(default_factory=list)
    robust_terminal: list[tuple[str, cs.SX]] = field(default_factory=list)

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



def state_weights(model: Problem, settings: dict) -> cs.DM:
    """Row weights r: 1 for every state unless some are named, then 0 for the others."""
    weights = settings.get("state_weights")
    return cs.DM([1.0 if weights is None else weights.get(s, 0.0) for s in model.states])
