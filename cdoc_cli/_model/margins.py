"""Limits that hold for the perturbed flights, to first order (docs/robust-constraints.md).

A constraint with a margin k (`{constraint: "g <= b", margin: k}`) asks

    g + k sigma_g <= b   (and g - k sigma_g >= b for ">="),

with sigma_g(t) the first-order standard deviation of g along the path when p is drawn
with covariance Sigma (the `montecarlo` distribution's variances):

    sigma_g^2 = a Sigma a',   a = g_x S + g_p,   S = dx/dp,  S' = f_x S + f_p,  S(t0) = 0,

the open-loop sensitivity of the solved control held fixed (g_u du/dp = 0). S joins the
NLP's states (n l of them, `margin_d<s>_d<q>`) and the margin is posed without a square
root, which has no derivative where sigma_g = 0 (at t0, where S = 0):

    g <= b   and   k^2 a Sigma a' - (b - g)^2 <= 0,

the same set, smooth everywhere. `constraints.dispersion: {s: d}` asks 3 sigma of s(tf)
<= d: 9 S_s(tf) Sigma S_s(tf)' - d^2 <= 0.

The cost does not depend on S, so with cdoc's co-state convention (the sensitivity of the
cost for the solved control held fixed, no multipliers of constraints) the co-states of
S are zero and lambda, mu keep their equations: a margin moves the optimum, not the
meaning of mu.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as cs
import numpy as np

from .augmented import Desensitized
from .formulations.feedback import riccati
from .problem import PathConstraint, Problem, TerminalConstraint

DISPERSION_SIGMAS = 3.0  # constraints.dispersion bounds 3 sigma of the final state


def needs_margins(model: Problem) -> bool:
    """Whether any constraint has a margin or a final state a dispersion bound."""
    return bool(model.dispersion) or \
        any(c.margin > 0 for c in model.path_constraints) or \
        any(c.margin > 0 for c in model.terminal_constraints)


def sensitivity_names(model: Problem) -> list[str]:
    """The names of S = dx/dp's entries as states, column by column."""
    return [f"margin_d{model.states[i]}_d{model.parameters[q]}" for q in range(model.l)
            for i in range(model.n)]


def with_margins(problem: Desensitized) -> Desensitized:
    """The desensitized problem with S = dx/dp among its states (and, for a closed-loop
    margin, the Riccati matrix of the `feedback` law) and each margin's and dispersion's
    smooth rows (<= 0) along the path and at tf; unchanged without any."""
    model = problem.problem
    if not needs_margins(model):
        return problem
    n, l = model.n, model.l
    names = sensitivity_names(model)
    S = cs.reshape(cs.vertcat(*[cs.SX.sym(name) for name in names]), n, l)
    A, f_p = cs.jacobian(model.f, model.x), cs.jacobian(model.f, model.p)
    law = None
    if model.margin_loop == "closed":
        assert model.feedback is not None, "a closed-loop margin needs the feedback block"
        law = riccati(model, model.feedback, prefix="margin_P")
        gain = law.K  # du/dp = -K S
        S_dot = cs.mtimes(A - cs.mtimes(cs.jacobian(model.f, model.u), gain), S) + f_p
    else:
        gain = cs.SX(model.m, n)  # the open loop: du/dp = 0
        S_dot = cs.mtimes(A, S) + f_p
    Sigma = cs.diag(cs.DM(model.parameter_variance))
    path, terminal = [], []
    linear = model.margin_method == "linear"
    for constraint in model.path_constraints:
        if constraint.margin > 0 and linear:
            path += _margin_rows(constraint, model, S, gain, Sigma)
    S_final, dt_dp = _at_the_stop(model, S)
    for final in model.terminal_constraints:
        if final.margin > 0 and linear:
            terminal += _margin_rows(final, model, S_final, gain, Sigma, dt_dp)
    points = SigmaPoints.of(model, gain) if not linear else SigmaPoints.none()
    path += points.path
    terminal += points.terminal
    for state, bound in model.dispersion.items():
        row = S_final[model.states.index(state), :]
        variance = cs.mtimes([row, Sigma, row.T])
        terminal.append((f"dispersion of {state}(tf): 3 sigma <= {bound:g}",
                         DISPERSION_SIGMAS**2 * variance - bound**2))
    offset = problem.extra.numel()
    riccati_states = law.upper if law is not None else cs.SX(0, 1)
    riccati_rates = law.P_dot if law is not None else cs.SX(0, 1)
    count = riccati_states.numel()
    rates = cs.Function("margin_rates", [model.x, riccati_states, cs.vec(S), model.u,
                                         model.p, model.t], [riccati_rates, cs.vec(S_dot)])
    final_values = {} if law is None else \
        {offset + k: float(value) for k, value in enumerate(law.final)}
    copies = offset + count + n * l  # where the sigma points' states start
    return replace(
        problem, extra=cs.vertcat(problem.extra, riccati_states, cs.vec(S), points.states),
        extra_dot=cs.vertcat(problem.extra_dot, riccati_rates, cs.vec(S_dot), points.rates),
        extra_names=[*problem.extra_names, *(law.names if law is not None else []), *names,
                     *points.names],
        initial_values={**problem.initial_values,
                        **{offset + count + k: 0.0 for k in range(n * l)},
                        **{copies + k: value for k, value in enumerate(points.initial)}},
        final_values={**problem.final_values, **final_values},
        guess_extra=_guess(problem, rates, model, offset, law, points.count),
        robust_path=path, robust_terminal=terminal,
        scale_like={**problem.scale_like,
                    **{copies + k: k % n for k in range(points.states.numel())}})


