"""hp Legendre-Gauss-Radau collocation: the desensitized problem on a mesh as one NLP.

The NLP is built once per (problem, mesh) with alpha and the nominal parameters as NLP
parameters, so a sweep re-solves the same object. Unknowns: the states z = [x, extra]
(extra = lambda, mu for C-DOC) at the sum(d_k) + 1 state nodes and the controls at the
sum(d_k) Radau points. Constraints: collocation Z D^T = h f(Z, U) at the Radau points, x(t0),
x(tf) where fixed, the method's terminal conditions (lambda(tf) = dphi/dx,
mu(tf) = dphi/dp for C-DOC), terminal equalities and inequalities, path inequalities. In
the bound modes alpha is the bound of the paper's Problem 1 (J_c <= D) or Problem 2 (J <= J_bar).

Free junctions (`Mesh.free`, placed by `corners.place_junctions`) are unknowns too, after
the controls: each is its breakpoint's time on the reference mesh, within 45 % of each
neighbouring segment, so a switch of the control between its bounds sits on a breakpoint
located by the NLP itself instead of being smeared over ever smaller segments. The
segments' lengths, their collocation times and the quadrature follow them.

A free final time is one more unknown, T, last in the NLP vector. The mesh is then the
reference mesh on [t0, tf guess], and time is scaled onto it: t = t0 + sigma (tau - t0),
sigma = (T - t0) / (tf guess - t0), so the rates and the quadrature gain the factor sigma;
a solution's own mesh is the reference mesh stretched onto [t0, T]. A stopping condition
is imposed at T as a terminal equality s(x(T), p, T) = 0.

IPOPT is driven by `nlp_policy.NlpPolicy`; this module builds the NLP, turns the policy's
outcomes into `Solution`s and gives the scheme's error estimate (`radau_accuracy.estimate`).
"""

from __future__ import annotations

from typing import Any

import casadi as cs
import numpy as np

from .._model.augmented import Desensitized
from . import radau_accuracy
from .accuracy import Accuracy
from .lagrange import lagrange_matrix
from .mesh import Mesh
from .nlp_policy import NlpPolicy, Outcome, SolverOptions
from .nlp_scheme import NlpScheme
from .periodic import periodic_controls, unwrapped
from .radau_basis import RadauLayout, radau_layout
from .refine import next_mesh
from .scaling import NlpScaling, named_scale, near_unit, row_scales
from .solution import Solution

COLLAPSED = 1e-6  # a free tf this close to t0 (relative to the guessed duration) is none
JUNCTION_REACH = 0.45  # a free junction moves at most this share into either neighbour


