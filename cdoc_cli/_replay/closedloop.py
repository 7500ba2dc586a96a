"""Closed-loop replays: a solved control tracked by a time-varying LQR law (feedback:
law tvlqr) on perturbed models, with the work the feedback does.

The conventions (docs/closed-loop.md), each of which a comparison with another
implementation depends on:

- the reference x_ref(t) is the replay of the solved control u*(t) (its collocation
  polynomial, segment by segment) on the nominal model from the solution's x(t0), so a
  draw at p0 has no error and no effort;
- A = df/dx and B = df/du at (x_ref(t), u*(t), p0); the Riccati equation
  -P' = A'P + PA - P B R^-1 B'P + Q, P(tf) = Qf, is integrated backwards segment by
  segment (u*, so B and K, may jump at a breakpoint; P is continuous), and
  K(t) = R^-1 B(t)' P(t) is never interpolated across a breakpoint;
- the law: u = clip(u* - K (x - x_ref), lower, upper), clipped only at finite bounds and
  where `saturate` is on;
- per draw: J, the original cost on the closed-loop path with the applied control;
  effort = integral of sum_j (u_j - u*_j)^2 dt; track = integral of (e'Qe + du'R du) dt +
  e(tf)'Qf e(tf), e = x - x_ref, du = u - u*; miss = x(tf) - x_ref(tf); sat_time, the
  measure of the times where the unclipped law is outside the bounds.

Every integration is DOP853 restarted at every breakpoint: the design (reference and
Riccati) at rtol 1e-12, the draws at the adaptive replay's tolerance, all draws of a chunk
as one stacked system. The closed-loop dJ/dp at p0 is the forward sensitivity
S' = (A - BK) S + f_p, S(t0) = 0 along the reference (the unsaturated law).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from .._model.problem import FeedbackWeights, Problem
from .._numerics import deadline
from .._numerics.control_law import ControlLaw
from .._numerics.control_signal import ControlSignal
from .limits import Meter, TrustRegion
from .simulate import ATOL, RTOL

DESIGN_RTOL = 1e-12
DESIGN_ATOL = 1e-14
FIT_TOLERANCE = 1e-12  # of the Chebyshev interpolants of x_ref, u* and K on a segment
SATURATION_GRID = 64  # sub-intervals a segment is searched on for the law leaving its bounds
GAIN_POINTS = 10  # gains.csv: points per segment, both ends included
RICCATI_LIMIT = 1e150  # a Riccati solution past this has no gains worth the name


@dataclass
class ClosedLoop:
    """Closed-loop replays of one control on S draws."""

    J: np.ndarray  # (S,)
    x_final: np.ndarray  # (n, S)
    effort: np.ndarray  # (S,)
    track: np.ndarray  # (S,)
    miss: np.ndarray  # (n, S) x(tf) - x_ref(tf)
    sat_time: np.ndarray  # (S,)
    failed: np.ndarray  # (S,) bool: the replay did not reach tf


class Smooth:
    """A smooth vector function of t on [a, b] as a Chebyshev interpolant, fitted to
    `exact(times) -> (dim, len(times))` with 16, 32, ... 128 points until it agrees with it
    to FIT_TOLERANCE (relative to 1 + the largest value) halfway between the nodes; where
    it never does, `exact` itself is evaluated."""

    def __init__(self, a: float, b: float, exact):
        from numpy.polynomial import chebyshev

        self.a, self.b, self.exact = a, b, exact
        self.coefficients: np.ndarray | None = None
        for points in (16, 32, 64, 128):
            nodes = np.cos(np.pi * (np.arange(points) + 0.5) / points)
            coefficients = chebyshev.chebfit(nodes, exact(self._time(nodes)).T, points - 1)
            between = np.cos(np.pi * np.arange(1, points) / points)
            check = exact(self._time(between))
            error = np.max(np.abs(chebyshev.chebval(between, coefficients) - check))
            if error <= FIT_TOLERANCE * (1.0 + float(np.max(np.abs(check)))):
                self.coefficients = coefficients
                self._orders = np.arange(points, dtype=float)
                break

    def _time(self, s: np.ndarray) -> np.ndarray:
        return self.a + (s + 1.0) * (self.b - self.a) / 2.0

    def __call__(self, t: float) -> np.ndarray:
        if self.coefficients is None:
            return self.exact(np.array([t]))[:, 0]
        s = min(1.0, max(-1.0, 2.0 * (t - self.a) / (self.b - self.a) - 1.0))
        # T_j(s) = cos(j arccos s): one vector operation instead of Clenshaw's loop
        return np.cos(self._orders * np.arccos(s)) @ self.coefficients


class TVLQR(ControlLaw):
    """u = clip(u*(t) - K(t) (x - x_ref(t))): time-varying LQR tracking of a solved control.

    Designed on construction (the nominal reference and the Riccati solution from
    P(tf) = Qf); applied in numbers only (a column per draw), segment by segment
    (`on_segment`). A phase before the last of a multi-phase problem is built with
    `terminal=False`: its reference first, then `design(P_end)` with the P that the next
    phase maps back through the join (phased_closedloop.py), and no Qf in its tracking
    cost."""

    def __init__(self, signal: ControlSignal, problem: Problem, weights: FeedbackWeights,
                 x0: np.ndarray, terminal: bool = True):
        super().__init__(signal)
        self.terminal = terminal
        self.problem, self.weights = problem, weights
        self.x0 = np.asarray(x0, dtype=float)
        self.key = ("tvlqr", weights.Q.tobytes(), weights.R.tobytes(), weights.Qf.tobytes(),
                    weights.saturate)
        self._R_inv = np.linalg.inv(weights.R)
        x, u, p, t = problem.x, problem.u, problem.p, problem.t
        self._ode = problem.ode_function()
        self._phi = problem.terminal_function_of_time()
        self._ab = cs.Function("AB", [x, u, p, t],
                               [cs.jacobian(problem.f, x), cs.jacobian(problem.f, u)])
        self.lower = problem.control_lower[:, None]
        self.upper = problem.control_upper[:, None]
        self.bounded = bool(np.any(np.isfinite(problem.control_lower) |
                                   np.isfinite(problem.control_upper)))
        # u* on each segment as an interpolant (exact: a polynomial of degree < 16 is its
        # own 16-point Chebyshev interpolant), for the reference's many evaluations
        self._controls = [Smooth(a, b, lambda t, k=k: self.u_star(k, t))
                          for k, a, b in self._pieces()]
        self._reference_pieces = self._reference()
        self.trust = TrustRegion(np.column_stack([
            piece(np.linspace(a, b, 11)) for piece, (_, a, b) in
            zip(self._reference_pieces, self._pieces())]))
        n, m = problem.n, problem.m
        # [x_ref; u*] on each segment as one interpolant: what the Riccati equation and
        # every closed-loop evaluation read
        self._nominal = [Smooth(a, b, lambda t, k=k: np.vstack(
            [self._reference_pieces[k](t), self.u_star(k, t)])) for k, a, b in self._pieces()]
        self._shape = (m, n)
        if terminal:
            self.design(weights.Qf)

    def design(self, P_end: np.ndarray) -> None:
        """The Riccati solution backwards from P(tf) = P_end, and the gains from it."""
        self._riccati_pieces = self._riccati(np.array(P_end, dtype=float))
        self._gains = [Smooth(a, b, lambda t, k=k: self._exact_gains(k, t))
                       for k, a, b in self._pieces()]

    # -- the solved control, segment by segment -----------------------------------------

    def u_star(self, k: int, t) -> np.ndarray:
        """u*(t) on segment k, (m, len(t)): its own polynomial, even at its ends."""
        values, _, start, width = self.signal.segment(k)
        s = (np.atleast_1d(np.asarray(t, dtype=float)) - start) / width
        return values @ self.pieces.basis(k, s).T

    def _pieces(self):
        mesh = self.pieces
        return [(k, float(mesh.boundaries[k]), float(mesh.boundaries[k + 1]))
                for k in range(mesh.segments)]

    def _reference(self) -> list:
        """x_ref on every segment: the nominal replay of u*, dense."""
        from scipy.integrate import solve_ivp

        p0, x = self.problem.p0, self.x0.copy()
        pieces = []
        meter = Meter(self.pieces.segments, "the nominal reference")
        for k, a, b in self._pieces():
            tick = meter.segment(b - a)

            def rhs(t, y, k=k, tick=tick):
                tick(t)
                return np.asarray(self._ode(y, self._controls[k](t), p0, t)[0]).ravel()

            result = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=DESIGN_RTOL,
                               atol=DESIGN_ATOL, dense_output=True)
            if not result.success or not np.all(np.isfinite(result.y[:, -1])):
                raise FloatingPointError(f"the nominal reference failed on segment {k}: "
                                         f"{result.message}")
            pieces.append(result.sol)
            x = result.y[:, -1]
        return pieces

    def nominal(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(x_ref(t) (n,), u*(t) (m,)) on segment k."""
        both = self._nominal[k](t)
        n = self.problem.n
        return both[:n], both[n:]

    def x_ref(self, k: int, t: float) -> np.ndarray:
        """x_ref(t) on segment k, (n,) for a scalar t."""
        return self.nominal(k, t)[0]

    def _jacobians(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        x_ref, u_star = self.nominal(k, t)
        A, B = self._ab(x_ref, u_star, self.problem.p0, t)
        return np.asarray(A), np.asarray(B)

    def _riccati(self, P: np.ndarray) -> list:
        """P on every segment, integrated backwards from P(tf) = P, dense."""
        from scipy.integrate import solve_ivp

        n = self.problem.n
        Q, R_inv = self.weights.Q, self._R_inv
        if not np.all(np.isfinite(R_inv)) or np.max(np.abs(R_inv)) > RICCATI_LIMIT:
            raise FloatingPointError(f"R^-1 passes {RICCATI_LIMIT:g}: feedback.R is too small "
                                     "to compute gains from")
        pieces: list = [None] * self.pieces.segments
        meter = Meter(self.pieces.segments, "the Riccati integration")
        for k, a, b in reversed(self._pieces()):
            tick = meter.segment(b - a)

            def rhs(t, flat, k=k, tick=tick):
                tick(t)
                A, B = self._jacobians(k, t)
                P = flat.reshape(n, n)
                PB = P @ B
                return -(A.T @ P + P @ A - PB @ R_inv @ PB.T + Q).ravel()

            with np.errstate(over="ignore", invalid="ignore"):  # judged just below
                result = solve_ivp(rhs, (b, a), P.ravel(), method="DOP853",
                                   rtol=DESIGN_RTOL, atol=DESIGN_ATOL, dense_output=True)
            if not result.success or not np.all(np.isfinite(result.y)):
                raise FloatingPointError(f"the Riccati equation failed on segment {k}: "
                                         f"{result.message}")
            if np.max(np.abs(result.y)) > RICCATI_LIMIT:
                raise FloatingPointError(f"the Riccati solution passed {RICCATI_LIMIT:g} on "
                                         f"segment {k}: the weights (feedback.Q, R, Qf) are "
                                         "beyond what its gains can be computed from")
            pieces[k] = result.sol
            P = result.y[:, -1].reshape(n, n)
            P = (P + P.T) / 2
        return pieces

    def P(self, k: int, times: np.ndarray) -> np.ndarray:
        """The Riccati solution at the times on segment k, symmetrised, (len(times), n, n)."""
        n = self.problem.n
        P = np.asarray(self._riccati_pieces[k](times)).reshape(n, n, -1).transpose(2, 0, 1)
        return (P + P.transpose(0, 2, 1)) / 2

    def _exact_gains(self, k: int, times: np.ndarray) -> np.ndarray:
        """K at the times on segment k from the Riccati solution, (m n, len(times)), each
        K flattened row by row."""
        n, m = self.problem.n, self.problem.m
        T = times.size
        x_ref = self._reference_pieces[k](times)
        _, B = self._ab.map(T)(x_ref, self.u_star(k, times),
                               np.repeat(self.problem.p0[:, None], T, axis=1), times[None, :])
        B = np.asarray(B).reshape(n, T, m).transpose(1, 0, 2)  # (T, n, m)
        K = self._R_inv[None] @ B.transpose(0, 2, 1) @ self.P(k, times)  # (T, m, n)
        return K.reshape(T, m * n).T

    def gain(self, k: int, t: float) -> np.ndarray:
        """K(t) = R^-1 B(t)' P(t) on segment k, (m, n)."""
        return self._gains[k](t).reshape(self._shape)

    def gain_table(self, points: int = GAIN_POINTS) -> tuple[np.ndarray, np.ndarray]:
        """(t, K) with K (len(t), m, n): `points` times a segment, both ends included, so
        a breakpoint appears twice, with the gain of each side."""
        times, gains = [], []
        for k, a, b in self._pieces():
            for t in np.linspace(a, b, points):
                times.append(t)
                gains.append(self.gain(k, float(t)))
        return np.array(times), np.array(gains)

    # -- the law ------------------------------------------------------------------------

    def unclipped(self, k: int, u_ref: np.ndarray, x: np.ndarray, t: float) -> np.ndarray:
        """u* - K (x - x_ref) on segment k: (m, S) for x (n, S)."""
        return u_ref - self.gain(k, t) @ (x - self.x_ref(k, t)[:, None])

    def clip(self, v: np.ndarray) -> np.ndarray:
        if not (self.weights.saturate and self.bounded):
            return v
        return np.clip(v, self.lower, self.upper)

    def on_segment(self, k: int | None):
        """The law on segment k (k None, past tf: u(tf) held, no feedback)."""
        if k is None:
            return lambda u_ref, x, t: u_ref
        return lambda u_ref, x, t: self.clip(self.unclipped(k, u_ref, x, t))

    def apply(self, u_ref, x, t):
        """The law at time t (the segment that holds t; at a breakpoint the later one).
        Replays that know their segment use `on_segment`."""
        if not isinstance(x, np.ndarray):
            raise TypeError("the tvlqr law is applied in numbers only (the adaptive "
                            "replay), not in a CasADi graph")
        k = int(self.pieces.segment_of(np.array([float(t)]))[0])
        return self.on_segment(k)(u_ref, x, t)

    # -- replays ------------------------------------------------------------------------

    def replay(self, P: np.ndarray, rtol: float = RTOL, atol: float = ATOL,
               x_start: np.ndarray | None = None) -> ClosedLoop:
        """Every column of P (l, S) replayed closed loop from x0 (or from the columns of
        `x_start`, (n, S)); a draw whose replay fails is marked `failed` (NaN numbers),
        the others are kept."""
        P = np.atleast_2d(np.asarray(P, dtype=float))
        try:
            return self._replay(P, rtol, atol, x_start)
        except (FloatingPointError, ValueError, OverflowError):
            pass
        parts = []
        for j in range(P.shape[1]):
            if deadline.expired():  # the alpha's budget is spent: the rest do not replay
                parts.append(self._failed(1))
                continue
            try:
                parts.append(self._replay(P[:, j:j + 1], rtol, atol,
                                          None if x_start is None else x_start[:, j:j + 1]))
            except (FloatingPointError, ValueError, OverflowError):
                parts.append(self._failed(1))
        return ClosedLoop(**{name: np.concatenate([getattr(part, name) for part in parts],
                                                  axis=-1)
                             for name in ClosedLoop.__dataclass_fields__})

    def _failed(self, samples: int) -> ClosedLoop:
        n = self.problem.n
        nan = np.full(samples, np.nan)
        return ClosedLoop(J=nan.copy(), x_final=np.full((n, samples), np.nan),
                          effort=nan.copy(), track=nan.copy(),
                          miss=np.full((n, samples), np.nan), sat_time=nan.copy(),
                          failed=np.ones(samples, dtype=bool))

    def _replay(self, P: np.ndarray, rtol: float, atol: float,
                x_start: np.ndarray | None = None) -> ClosedLoop:
        from scipy.integrate import solve_ivp

        problem = self.problem
        n, samples = problem.n, P.shape[1]
        Q, R = self.weights.Q, self.weights.R
        x = np.repeat(self.x0[:, None], samples, axis=1) if x_start is None else \
            np.asarray(x_start, dtype=float).reshape(n, samples)
        if not np.all(np.isfinite(x)):
            raise FloatingPointError("closed-loop replay started from a non-finite state")
        y = np.vstack([x, np.zeros((3, samples))])  # [x; L; effort; track], (n + 3, S)
        shape = y.shape
        sat_time = np.zeros(samples)
        meter = Meter(self.pieces.segments, "closed-loop replay")
        for k, a, b in self._pieces():
            tick = meter.segment(b - a)

            def rhs(t, flat, k=k, tick=tick):
                tick(t)
                state = flat.reshape(shape)
                x = state[:n]
                x_ref, u_star = self.nominal(k, t)
                u_ref = u_star[:, None]
                e = x - x_ref[:, None]
                v = u_ref - self.gain(k, t) @ e
                u = self.clip(v)
                xdot, L = self._ode(x, u, P, t)
                du = u - u_ref
                effort = np.sum(du**2, axis=0)
                track = np.sum(e * (Q @ e), axis=0) + np.sum(du * (R @ du), axis=0)
                return np.vstack([np.asarray(xdot), np.asarray(L), effort[None, :],
                                  track[None, :]]).ravel()

            with np.errstate(over="ignore", invalid="ignore"):
                result = solve_ivp(rhs, (a, b), y.ravel(), method="DOP853", rtol=rtol,
                                   atol=atol, dense_output=self.bounded)
            if not result.success or not np.all(np.isfinite(result.y[:, -1])):
                raise FloatingPointError(f"closed-loop replay failed on segment {k}: "
                                         f"{result.message}")
            if self.trust.outside(result.y[:, -1].reshape(shape)[:n]).any():
                raise FloatingPointError(f"closed-loop replay left the trusted region on "
                                         f"segment {k}")
            if self.bounded:
                sat_time += self._outside(k, a, b, result.sol, shape)
            y = result.y[:, -1].reshape(shape)
        x_final = y[:n]
        x_ref_final = self.x_ref(self.pieces.segments - 1, self.pieces.tf)
        e = x_final - x_ref_final[:, None]
        phi = np.asarray(self._phi(x_final, P, self.pieces.tf)).reshape(-1)
        track = y[n + 2] + (np.sum(e * (self.weights.Qf @ e), axis=0) if self.terminal
                            else 0.0)
        return ClosedLoop(J=phi + y[n], x_final=x_final, effort=y[n + 1], track=track,
                          miss=e, sat_time=sat_time, failed=np.zeros(samples, dtype=bool))

    def _excess(self, k: int, t: float, x: np.ndarray) -> np.ndarray:
        """How far the unclipped law is outside its bounds at t, per draw (> 0 outside)."""
        v = self.unclipped(k, self.nominal(k, t)[1][:, None], x, t)
        with np.errstate(invalid="ignore"):
            excess = np.maximum(np.where(np.isfinite(self.upper), v - self.upper, -np.inf),
                                np.where(np.isfinite(self.lower), self.lower - v, -np.inf))
        return np.max(excess, axis=0)

    def _outside(self, k: int, a: float, b: float, dense, shape) -> np.ndarray:
        """The time each draw's unclipped law spends outside the bounds on [a, b]: signs
        on SATURATION_GRID sub-intervals, each change located by brentq on the dense
        output (an excursion that begins and ends inside one sub-interval is missed)."""
        from scipy.optimize import brentq

        n = self.problem.n
        grid = np.linspace(a, b, SATURATION_GRID + 1)
        g = np.array([self._excess(k, t, dense(t).reshape(shape)[:n]) for t in grid])  # (G, S)
        total = np.zeros(shape[1])
        for j in range(shape[1]):
            def g_j(t, j=j):
                return float(self._excess(k, t, dense(t).reshape(shape)[:n, j:j + 1])[0])

            for i in range(SATURATION_GRID):
                left, right = g[i, j] > 0, g[i + 1, j] > 0
                if left and right:
                    total[j] += grid[i + 1] - grid[i]
                elif left != right:
                    crossing = brentq(g_j, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-14)
                    total[j] += (grid[i + 1] - crossing) if right else (crossing - grid[i])
        return total

    # -- the closed-loop sensitivity ----------------------------------------------------

    def cost_gradient(self) -> np.ndarray:
        """dJ/dp at p0 in closed loop, (l,): S' = (A - BK) S + f_p, S(t0) = 0, and
        dJ/dp = phi_x S(tf) + phi_p + integral of (L_x S - L_u K S + L_p) dt, along the
        reference (the unsaturated law)."""
        S_final, running = self.carried(np.zeros((self.problem.n, self.problem.l)))
        return self.terminal_gradient(S_final) + running

    def terminal_gradient(self, S_final: np.ndarray) -> np.ndarray:
        """phi_x S(tf) + phi_p at the reference's end, (l,)."""
        problem = self.problem
        x, p, t = problem.x, problem.p, problem.t
        tf = self.pieces.tf
        phi = self._phi(x, p, t)
        grad = cs.Function("phi_grad", [x, p, t], [cs.jacobian(phi, x), cs.jacobian(phi, p)])
        phi_x, phi_p = (np.asarray(v) for v in grad(self.x_ref(self.pieces.segments - 1, tf),
                                                    problem.p0, tf))
        return (phi_x @ S_final + phi_p).ravel()

    def carried(self, S_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S(tf) (n, l), the integral of L_x S - L_u K S + L_p (l,)) from S = S_start at
        t0: the closed-loop state sensitivity carried across this law's interval."""
        from scipy.integrate import solve_ivp

        problem = self.problem
        n, l = problem.n, problem.l
        x, u, p, t = problem.x, problem.u, problem.p, problem.t
        L = problem.running
        parts = cs.Function("sens", [x, u, p, t],
                            [cs.jacobian(problem.f, p), cs.jacobian(L, x), cs.jacobian(L, u),
                             cs.jacobian(L, p)])
        y = np.concatenate([np.asarray(S_start, dtype=float).ravel(), np.zeros(l)])
        p0 = problem.p0
        meter = Meter(self.pieces.segments, "the closed-loop sensitivity")
        for k, a, b in self._pieces():
            tick = meter.segment(b - a)

            def rhs(time, flat, k=k, tick=tick):
                tick(time)
                S = flat[:n * l].reshape(n, l)
                x_ref, u_ref = self.nominal(k, time)
                A, B = self._jacobians(k, time)
                K = self.gain(k, time)
                f_p, L_x, L_u, L_p = (np.asarray(v) for v in parts(x_ref, u_ref, p0, time))
                S_dot = (A - B @ K) @ S + f_p
                J_dot = L_x @ S - L_u @ K @ S + L_p
                return np.concatenate([S_dot.ravel(), J_dot.ravel()])

            result = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=DESIGN_RTOL,
                               atol=DESIGN_ATOL)
            if not result.success:
                raise FloatingPointError(f"the closed-loop sensitivity failed on segment "
                                         f"{k}: {result.message}")
            y = result.y[:, -1]
        return y[:n * l].reshape(n, l), y[n * l:].copy()