def _at_the_stop(model: Problem, S: cs.SX) -> tuple[cs.SX, cs.SX]:
    """(dx(tf)/dp, dtf/dp) of a replay: S and 0 at a fixed tf; with a stop s(x, p, t) = 0
    the draw ends where its own s vanishes, dtf/dp = -(s_x S + s_p) / sdot and
    dx(tf)/dp = S + f dtf/dp, at tf with u(tf) (the stop's first order, as the co-states'
    terminal conditions take it)."""
    if model.stop is None:
        return S, cs.SX(1, model.l)
    s = model.stop
    dt_dp = -(cs.mtimes(cs.jacobian(s, model.x), S) + cs.jacobian(s, model.p)) / \
        model.stop_rate
    return S + cs.mtimes(model.f, dt_dp), dt_dp


def _margin_rows(constraint, model: Problem, S: cs.SX, gain: cs.SX, Sigma: cs.DM,
                 dt_dp: cs.SX | None = None) -> list[tuple[str, cs.SX]]:
    """k^2 a Sigma a' - (room)^2 <= 0 per finite side of the constraint, with
    a = g_x S + g_u du/dp + g_p (+ g_t dtf/dp at a stop) and du/dp = -gain S."""
    g, k = constraint.expression, constraint.margin
    a = cs.mtimes(cs.jacobian(g, model.x), S) + cs.jacobian(g, model.p) - \
        cs.mtimes([cs.jacobian(g, model.u), gain, S])
    if dt_dp is not None:
        a = a + cs.mtimes(cs.jacobian(g, model.t), dt_dp)
    variance = cs.mtimes([a, Sigma, a.T])
    rows = []
    for bound, room in ((constraint.upper, constraint.upper - g),
                        (constraint.lower, g - constraint.lower)):
        if np.isfinite(bound):
            rows.append((f"{constraint.label} with {k:g} sigma ({constraint.name})",
                         k**2 * variance - room**2))
    return rows


def _guess(problem: Desensitized, rates: cs.Function, model: Problem, offset: int, law,
           copies: int = 0):
    """The method's guess of its own added states, then along the guessed path
    (x, u) = path(t) the Riccati matrix backwards from Qf (a closed-loop margin), S
    forwards from 0, and each sigma point's flight as the guessed path itself."""
    own = problem.guess_extra

    def guess(times, path):
        from scipy.integrate import solve_ivp

        base = own(times, path) if own is not None else np.zeros((offset, times.size))
        count, sensitivities = (0 if law is None else law.final.size), model.n * model.l
        riccati_path = None
        if law is not None:
            def backwards(t, y):
                x, u = path(t)
                return np.asarray(rates(x, y, np.zeros(sensitivities), u, model.p0,
                                        t)[0]).ravel()

            riccati_path = solve_ivp(backwards, (times[-1], times[0]), law.final,
                                     method="LSODA", dense_output=True, rtol=1e-8, atol=1e-10)

        def onward(t, y):
            x, u = path(t)
            P = riccati_path.sol(t) if riccati_path is not None else np.zeros(0)
            return np.asarray(rates(x, P, y, u, model.p0, t)[1]).ravel()

        forward = solve_ivp(onward, (times[0], times[-1]), np.zeros(sensitivities),
                            method="LSODA", dense_output=True, rtol=1e-8, atol=1e-10)
        flights = np.vstack([np.column_stack([path(t)[0] for t in times])] * copies) \
            if copies else np.zeros((0, times.size))
        ok = forward.success and (riccati_path is None or riccati_path.success)
        if not ok:
            return np.vstack([base, np.zeros((count + sensitivities, times.size)), flights])
        parts = [base] + ([riccati_path.sol(times)] if riccati_path is not None else [])
        return np.vstack(parts + [forward.sol(times), flights])

    return guess