class RadauTranscription(NlpScheme):
    """The hp Radau collocation NLP of one desensitized problem on one mesh."""

    GRAPHS = {"SX": cs.SX, "MX": cs.MX}
    layout: RadauLayout

    def __init__(self, augmented: Desensitized, mesh: Mesh,
                 solver: SolverOptions | None = None, mode: str = "penalty",
                 graph: str = "SX"):
        """`graph` SX (the default) expands the NLP into scalar operations: slower to
        build, fastest to evaluate. MX keeps it as a map of the one-point dynamics: about
        5x cheaper to build and up to 1.5x slower to solve, which pays on a mesh solved
        once (an intermediate mesh of a refinement). Both are the same NLP."""
        if mode not in self.MODES:
            raise ValueError(f"mode must be one of {self.MODES}")
        if graph not in self.GRAPHS:
            raise ValueError(f"graph must be one of {tuple(self.GRAPHS)}")
        self.mode = mode
        self.graph = graph
        self.augmented = augmented
        self.problem = augmented.problem
        self.free_time = self.problem.free_time  # then T, the final time, ends the vector
        self.free_start = self.problem.free_start  # then T0, the initial time, after it
        self.mesh = mesh
        self.layout = radau_layout(mesh)
        self.solver_options = solver or SolverOptions()
        self.nz = augmented.z.numel()
        self.augmented_names = [*self.problem.states, *augmented.costate_names]
        nlp = self._build()
        self.nlp = nlp  # unscaled: what a multi-phase NLP joins (phased_nlp)
        self._bounds()
        self.scaling = self._scaling(nlp) if self.solver_options.scaling == "auto" else None
        self.policy = NlpPolicy(nlp, self.lbw, self.ubw, self.lbg, self.ubg,
                                self.solver_options, self.scaling)

    # -- construction -------------------------------------------------------------------

    def _build(self) -> dict:
        problem, mesh = self.problem, self.mesh
        symbolic: Any = self.GRAPHS[self.graph]  # cs.SX or cs.MX
        Z = symbolic.sym("Z", self.nz, self.layout.node_count)
        U = symbolic.sym("U", problem.m, self.layout.collocation_count)
        alpha = symbolic.sym("alpha")
        P = symbolic.sym("P", problem.l)
        T = symbolic.sym("T") if self.free_time else None
        self._T = T if self.free_time else problem.tf
        T0 = symbolic.sym("T0") if self.free_start else None
        self._T0 = T0 if self.free_start else mesh.t0
        junctions = symbolic.sym("junctions", len(mesh.free)) if mesh.free else None
        self._layout(junctions)
        defects, running, penalty = self._defects(Z, U, P)
        cost, sensitivity, residual = self._objective_terms(Z, U, running, penalty, P)
        names = self.augmented_names
        constraints = [cs.vec(defects), residual]
        lower = [np.zeros(defects.numel() + residual.numel())]
        upper = [np.zeros(defects.numel() + residual.numel())]
        labels = [(f"collocation of {names[i]}'", t) for t in self.layout.collocation_times
                  for i in range(self.nz)]
        labels += [(f"terminal condition of {name}", problem.tf)
                   for name in (names[problem.n:] if residual.numel() else [])]
        objective, bound = self._objective(cost, sensitivity, alpha)
        # the constraints after the defects and terminal conditions, row ranges and
        # expressions, for their scaling (the bound's rows, which depend on alpha, as is)
        self._other_rows: list[tuple[int, int, Any]] = []
        rows = defects.numel() + residual.numel()
        for part in [bound, self._pinned_final_control(U), self._bounded_after_junctions(U),
                     *self._user_constraints(Z, U, P)]:
            if part is not None:
                constraints.append(part[0])
                lower.append(part[1])
                upper.append(part[2])
                labels += part[3]
                size = int(part[0].numel())
                self._other_rows.append((rows, rows + size, None if part is bound else
                                         part[0]))
                rows += size
        self.constraint_labels = labels
        self.variable_labels = ([(names[i], t) for t in self.layout.node_times
                                 for i in range(self.nz)]
                                + [(c, t) for t in self.layout.collocation_times
                                   for c in problem.controls])
        self.variable_labels += [(f"the free junction at breakpoint {j}", mesh.boundaries[j])
                                 for j in mesh.free]
        if self.free_time:
            self.variable_labels.append(("the final time tf", mesh.tf))
        if self.free_start:
            self.variable_labels.append(("the initial time t0", mesh.t0))

        w = cs.veccat(Z, U, *[v for v in (junctions, T, T0) if v is not None])
        parameters = cs.vertcat(alpha, P)
        g = cs.vertcat(*constraints)
        self._report = cs.Function("report", [w, parameters], [cost, objective, sensitivity])
        self.lbg = np.concatenate(lower)
        self.ubg = np.concatenate(upper)
        self.variable_count = w.numel()
        self.constraint_count = self.lbg.size
        return {"x": w, "p": parameters, "f": objective, "g": g}

    def _scaling(self, nlp: dict) -> NlpScaling:
        """The automatic scaling of this NLP (scaling.py) from the bounds, the guess and
        the Jacobian at the guess: one scale per state, control and co-state for all its
        nodes, so that every mesh of a problem is scaled alike."""
        problem, mesh, n = self.problem, self.mesh, self.problem.n
        guess = self.initial_guess()
        Z, U = self._split(guess)
        z_scale, z_shift = np.ones(self.nz), np.zeros(self.nz)
        for i in range(n):
            values = np.concatenate([Z[i], problem.x0[i:i + 1], problem.xf[i:i + 1]])
            z_scale[i], z_shift[i] = named_scale(problem.state_lower[i], problem.state_upper[i],
                                                 values, _override(problem.state_scale, i))
        if self.augmented.has_costates:  # lambda and mu along the guessed path
            sizes = self._costate_sizes(Z, U)
            z_scale[n:] = [near_unit(size) if np.isfinite(size) and size > 0 else 1.0
                           for size in sizes]
        for index, state in self.augmented.scale_like.items():  # x flown at other p
            z_scale[n + index], z_shift[n + index] = z_scale[state], z_shift[state]
        u_scale, u_shift = np.ones(problem.m), np.zeros(problem.m)
        for i in range(problem.m):
            u_scale[i], u_shift[i] = named_scale(
                problem.control_lower[i], problem.control_upper[i], U[i],
                _override(problem.control_scale, i))
        # times (the free junctions, a free tf) in the horizon, from t0, where that is
        # far from unit size
        horizon = near_unit(mesh.tf - mesh.t0)
        origin = mesh.t0 if horizon != 1.0 or abs(mesh.t0) > 10.0 else 0.0
        times = len(mesh.free) + int(self.free_time) + int(self.free_start)
        scale = np.concatenate([np.tile(z_scale, self.layout.node_count),
                                np.tile(u_scale, self.layout.collocation_count),
                                np.full(times, horizon)])
        shift = np.concatenate([np.tile(z_shift, self.layout.node_count),
                                np.tile(u_shift, self.layout.collocation_count),
                                np.full(times, origin)])
        row_scale = np.ones(self.lbg.size)
        defects = self.nz * self.layout.collocation_count
        # every defect and the method's terminal conditions in the units of their state
        # (leaving the co-states' rows as written lost the Goddard rocket's refinement)
        row_scale[:defects] = np.tile(z_scale, self.layout.collocation_count)
        residual = self._other_rows[0][0] - defects if self._other_rows else \
            self.lbg.size - defects
        if residual == self.nz - n:  # one terminal condition per extra state
            row_scale[defects:defects + residual] = z_scale[n:]
        others = [(start, stop, g) for start, stop, g in self._other_rows if g is not None]
        if others:
            jacobian = cs.Function("jacobian_at_guess", [nlp["x"], nlp["p"]], [cs.jacobian(
                cs.vertcat(*[g for _, _, g in others]), nlp["x"])])
            J = jacobian(guess, cs.DM(self._parameters(0.0)))
            rows, columns = (np.asarray(v, dtype=int) for v in J.sparsity().get_triplet())
            values = np.abs(np.asarray(J.nonzeros(), dtype=float)) * scale[columns]
            offset = 0
            for start, stop, _ in others:
                mine = (rows >= offset) & (rows < offset + stop - start)
                row_scale[start:stop] = row_scales(values[mine])
                offset += stop - start
        return NlpScaling(scale=scale, shift=shift, row_scale=row_scale)

    def _costate_sizes(self, Z: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The largest |value| of each added state (lambda, mu) along the guessed path:
        their equations, linear in them, integrated backwards from lambda(tf) = phi_x,
        mu(tf) = phi_p with implicit Euler over the collocation points (stable wherever
        the states' own equations are). A magnitude for the scaling, nothing more: the
        guess is not a solution."""
        augmented, problem, mesh = self.augmented, self.problem, self.mesh
        n, extra = problem.n, augmented.extra
        arguments = [augmented.z, problem.u, problem.p, problem.t]
        rates = cs.Function("extra_rates", arguments, [
            cs.substitute(augmented.extra_dot, extra, cs.DM.zeros(extra.shape)),
            cs.jacobian(augmented.extra_dot, extra)])
        terminal = cs.Function("terminal_gradient", [problem.x, problem.p, problem.t], [
            cs.jacobian(problem.terminal, problem.x), cs.jacobian(problem.terminal, problem.p)])
        p0, times = problem.p0, self.layout.collocation_times
        values = np.zeros(extra.numel())
        phi_x, phi_p = (np.asarray(v, dtype=float).ravel() for v in
                        terminal(Z[:n, -1], p0, mesh.tf))
        for row, value in zip(augmented.lambda_rows, phi_x):
            values[row - n] = value
        for row, value in zip(augmented.mu_rows, phi_p):
            values[row - n] = value
        largest = np.abs(values)
        z = Z.copy()
        z[n:] = 0.0
        for k in range(times.size - 1, -1, -1):
            step = times[k] - (times[k - 1] if k else mesh.t0)
            b, A = (np.asarray(v, dtype=float) for v in rates(z[:, k + 1], U[:, k], p0,
                                                               times[k]))
            try:  # e(t - h) = e(t) - h (A e(t - h) + b), so (I + h A) e(t - h) = e(t) - h b
                values = np.linalg.solve(np.eye(values.size) + step * A,
                                         values - step * b.ravel())
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(values)):
                break
            largest = np.maximum(largest, np.abs(values))
        return largest

    def _layout(self, junctions) -> None:
        """The reference mesh's step sizes at the collocation points (a row), collocation
        times (a row) and quadrature weights (a column): constants, or expressions of the
        free junctions where the mesh has some."""
        mesh = self.mesh
        if junctions is None:
            self._steps = cs.DM(self.layout.step_sizes()).T
            self._collocation_times = self.layout.collocation_times
            self._quadrature = cs.DM(self.layout.quadrature)
            return
        points = self.layout.collocation_count
        breakpoints = [junctions[mesh.free.index(k)] if k in mesh.free else
                       cs.DM(mesh.boundaries[k]) for k in range(mesh.segments + 1)]
        breakpoints = cs.vertcat(*breakpoints)
        lengths = breakpoints[1:] - breakpoints[:-1]  # (segments,)
        owner = np.zeros((points, mesh.segments))  # point i lies in segment k
        start = np.zeros((points, mesh.segments + 1))  # tau_i = b_k + r_i (b_k+1 - b_k)
        weights = np.zeros(points)
        for k in range(mesh.segments):
            rows, basis = np.arange(points)[self.layout.points(k)], self.layout.basis(k)
            owner[rows, k] = 1.0
            start[rows, k] = 1.0 - basis.radau
            start[rows, k + 1] = basis.radau
            weights[rows] = basis.weights
        steps = cs.mtimes(cs.DM(owner), lengths)
        self._steps = steps.T
        self._collocation_times = cs.mtimes(cs.DM(start), breakpoints).T
        self._quadrature = steps * cs.DM(weights)

    def _defects(self, Z, U, P):
        """Collocation Z D^T - h f(Z, U) at the Radau points, and the running cost and
        penalty integrands there."""
        nz = self.nz
        nodes, points = self.layout.node_count, self.layout.collocation_count
        times = self._times(self._collocation_times)
        dynamics = self.augmented.dynamics_function().map(points)
        z_dot, running, penalty = dynamics(Z[:, 1:], U, cs.repmat(P, 1, points), times)
        h = self._steps * self._stretch()
        rows, cols, values = self.layout.differentiation()
        D = cs.DM.triplet(rows.tolist(), cols.tolist(), cs.DM(values), points, nodes)
        return cs.mtimes(Z, D.T) - z_dot * cs.repmat(h, nz, 1), running, penalty

    def _stretch(self):
        """sigma = d t / d tau: 1 on a fixed horizon, (T - T0) / (tf guess - t0 guess) where
        the final (or initial) time is free."""
        if not (self.free_time or self.free_start):
            return 1.0
        mesh = self.mesh
        return (self._T - self._T0) / (mesh.tf - mesh.t0)

    def _times(self, reference):
        """The physical times of reference-mesh times (an array, or a row expression of
        the free junctions), as a row."""
        row = cs.DM(reference).T if isinstance(reference, np.ndarray) else reference
        if not (self.free_time or self.free_start):
            return row
        t0 = self.mesh.t0
        return self._T0 + self._stretch() * (row - t0)

    def _objective_terms(self, Z, U, running, penalty, P):
        """(J, J_c, the method's terminal residual): Radau quadrature of the integrands."""
        weights = self._quadrature
        cost_running = cs.mtimes(running, weights) * self._stretch()
        sensitivity = cs.mtimes(penalty, weights) * self._stretch()
        z_final, T = Z[:, -1], self._T
        residual, terminal_penalty = self.augmented.terminal_function()(z_final, U[:, -1],
                                                                        P, T)
        sensitivity = sensitivity + terminal_penalty
        phi = self.problem.terminal_function_of_time()(z_final[:self.problem.n], P, T) \
            if self.free_time else self.problem.terminal_function()(z_final[:self.problem.n], P)
        return phi + cost_running, sensitivity, residual

    def _objective(self, cost, sensitivity, alpha):
        """The objective and, in the bound modes, the bound as a constraint part. alpha
        is the penalty weight, or the bound of the paper's Problem 1 (J_c <= D) or 2."""
        tf = self.problem.tf
        if self.mode == "penalty":
            return cost + alpha * sensitivity, None
        if self.mode == "bound-sensitivity":  # Problem 1: min J s.t. J_c <= D
            return cost, (sensitivity / alpha - 1.0, np.full(1, -np.inf), np.zeros(1),
                          [("bound on the sensitivity J_c <= D", tf)])  # relative: D spans decades
        return sensitivity, (cost - alpha, np.full(1, -np.inf), np.zeros(1),  # Problem 2
                             [("bound on the cost J <= J_bar", tf)])

    def _pinned_final_control(self, U):
        """The control at the right end of a segment continues that segment's polynomial
        through its other Radau points, on the last segment with a free final time and on
        every segment that ends at a free junction. Left free, the control at such a point
        steers only the end's slopes: at tf it barely moves J (O(h^2)) but moves the
        co-states' terminal values (through x'(tf) and the stop's rate) by O(h), so
        IPOPT's choice of it would decide mu(t0); at a junction it lets the control switch
        inside the segment, just before the junction, so that the junction does not sit
        on the switch and J beats the optimum. None where nothing is pinned (segments of
        degree 1 are never pinned)."""
        mesh, problem = self.mesh, self.problem
        # a control fixed by its bounds (a phase's constant thrust) needs no pinning: the
        # row would be 0 = 0, and its zero Jacobian row leaves IPOPT a rank-deficient NLP;
        # nor does one that a path equality sets at every Radau point, the last included
        # (a singular arc's switching-function rate): pinned too, it would be set twice
        free = [i for i in range(problem.m)
                if not problem.control_lower[i] == problem.control_upper[i]]
        if any(c.lower == c.upper and cs.depends_on(c.expression, problem.u)
               for c in problem.path_constraints):
            free = []
        ending = [j - 1 for j in mesh.free] + ([mesh.segments - 1] if self.free_time else [])
        parts, labels = [], []
        for k in ending:
            d = int(mesh.degrees[k])
            if d < 2 or not free:
                continue
            radau = self.layout.basis(k).radau
            weights = lagrange_matrix(radau[:-1], np.array([1.0]))[0]  # (d - 1,)
            own = U[free, self.layout.points(k)]
            parts.append(own[:, -1] - cs.mtimes(own[:, :-1], cs.DM(weights)))
            where = "tf" if k == mesh.segments - 1 else f"the junction at breakpoint {k + 1}"
            labels += [(f"u({where}) on its segment's polynomial ({problem.controls[i]})",
                        mesh.boundaries[k + 1]) for i in free]
        if not parts:
            return None
        count = len(free) * len(parts)
        return cs.vertcat(*parts), np.zeros(count), np.zeros(count), labels

    def _bounded_after_junctions(self, U):
        """The control polynomial of each segment that starts at a free junction within
        the control bounds at its start, which is no collocation point: otherwise the
        polynomial there is free, and the NLP moves the junction before the switch and
        lets that segment's first instants (where the state's slope follows the
        polynomial) finish it out of bounds. (Bounds at more points of the segments
        beside a junction were tried: minimum fuel on degree 6 then converges to a
        junction 0.027 off its switch, J 9e-5 high.) None without free junctions."""
        mesh, problem = self.mesh, self.problem
        bounded = np.isfinite(problem.control_lower) | np.isfinite(problem.control_upper)
        if not mesh.free or not bounded.any():
            return None
        rows = np.flatnonzero(bounded)
        parts, labels = [], []
        for k in mesh.free:
            weights = self.layout.basis(k).control_at(np.zeros(1))[0]  # (d,)
            parts.append(cs.mtimes(U[rows.tolist(), self.layout.points(k)], cs.DM(weights)))
            labels += [(f"bounds of {problem.controls[i]} after the junction at breakpoint "
                        f"{k}", mesh.boundaries[k]) for i in rows]
        lower = np.tile(problem.control_lower[rows], len(parts))
        upper = np.tile(problem.control_upper[rows], len(parts))
        return cs.vertcat(*parts), lower, upper, labels

    def _user_constraints(self, Z, U, P):
        """The problem's terminal relations and path inequalities, as constraint parts
        (expression, lower, upper, labels)."""
        problem = self.problem
        points, tf = self.layout.collocation_count, problem.tf
        x_final = Z[:problem.n, -1]
        parts = []
        for constraint in problem.terminal_constraints:
            psi = cs.Function("psi", [problem.x, problem.p, problem.t], [constraint.expression])
            parts.append((psi(x_final, P, self._T), np.full(1, constraint.lower),
                          np.full(1, constraint.upper),
                          [(f"terminal constraint {constraint.label}", tf)]))
        if problem.stop is not None:
            parts.append((problem.stop_function()(x_final, P, self._T), np.zeros(1),
                          np.zeros(1), [("the stopping condition time.stop = 0", tf)]))
        times = self._times(self._collocation_times)
        x_nodes = Z[:problem.n, 1:]
        for constraint in problem.path_constraints:
            g = cs.Function("g", [problem.x, problem.u, problem.p, problem.t],
                            [constraint.expression]).map(points)
            parts.append((cs.vec(g(x_nodes, U, cs.repmat(P, 1, points), times)),
                          np.full(points, constraint.lower), np.full(points, constraint.upper),
                          [(f"path constraint {constraint.label}", t)
                           for t in self.layout.collocation_times]))
        augmented = self.augmented
        for label, row in augmented.robust_path:  # the margins' rows (margins.py), <= 0
            h = cs.Function("margin", [augmented.z, problem.u, problem.p, problem.t],
                            [row]).map(points)
            parts.append((cs.vec(h(Z[:, 1:], U, cs.repmat(P, 1, points), times)),
                          np.full(points, -np.inf), np.zeros(points),
                          [(f"path constraint {label}", t) for t in self.layout.collocation_times]))
        for label, row in augmented.robust_terminal:  # at tf, u(tf) the last point's
            h = cs.Function("margin", [augmented.z, problem.u, problem.p, problem.t], [row])
            parts.append((h(Z[:, -1], U[:, -1], P, self._T), np.full(1, -np.inf),
                          np.zeros(1), [(f"terminal constraint {label}", tf)]))
        return parts

    def _bounds(self) -> None:
        problem = self.problem
        n = problem.n
        lbz = np.full((self.nz, self.layout.node_count), -np.inf)
        ubz = np.full((self.nz, self.layout.node_count), np.inf)
        lbz[:n, :] = problem.state_lower[:, None]
        ubz[:n, :] = problem.state_upper[:, None]
        for i in range(n):
            if not np.isnan(problem.x0[i]):
                lbz[i, 0] = ubz[i, 0] = problem.x0[i]
            if not np.isnan(problem.xf[i]):
                lbz[i, -1] = ubz[i, -1] = problem.xf[i]
        for index, value in self.augmented.initial_values.items():
            lbz[n + index, 0] = ubz[n + index, 0] = value
        for index, value in self.augmented.final_values.items():
            lbz[n + index, -1] = ubz[n + index, -1] = value
        lbu = np.repeat(problem.control_lower[:, None], self.layout.collocation_count, axis=1)
        ubu = np.repeat(problem.control_upper[:, None], self.layout.collocation_count, axis=1)
        final = ([problem.tf_lower], [problem.tf_upper]) if self.free_time else ([], [])
        if self.free_start:
            final = ([*final[0], problem.t0_lower], [*final[1], problem.t0_upper])
        lower_j, upper_j = self._junction_bounds()
        self.lbw = np.concatenate([lbz.ravel(order="F"), lbu.ravel(order="F"), lower_j,
                                   final[0]])
        self.ubw = np.concatenate([ubz.ravel(order="F"), ubu.ravel(order="F"), upper_j,
                                   final[1]])

    def _junction_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Each free junction stays within JUNCTION_REACH of either neighbouring segment
        (on the reference mesh): two neighbouring junctions never cross or meet."""
        b, free = self.mesh.boundaries, list(self.mesh.free)
        return (b[free] - JUNCTION_REACH * (b[free] - b[[j - 1 for j in free]]),
                b[free] + JUNCTION_REACH * (b[[j + 1 for j in free]] - b[free]))

    # -- guesses and solving ------------------------------------------------------------

    def initial_guess(self) -> np.ndarray:
        """The user's guesses: linear in time for pairs, co-states zero."""
        problem, mesh = self.problem, self.mesh
        Z = np.zeros((self.nz, self.layout.node_count))
        fraction = (self.layout.node_times - mesh.t0) / (mesh.tf - mesh.t0)
        for i, guess in enumerate(problem.state_guess):
            Z[i] = _profile(guess, fraction)
        U = np.zeros((problem.m, self.layout.collocation_count))
        fraction_u = (self.layout.collocation_times - mesh.t0) / (mesh.tf - mesh.t0)
        for i, guess in enumerate(problem.control_guess):
            U[i] = np.clip(_profile(guess, fraction_u), problem.control_lower[i],
                           problem.control_upper[i])
        extra = self.augmented.guess_extra
        if extra is not None:  # the method's added states along the guessed path
            nodes = self.layout.node_times

            def path(t):
                share = np.array([(t - mesh.t0) / (mesh.tf - mesh.t0)])
                x = np.array([_profile(g, share)[0] for g in problem.state_guess])
                u = np.array([np.clip(_profile(g, share)[0], problem.control_lower[i],
                                      problem.control_upper[i])
                              for i, g in enumerate(problem.control_guess)])
                return x, u

            Z[problem.n:] = extra(nodes, path)
        return self._vector(Z, U, problem.tf, problem.t0)

    def _vector(self, Z: np.ndarray, U: np.ndarray, tf: float, t0: float) -> np.ndarray:
        """The NLP vector: Z, U, the free junctions where they start (the reference
        mesh's breakpoints), the final time and the initial time where they are free."""
        final = ([tf] if self.free_time else []) + ([t0] if self.free_start else [])
        junctions = self.mesh.boundaries[list(self.mesh.free)]
        return np.concatenate([Z.ravel(order="F"), U.ravel(order="F"), junctions, final])

    def start_from(self, solution: Solution) -> np.ndarray:
        """A primal starting point from a solution on any mesh, interpolated onto this one
        (in the fraction of the horizon, when the final time is free)."""
        target = self.mesh.spanned(solution.mesh.t0, solution.tf) \
            if self.free_time or self.free_start else self.mesh
        if solution.mesh == target:
            return self._vector(solution.Z, solution.U, solution.tf, solution.mesh.t0)
        Z, U = solution.layout.interpolate(solution.Z, solution.U, self.layout.on(target))
        return self._vector(Z, U, solution.tf, solution.mesh.t0)

    def _solution(self, alpha: float, par: np.ndarray, outcome: Outcome) -> Solution:
        """The policy's outcome as a Solution on this mesh, with a message where it failed."""
        w, status = outcome.w, outcome.status
        cost, objective, sensitivity = (float(v) for v in self._report(outcome.warm["x"],
                                                                          cs.DM(par)))
        Z, U = self._split(w)
        mesh, collapsed = self._solved_mesh(w)
        U = self._continuous(Z, U, mesh, par)
        if collapsed and status in ("solved", "acceptable"):
            status = "tf_collapsed"
        message = "" if status == "solved" else self.diagnose(w, par)
        if collapsed:
            message = "; ".join(filter(None, [
                f"the final time collapsed onto t0 (tf = {w[-1]:.3g}): the cost is lowest "
                "with no time at all; give time.final.lower", message]))
        if status == "time_limit":
            message = "; ".join(filter(None, [
                f"IPOPT stopped at the alpha's budget of {self.solver_options.max_seconds:g} s "
                "(transcription.max_seconds, --max-seconds)", message]))
        if status == "acceptable":
            message = "; ".join(filter(None, [
                "IPOPT stopped at its acceptable level, not at tol "
                f"{self.solver_options.tol:g}: the optimum is not resolved to the tolerance",
                message]))
        return Solution(alpha=float(alpha), status=status, layout=radau_layout(mesh), Z=Z,
                        U=U, J=cost,
                        J_s=objective, sensitivity=sensitivity,
                        iterations=outcome.iterations, solve_s=outcome.solve_s,
                        functions_s=outcome.functions_s, n=self.problem.n,
                        return_status=outcome.return_status, message=message,
                        nlp_mesh=self.mesh if self.free_time or self.free_start or
                        self.mesh.free else None,
                        warm=outcome.warm)

    def _continuous(self, Z: np.ndarray, U: np.ndarray, mesh: Mesh,
                    par: np.ndarray) -> np.ndarray:
        """U with its angles unwrapped (periodic.py): which controls are angles is found at
        the first solution with finite values and kept for this NLP."""
        if getattr(self, "_periodic", None) is None:
            if not (np.all(np.isfinite(Z)) and np.all(np.isfinite(U))):
                return U
            self._periodic = periodic_controls(self.augmented, Z[:, 1:], U, par[1:],
                                               radau_layout(mesh).collocation_times)
        problem = self.problem
        return unwrapped(U, self._periodic, problem.control_lower, problem.control_upper)

    def _solved_mesh(self, w: np.ndarray) -> tuple[Mesh, bool]:
        """(the solution's own mesh, whether its horizon collapsed): a free final time
        stretches the reference mesh onto [t0, T], T held to its bounds (IPOPT may cross
        them by its bound relaxation); T within COLLAPSED of t0 leaves no horizon."""
        mesh = self.mesh
        if mesh.free:  # the junctions where the solve put them, held to their bounds
            count = self._primal_count()
            lower, upper = self._junction_bounds()
            placed = w[count:count + len(mesh.free)]
            breakpoints = mesh.boundaries.copy()
            breakpoints[list(mesh.free)] = np.where(np.isfinite(placed),
                                                    np.clip(placed, lower, upper), lower)
            mesh = mesh.with_breakpoints(breakpoints)
        if not (self.free_time or self.free_start):
            return mesh, False
        T0, T = self._span(w)
        if not np.isfinite(T) or not np.isfinite(T0) or \
                T - T0 <= COLLAPSED * (self.mesh.tf - self.mesh.t0):
            return mesh, True
        return mesh.spanned(T0, T), False

    def _span(self, w: np.ndarray) -> tuple[float, float]:
        """(T0, T) of the NLP vector w: the free times held to their bounds (IPOPT may
        cross them by its bound relaxation), the fixed ones as they are."""
        problem = self.problem
        T0 = float(np.clip(w[-1], problem.t0_lower, problem.t0_upper)) \
            if self.free_start and np.isfinite(w[-1]) else \
            (np.nan if self.free_start else self.mesh.t0)
        if not self.free_time:
            return T0, self.mesh.tf
        last = w[-2] if self.free_start else w[-1]
        T = float(np.clip(last, problem.tf_lower, problem.tf_upper)) \
            if np.isfinite(last) else np.nan
        return T0, T

    def _primal_count(self) -> int:
        """The states' and controls' variables, first in the NLP vector."""
        return self.nz * self.layout.node_count + self.problem.m * self.layout.collocation_count

    def estimate(self, solution: Solution) -> Accuracy:
        """The GPOPS-II estimate of every segment (radau_accuracy.estimate) at the nominal
        p, of a solution on any mesh."""
        return radau_accuracy.estimate(self.augmented, solution, self.problem.p0)

    @classmethod
    def layout_on(cls, mesh: Mesh) -> RadauLayout:
        return radau_layout(mesh)

    def refined_mesh(self, mesh: Mesh, errors: np.ndarray, tolerance: float) -> Mesh | None:
        """The ph step of Patterson, Hager and Rao (refine.next_mesh)."""
        return next_mesh(mesh, errors, tolerance)

    def check_mesh(self, mesh: Mesh) -> Mesh:
        """Every degree raised by 2 (Mesh.finer)."""
        return mesh.finer()

    def constraint_values(self, w: np.ndarray, par: np.ndarray) -> np.ndarray:
        return self.policy.constraint_values(w, par)

    def _split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The NLP vector as (Z, U): vec(Z) then vec(U), column-major (CasADi's veccat)."""
        count = self.nz * self.layout.node_count
        Z = w[:count].reshape((self.nz, self.layout.node_count), order="F")
        U = w[count:count + self.problem.m * self.layout.collocation_count].reshape(
            (self.problem.m, self.layout.collocation_count), order="F")
        return Z, U

    def diagnose(self, w: np.ndarray, par: np.ndarray) -> str:
        """A hint for a failed solve: the worst constraint, and any runaway variable."""
        hints = []
        worst = self.policy.worst_violation(w, par)
        if worst is not None:
            index, size = worst
            label, t = self.constraint_labels[index]
            hints.append(f"largest violation {size:.3g}: {label} at t = "
                         f"{self._time_at(t, w):.4g}")
        magnitude = np.abs(w)
        magnitude[~np.isfinite(w)] = np.inf
        if magnitude.size and magnitude.max() > 1e6:
            index = int(np.argmax(magnitude))
            name, t = self.variable_labels[index]
            hints.append(f"{name} reaches {w[index]:.3g} at t = {self._time_at(t, w):.4g}: "
                         "check the scaling, bounds and guess")
        return "; ".join(hints)

    def _time_at(self, t: float, w: np.ndarray) -> float:
        """The time of the iterate w at reference-mesh time t: t itself on a fixed
        horizon; stretched onto [T0, T] where an end is free."""
        if not (self.free_time or self.free_start):
            return t
        T0, T = self._span(w)
        if not (np.isfinite(T) and np.isfinite(T0)):
            return t
        t0 = self.mesh.t0
        return T0 + (t - t0) * (T - T0) / (self.mesh.tf - t0)

    def check_guess(self) -> tuple[str, str] | None:
        """(YAML path, message) of the first expression that is not finite at the guess."""
        problem = self.problem
        guess = self.initial_guess()
        Z, U = self._split(guess)
        X, times = Z[:problem.n, 1:], self.layout.collocation_times
        P = np.tile(problem.p0[:, None], (1, times.size))
        arguments = [problem.x, problem.u, problem.p, problem.t]
        checks = [(f"dynamics.{s}", problem.f[i]) for i, s in enumerate(problem.states)]
        checks.append(("cost.running", problem.running))
        checks += [(f"desensitize.weights.{q}", problem.weights[i])
                   for i, q in enumerate(problem.parameters)]
        checks += [(f"constraints.path[{i}]", c.expression) for i, c in
                   enumerate(problem.path_constraints)]
        for path, expression in checks:
            function = cs.Function("check", arguments, [expression]).map(times.size)
            values = np.asarray(function(X, U, P, times)).ravel()
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                j = int(bad[0])
                where = ", ".join([f"t = {times[j]:.4g}"]
                                  + [f"{s} = {X[i, j]:.4g}"
                                     for i, s in enumerate(problem.states)]
                                  + [f"{c} = {U[i, j]:.4g}" for i, c in
                                     enumerate(problem.controls)])
                return path, f"evaluates to {values[j]} at the initial guess ({where}); " \
                    "change the guess or the expression"
        value = float(problem.terminal_function()(Z[:problem.n, -1], problem.p0))
        if not np.isfinite(value):
            return "cost.terminal", f"evaluates to {value} at the initial guess"
        return None


def _override(scales: np.ndarray | None, i: int) -> float | None:
    """The file's `scale:` of variable i, or None for the automatic one."""
    if scales is None or not np.isfinite(scales[i]):
        return None
    return float(scales[i])


def _profile(guess, fraction: np.ndarray) -> np.ndarray:
    if isinstance(guess, tuple):
        return guess[0] + (guess[1] - guess[0]) * fraction
    return np.full(fraction.shape, float(guess))
