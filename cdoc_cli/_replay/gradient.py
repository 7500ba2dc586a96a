"""dJ/dp of a replayed control, by forward sensitivities: the number mu(t0) must equal.

For a fixed control (open loop, or any law of x and t) and a fixed start, J(p) is the
replay's phi(x(tf), p, tf) + integral of L. Its gradient follows from the sensitivities
S = dx/dp and dI/dp of the running integral I, integrated with the states
(S' = f_x S + f_p, with u's own dependence on x through the law), segment by segment with
CVODES like the replay that confirms J (simulate.CompiledReplay), no barrier and no mesh
in it:

    dJ/dp = phi_x S(tf) + phi_p + dI/dp(tf),

plus, where a stop s(x, p, t) = 0 ends the replay, the move of tf with p,
dtf/dp = -(s_x S + s_p) / (s_x f + s_t), times (phi_x f + phi_t + L), all at tf with u(tf).
That is the convention cdoc's co-states follow (the sensitivity of the cost for the
solved control held fixed, no multipliers of terminal constraints), so mu(t0) of a
converged solution must match it to the mesh's accuracy (Refinement.judge).
"""

from __future__ import annotations

import numpy as np

from .._model.problem import Problem
from .._numerics.control_law import Control, ControlLaw, as_law
from .._numerics.lagrange import lagrange_symbolic


class CostGradient:
    """J and dJ/dp of replayed controls of one problem (integrators built once per set
    of segment points and law)."""

    def __init__(self, problem: Problem, rtol: float = 1e-11, atol: float = 1e-14):
        self.problem, self.rtol, self.atol = problem, rtol, atol
        self._integrators: dict[tuple, object] = {}
        self._ends: dict[tuple, object] = {}

    def _integrator(self, radau: np.ndarray, law: ControlLaw):
        key = (radau.tobytes(), law.key)
        if key not in self._integrators:
            degree = radau.size
            import casadi as cs

            problem = self.problem
            n, m, l = problem.n, problem.m, problem.l
            y, s = cs.SX.sym("y", n + 1), cs.SX.sym("s")
            S = cs.SX.sym("S", n + 1, l)
            start, width = cs.SX.sym("start"), cs.SX.sym("width")
            values, p = cs.SX.sym("U", m, degree), cs.SX.sym("p", l)
            t = start + width * s
            u = law.apply(cs.mtimes(values, lagrange_symbolic(radau, s)), y[:n], t)
            rate = cs.substitute(cs.vertcat(problem.f, problem.running),
                                 cs.vertcat(problem.x, problem.u, problem.p, problem.t),
                                 cs.vertcat(y[:n], u, p, t))
            sensitivity = cs.mtimes(cs.jacobian(rate, y), S) + cs.jacobian(rate, p)
            dae = {"x": cs.vertcat(y, cs.vec(S)), "t": s,
                   "p": cs.vertcat(cs.vec(values), p, start, width),
                   "ode": width * cs.vertcat(rate, cs.vec(sensitivity))}
            self._integrators[key] = cs.integrator(
                "segment_gradient", "cvodes", dae, 0.0, 1.0,
                {"abstol": self.atol, "reltol": self.rtol, "max_num_steps": 100000})
        return self._integrators[key]

    def _end(self, law: ControlLaw):
        """(x, S_x, dI/dp, u_ref, p, tf) -> (J's gradient, with the stop's term)."""
        if law.key not in self._ends:
            import casadi as cs

            problem = self.problem
            n, m, l = problem.n, problem.m, problem.l
            x, p, t = problem.x, problem.p, problem.t
            Sx, dI = cs.SX.sym("Sx", n, l), cs.SX.sym("dI", 1, l)
            u_ref = cs.SX.sym("u_ref", m)
            phi = problem.terminal
            gradient = cs.mtimes(cs.jacobian(phi, x), Sx) + cs.jacobian(phi, p) + dI
            if problem.free_time and problem.stop is not None:
                u = law.apply(u_ref, x, t)
                f, L = (cs.substitute(e, problem.u, u) for e in (problem.f, problem.running))
                stop = problem.stop
                rate = cs.mtimes(cs.jacobian(stop, x), f) + cs.jacobian(stop, t)
                moves = -(cs.mtimes(cs.jacobian(stop, x), Sx) + cs.jacobian(stop, p)) / rate
                value = cs.mtimes(cs.jacobian(phi, x), f) + cs.jacobian(phi, t) + L
                gradient = gradient + value * moves
            self._ends[law.key] = cs.Function("gradient_end", [x, Sx, dI, u_ref, p, t],
                                              [gradient])
        return self._ends[law.key]

    def gradient(self, control: Control, p: np.ndarray, x_start: np.ndarray) -> np.ndarray:
        """dJ/dp of the control replayed from x_start with parameters p; NaN where the
        replay fails."""
        from .._numerics.lagrange import lagrange_matrix

        problem = self.problem
        n, l = problem.n, problem.l
        law = as_law(control)
        mesh = law.pieces
        p = np.asarray(p, dtype=float).ravel()
        state = np.concatenate([np.asarray(x_start, dtype=float).ravel(), [0.0],
                                np.zeros((n + 1) * l)])
        try:
            for k in range(mesh.segments):
                values, radau, start, width = law.segment(k)
                integrator = self._integrator(radau, law)
                state = np.asarray(integrator(
                    x0=state, p=np.concatenate([values.ravel(order="F"), p, [start, width]])
                )["xf"]).ravel()
        except RuntimeError:  # CVODES gave up
            return np.full(l, np.nan)
        S = state[n + 1:].reshape((n + 1, l), order="F")
        values, radau, _, _ = law.segment(mesh.segments - 1)
        u_end = values @ lagrange_matrix(radau, np.array([1.0]))[0] if values.shape[1] > 1 \
            else values[:, 0]
        gradient = self._end(law)(state[:n], S[:n], S[n:n + 1], u_end, p, mesh.tf)
        return np.asarray(gradient, dtype=float).ravel()