@dataclass(frozen=True)
class SigmaPoints:
    """The flights at p0 +- k sigma_q e_q, each parameter q and each margin k, with the
    solved control (open loop) or tracked by the feedback law: their states, rates,
    initial values (x(t0)) and the margins' rows g(X, u, p) within the limit on each."""

    names: list[str]
    states: cs.SX
    rates: cs.SX
    initial: list[float]
    path: list[tuple[str, cs.SX]]
    terminal: list[tuple[str, cs.SX]]
    count: int = 0  # how many flights, n states each

    @classmethod
    def none(cls) -> SigmaPoints:
        return cls([], cs.SX(0, 1), cs.SX(0, 1), [], [], [])

    @classmethod
    def of(cls, model: Problem, gain: cs.SX) -> SigmaPoints:
        margins = sorted({c.margin for c in model.path_constraints if c.margin > 0} |
                         {c.margin for c in model.terminal_constraints if c.margin > 0})
        names: list[str] = []
        states: list[cs.SX] = []
        rates: list[cs.SX] = []
        initial: list[float] = []
        path: list[tuple[str, cs.SX]] = []
        terminal: list[tuple[str, cs.SX]] = []
        limits: list[tuple[PathConstraint | TerminalConstraint, list]] = [
            *[(c, path) for c in model.path_constraints],
            *[(c, terminal) for c in model.terminal_constraints]]
        sigma = np.sqrt(model.parameter_variance)
        for k in margins:
            for q, parameter in enumerate(model.parameters):
                for sign, side in ((1.0, "+"), (-1.0, "-")):
                    tag = f"{parameter}{side}{k:g}sigma"
                    X = cs.vertcat(*[cs.SX.sym(f"margin_{s}_at_{tag}") for s in model.states])
                    shift = np.zeros(model.l)
                    shift[q] = sign * k * sigma[q]
                    p = model.p + cs.DM(shift)
                    u = model.u - cs.mtimes(gain, X - model.x)  # gain 0: the open loop

                    def flown(expression, X=X, u=u, p=p):
                        return cs.substitute([expression], [model.x, model.u, model.p],
                                             [X, u, p])[0]
                    names += [f"margin_{s}_at_{tag}" for s in model.states]
                    states.append(X)
                    rates.append(flown(model.f))
                    initial += [float(v) for v in model.x0]
                    for constraint, rows in limits:
                        if constraint.margin != k:
                            continue
                        g = flown(constraint.expression)
                        label = f"{constraint.label} at {tag} ({constraint.name})"
                        if np.isfinite(constraint.upper):
                            rows.append((label, g - constraint.upper))
                        if np.isfinite(constraint.lower):
                            rows.append((label, constraint.lower - g))
        return cls(names, cs.vertcat(*states) if states else cs.SX(0, 1),
                   cs.vertcat(*rates) if rates else cs.SX(0, 1), initial, path, terminal,
                   count=len(states))


def sigma_along(model: Problem, constraint, frame) -> np.ndarray | None:
    """sigma_g of `constraint` at each row of a trajectory frame (one alpha's
    trajectory.csv: t, states, controls and the margins' S columns), or None where the
    frame has no S (no margins were solved)."""
    names = sensitivity_names(model)
    if not set(names) <= set(frame.columns):
        return None
    S = cs.SX.sym("S", model.n, model.l)
    g = constraint.expression
    a = cs.mtimes(cs.jacobian(g, model.x), S) + cs.jacobian(g, model.p)
    variance = cs.mtimes([a, cs.diag(cs.DM(model.parameter_variance)), a.T])
    rows = len(frame)
    function = cs.Function("variance", [model.x, model.u, model.p, model.t, cs.vec(S)],
                           [variance]).map(rows)
    values = function(frame[list(model.states)].to_numpy().T,
                      frame[list(model.controls)].to_numpy().T,
                      np.tile(model.p0[:, None], (1, rows)), frame["t"].to_numpy()[None, :],
                      frame[names].to_numpy().T)
    return np.sqrt(np.maximum(np.asarray(values).ravel(), 0.0))
