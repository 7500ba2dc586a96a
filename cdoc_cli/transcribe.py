"""Desensitized problem + hp Radau mesh + solver options -> one IPOPT NLP, for any alpha.

The NLP is built once per (problem, mesh) with alpha and the nominal parameters as NLP
parameters, so a sweep re-solves the same object. Unknowns: the states z = [x, extra]
(extra = lambda, mu for C-DOC) at the sum(d_k) + 1 state nodes and the controls at the
sum(d_k) Radau points. Constraints: collocation Z D^T = h f(Z, U) at the Radau points, x(t0),
x(tf) where fixed, the method's terminal conditions (lambda(tf) = dphi/dx,
mu(tf) = dphi/dp for C-DOC), terminal equalities, path inequalities. In the bound modes
alpha is the bound of the paper's Problem 1 (J_c <= D) or Problem 2 (J <= J_bar).

A free final time is one more unknown, T, last in the NLP vector. The mesh is then the
reference mesh on [t0, tf guess], and time is scaled onto it: t = t0 + sigma (tau - t0),
sigma = (T - t0) / (tf guess - t0), so the rates and the quadrature gain the factor sigma;
a solution's own mesh is the reference mesh stretched onto [t0, T]. A stopping condition
is imposed at T as a terminal equality s(x(T), p, T) = 0.
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as cs
import numpy as np

from .collocation import Mesh, lagrange_matrix
from .control_signal import ControlSignal
from .desensitize import Desensitized

# IPOPT options for a solve started from a neighbouring alpha's primal-dual solution: a
# small barrier parameter and tight bound pushes keep the iterate where it starts.
WARM_START = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
}

@dataclass(frozen=True)
class SolverOptions:
    """IPOPT's tolerance and iteration limit, and the numerical pass-through options
    (already checked against the allow-list)."""

    tol: float = 1e-8
    max_iter: int = 3000
    ipopt: dict = field(default_factory=dict)


IPOPT_STATUS = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "acceptable",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "max_iter",
    "Restoration_Failed": "restoration_failed",
    "Invalid_Number_Detected": "nan_or_inf",
    "Error_In_Step_Computation": "step_failed",
    "Search_Direction_Becomes_Too_Small": "search_direction_too_small",
    "Diverging_Iterates": "diverging",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
    "User_Requested_Stop": "interrupted",
    "Not_Enough_Degrees_Of_Freedom": "too_few_degrees_of_freedom",
    "Invalid_Option": "invalid_ipopt_option",
}


def check_ipopt_options(options: dict) -> str | None:
    """Why IPOPT refuses the pass-through options (solver.ipopt), or None if it takes them.

    Tried on a one-variable problem, with IPOPT's own complaints (printed on the C
    stdout) silenced: an unknown name or a bad value fails when the solver is built."""
    x = cs.SX.sym("x")
    settings = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                "error_on_fail": False, "ipopt.max_iter": 1,
                **{f"ipopt.{key}": value for key, value in options.items()}}
    try:
        with _quiet_stdout():
            solver = cs.nlpsol("probe", "ipopt", {"x": x, "f": (x - 1) ** 2}, settings)
            solver(x0=0)
    except RuntimeError as error:
        unknown = [line for line in str(error).splitlines() if "No such IPOPT option" in line]
        if unknown:
            return unknown[-1].split(": ", 1)[-1]
        return "IPOPT refused a value among " + ", ".join(f"{k}: {v}" for k, v in options.items())
    if solver.stats().get("return_status") == "Invalid_Option":
        return "IPOPT refused a value among " + ", ".join(f"{k}: {v}" for k, v in options.items())
    return None


@contextmanager
def _quiet_stdout():
    """Send file descriptor 1 (where IPOPT prints) to /dev/null for a moment."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@dataclass(frozen=True)
class Solution:
    """One solved alpha on its own mesh: node values and what the sweep table reports.
    Made once; a refined, judged or re-timed solution is a new one (`dataclasses.replace`)."""

    alpha: float
    status: str
    mesh: Mesh  # the solution's own time grid
    Z: np.ndarray  # (n + extra, nodes) states [x, extra] at the state nodes
    U: np.ndarray  # (m, points) controls at the Radau points
    J: float
    J_s: float
    sensitivity: float
    iterations: int
    solve_s: float
    n: int = 0  # the original states are the first n rows of Z
    functions_s: float = float("nan")  # of solve_s, the time IPOPT spent in the NLP's functions
    nlp_mesh: Mesh | None = None  # the NLP's reference mesh, where it is not `mesh`
    mu0: np.ndarray = field(default_factory=lambda: np.zeros(0))  # dJ/dp at p0, set once
    error_estimate: float = float("nan")  # largest relative state error (accuracy.py)
    return_status: str = ""
    message: str = ""  # for a failed solve: where it went wrong
    from_cache: bool = False  # read back from the results folder, not solved in this run
    warm: dict = field(default_factory=dict, repr=False)  # x, lam_x, lam_g to restart from
    bounds: dict | None = field(default=None, repr=False)  # the polish's, where it removed some

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def tf(self) -> float:
        """The final time: fixed, or solved for (free final time)."""
        return self.mesh.tf

    @property
    def reference_mesh(self) -> Mesh:
        """The mesh of the NLP this solution came from (a warm start needs the same)."""
        return self.mesh if self.nlp_mesh is None else self.nlp_mesh

    @property
    def converged(self) -> bool:
        """IPOPT found an optimum on this mesh (accurate to the tolerance or not)."""
        return self.status in ("solved", "inaccurate")

    @property
    def control(self) -> ControlSignal:
        """The open-loop control u(t): the collocation polynomial of U on this mesh."""
        return ControlSignal(self.mesh, self.U)

    @property
    def x0(self) -> np.ndarray:
        """x(t0): the fixed values where the problem fixes them (held exactly by IPOPT),
        the solved ones where it leaves them free; every replay starts here."""
        return self.Z[:self.n, 0].copy()

    def states_at(self, t) -> np.ndarray:
        """The augmented states [x, extra] at times t through the collocation polynomials."""
        return self.mesh.state_values(self.Z, t)

    def controls_at(self, t) -> np.ndarray:
        return self.control(t)


class Transcription:
    """The collocation NLP of one desensitized problem on one mesh."""

    MODES = ("penalty", "bound-sensitivity", "bound-cost")
    GRAPHS = {"SX": cs.SX, "MX": cs.MX}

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
        self.mesh = mesh
        self.solver_options = solver or SolverOptions()
        self.nz = augmented.z.numel()
        self.augmented_names = [*self.problem.states, *augmented.costate_names]
        self._build()
        self._bounds()

    # -- construction -------------------------------------------------------------------

    def _build(self) -> None:
        problem, mesh = self.problem, self.mesh
        symbolic: Any = self.GRAPHS[self.graph]  # cs.SX or cs.MX
        Z = symbolic.sym("Z", self.nz, mesh.node_count)
        U = symbolic.sym("U", problem.m, mesh.collocation_count)
        alpha = symbolic.sym("alpha")
        P = symbolic.sym("P", problem.l)
        T = symbolic.sym("T") if self.free_time else None
        self._T = T if self.free_time else problem.tf
        defects, running, penalty = self._defects(Z, U, P)
        cost, sensitivity, residual = self._objective_terms(Z, U, running, penalty, P)
        names = self.augmented_names
        constraints = [cs.vec(defects), residual]
        lower = [np.zeros(defects.numel() + residual.numel())]
        upper = [np.zeros(defects.numel() + residual.numel())]
        labels = [(f"collocation of {names[i]}'", t) for t in mesh.collocation_times
                  for i in range(self.nz)]
        labels += [(f"terminal condition of {name}", problem.tf)
                   for name in (names[problem.n:] if residual.numel() else [])]
        objective, bound = self._objective(cost, sensitivity, alpha)
        for part in [bound, self._pinned_final_control(U), *self._user_constraints(Z, U, P)]:
            if part is not None:
                constraints.append(part[0])
                lower.append(part[1])
                upper.append(part[2])
                labels += part[3]
        self.constraint_labels = labels
        self.variable_labels = ([(names[i], t) for t in mesh.node_times for i in range(self.nz)]
                                + [(c, t) for t in mesh.collocation_times
                                   for c in problem.controls])
        if self.free_time:
            self.variable_labels.append(("the final time tf", mesh.tf))

        w = cs.veccat(Z, U, T) if T is not None else cs.veccat(Z, U)
        parameters = cs.vertcat(alpha, P)
        g = cs.vertcat(*constraints)
        self._report = cs.Function("report", [w, parameters], [cost, objective, sensitivity])
        self._constraint_function = cs.Function("g", [w, parameters], [g])
        self.lbg = np.concatenate(lower)
        self.ubg = np.concatenate(upper)
        self.variable_count = w.numel()
        self.constraint_count = self.lbg.size
        options, user = self._ipopt_options()
        nlp = {"x": w, "p": parameters, "f": objective, "g": g}
        self._nlp = nlp
        self._warm_options = {**options, **WARM_START, **user}
        self._warm_solver = None  # built on the first warm-started solve
        self.solver = cs.nlpsol("cdoc", "ipopt", nlp, options)

    def _defects(self, Z, U, P):
        """Collocation Z D^T - h f(Z, U) at the Radau points, and the running cost and
        penalty integrands there."""
        mesh, nz = self.mesh, self.nz
        nodes, points = mesh.node_count, mesh.collocation_count
        times = self._times(mesh.collocation_times)
        dynamics = self.augmented.dynamics_function().map(points)
        z_dot, running, penalty = dynamics(Z[:, 1:], U, cs.repmat(P, 1, points), times)
        h = cs.DM(mesh.step_sizes()).T * self._stretch()
        rows, cols, values = mesh.differentiation()
        D = cs.DM.triplet(rows.tolist(), cols.tolist(), cs.DM(values), points, nodes)
        return cs.mtimes(Z, D.T) - z_dot * cs.repmat(h, nz, 1), running, penalty

    def _stretch(self):
        """sigma = d t / d tau: 1 on a fixed final time, (T - t0) / (tf guess - t0) free."""
        if not self.free_time:
            return 1.0
        mesh = self.mesh
        return (self._T - mesh.t0) / (mesh.tf - mesh.t0)

    def _times(self, reference: np.ndarray):
        """The physical times of reference-mesh times, as a row."""
        if not self.free_time:
            return cs.DM(reference).T
        t0 = self.mesh.t0
        return t0 + self._stretch() * cs.DM(reference - t0).T

    def _objective_terms(self, Z, U, running, penalty, P):
        """(J, J_c, the method's terminal residual): Radau quadrature of the integrands."""
        weights = cs.DM(self.mesh.quadrature)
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
        """With a free final time, u(tf) continues the last segment's polynomial through
        its other Radau points. Left free, the control at the last point steers only the
        final slopes: it barely moves J (O(h^2)) but moves the co-states' terminal values
        (through x'(tf) and the stop's rate) by O(h), so IPOPT's choice of it would decide
        mu(t0). None on a fixed final time or a last segment of degree 1."""
        mesh = self.mesh
        d = int(mesh.degrees[-1])
        if not self.free_time or d < 2:
            return None
        radau = mesh.basis(mesh.segments - 1).radau
        weights = lagrange_matrix(radau[:-1], np.array([1.0]))[0]  # (d - 1,)
        last = U[:, -d:]
        pinned = last[:, -1] - cs.mtimes(last[:, :-1], cs.DM(weights))
        m = self.problem.m
        return (pinned, np.zeros(m), np.zeros(m),
                [(f"u(tf) on the last segment's polynomial ({c})", mesh.tf)
                 for c in self.problem.controls])

    def _user_constraints(self, Z, U, P):
        """The problem's terminal equalities and path inequalities, as constraint parts
        (expression, lower, upper, labels)."""
        problem, mesh = self.problem, self.mesh
        points, tf = mesh.collocation_count, problem.tf
        x_final = Z[:problem.n, -1]
        parts = []
        for constraint in problem.terminal_constraints:
            psi = cs.Function("psi", [problem.x, problem.p, problem.t], [constraint.expression])
            parts.append((psi(x_final, P, self._T), np.zeros(1), np.zeros(1),
                          [(f"terminal constraint {constraint.label}", tf)]))
        if problem.stop is not None:
            parts.append((problem.stop_function()(x_final, P, self._T), np.zeros(1),
                          np.zeros(1), [("the stopping condition time.stop = 0", tf)]))
        times = self._times(mesh.collocation_times)
        x_nodes = Z[:problem.n, 1:]
        for constraint in problem.path_constraints:
            g = cs.Function("g", [problem.x, problem.u, problem.p, problem.t],
                            [constraint.expression]).map(points)
            parts.append((cs.vec(g(x_nodes, U, cs.repmat(P, 1, points), times)),
                          np.full(points, constraint.lower), np.full(points, constraint.upper),
                          [(f"path constraint {constraint.label}", t)
                           for t in mesh.collocation_times]))
        return parts

    def _ipopt_options(self) -> tuple[dict, dict]:
        """CasADi/IPOPT options for the cold solver, and the user's pass-through part."""
        solver = self.solver_options
        options = {
            "ipopt.tol": solver.tol,
            "ipopt.max_iter": solver.max_iter,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
            "show_eval_warnings": False,
        }
        user = {f"ipopt.{key}": value for key, value in solver.ipopt.items()}
        options.update(user)
        return options, user

    def polish_solver(self, start) -> cs.Function:
        """The warm-start solver with few iterations: a polish that does not converge at
        once is given up, not pursued. An iterate that grows past POLISH_RUNAWAY times
        the first polished start ends it too (IPOPT's diverging_iterates_tol): without
        the removed bounds a direction may have no curvature, and IPOPT's steps then run
        off, each dearer than the last. Built when first needed."""
        if getattr(self, "_polish_solver", None) is None:
            scale = 1.0 + float(np.max(np.abs(np.asarray(start)), initial=0.0))
            options = {**self._warm_options, "ipopt.max_iter": POLISH_ITERATIONS,
                       "ipopt.diverging_iterates_tol": POLISH_RUNAWAY * scale}
            self._polish_solver = self._another_solver("cdoc_polish", options)
        return self._polish_solver

    @property
    def warm_solver(self):
        """The same NLP with IPOPT's warm-start options (built once, when first needed)."""
        if self._warm_solver is None:
            self._warm_solver = self._another_solver("cdoc_warm", self._warm_options)
        return self._warm_solver

    def _another_solver(self, name: str, options: dict):
        """An IPOPT solver of this NLP with other options, given the first solver's
        derivative functions instead of generating them again (a third of the build on
        Zermelo; the same iterates to the bit). Where the first has none to give (a
        quasi-Newton Hessian, say), they are generated."""
        try:
            shared = {option: self.solver.get_function(function) for option, function in
                      (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"),
                       ("grad_f", "nlp_grad_f"))}
        except RuntimeError:
            shared = {}
        return cs.nlpsol(name, "ipopt", self._nlp, {**options, **shared})

    def _bounds(self) -> None:
        problem, mesh = self.problem, self.mesh
        n = problem.n
        lbz = np.full((self.nz, mesh.node_count), -np.inf)
        ubz = np.full((self.nz, mesh.node_count), np.inf)
        lbz[:n, :] = problem.state_lower[:, None]
        ubz[:n, :] = problem.state_upper[:, None]
        for i in range(n):
            if not np.isnan(problem.x0[i]):
                lbz[i, 0] = ubz[i, 0] = problem.x0[i]
            if not np.isnan(problem.xf[i]):
                lbz[i, -1] = ubz[i, -1] = problem.xf[i]
        for index, value in self.augmented.initial_values.items():
            lbz[n + index, 0] = ubz[n + index, 0] = value
        lbu = np.repeat(problem.control_lower[:, None], mesh.collocation_count, axis=1)
        ubu = np.repeat(problem.control_upper[:, None], mesh.collocation_count, axis=1)
        final = ([problem.tf_lower], [problem.tf_upper]) if self.free_time else ([], [])
        self.lbw = np.concatenate([lbz.ravel(order="F"), lbu.ravel(order="F"), final[0]])
        self.ubw = np.concatenate([ubz.ravel(order="F"), ubu.ravel(order="F"), final[1]])

    # -- guesses and solving ------------------------------------------------------------

    def initial_guess(self) -> np.ndarray:
        """The user's guesses: linear in time for pairs, co-states zero."""
        problem, mesh = self.problem, self.mesh
        Z = np.zeros((self.nz, mesh.node_count))
        fraction = (mesh.node_times - mesh.t0) / (mesh.tf - mesh.t0)
        for i, guess in enumerate(problem.state_guess):
            Z[i] = _profile(guess, fraction)
        U = np.zeros((problem.m, mesh.collocation_count))
        fraction_u = (mesh.collocation_times - mesh.t0) / (mesh.tf - mesh.t0)
        for i, guess in enumerate(problem.control_guess):
            U[i] = np.clip(_profile(guess, fraction_u), problem.control_lower[i],
                           problem.control_upper[i])
        return self._vector(Z, U, problem.tf)

    def _vector(self, Z: np.ndarray, U: np.ndarray, tf: float) -> np.ndarray:
        final = [tf] if self.free_time else []
        return np.concatenate([Z.ravel(order="F"), U.ravel(order="F"), final])

    def start_from(self, solution: Solution) -> np.ndarray:
        """A primal starting point from a solution on any mesh, interpolated onto this one
        (in the fraction of the horizon, when the final time is free)."""
        target = self.mesh.rescaled(solution.tf) if self.free_time else self.mesh
        if solution.mesh == target:
            return self._vector(solution.Z, solution.U, solution.tf)
        Z, U = solution.mesh.interpolate(solution.Z, solution.U, target)
        return self._vector(Z, U, solution.tf)

    def solve(self, alpha: float, warm: Solution | None = None,
              parameters: np.ndarray | None = None, start: np.ndarray | None = None,
              bounds: dict | None = None, polish: bool = False,
              using: cs.Function | None = None) -> Solution:
        """Solve at one alpha (or bound), from the user's guess, from the primal point
        `start`, or warm-started (primal and dual) from the solution `warm` on this mesh.
        `bounds` (lbx, ubx, lbg, ubg) replaces the NLP's bounds, and `polish` uses the
        short warm-start solver (both for `polish`); `using` is another warm-start solver
        of this NLP (for `tighten`)."""
        p0 = self.problem.p0 if parameters is None else np.asarray(parameters, dtype=float)
        par = np.concatenate([[alpha], p0])
        arguments = dict(lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg, p=par)
        arguments.update(bounds or {})
        solver = self.solver
        if warm is not None and warm.warm and warm.reference_mesh == self.mesh:
            arguments.update(x0=warm.warm["x"], lam_x0=warm.warm["lam_x"],
                             lam_g0=warm.warm["lam_g"])
            solver = using or (self.polish_solver(warm.warm["x"]) if polish
                               else self.warm_solver)
        elif warm is not None:
            arguments["x0"] = self.start_from(warm)
        else:
            arguments["x0"] = self.initial_guess() if start is None else start
        clock = time.perf_counter()
        result = solver(**arguments)
        elapsed = time.perf_counter() - clock
        stats = solver.stats()
        w = np.asarray(result["x"]).ravel()
        return_status = str(stats.get("return_status", "unknown"))
        if return_status == "User_Requested_Stop":
            raise KeyboardInterrupt  # Ctrl-C inside IPOPT: not a result to record
        status = IPOPT_STATUS.get(return_status, return_status.lower())
        cost, objective, sensitivity = (float(v) for v in self._report(result["x"],
                                                                          cs.DM(par)))
        if status == "solved" and not np.all(np.isfinite(w)):
            status = "nan_or_inf"
        Z, U = self._split(w)
        mesh, collapsed = self._solved_mesh(w)
        if collapsed and status in ("solved", "acceptable"):
            status = "tf_collapsed"
        message = "" if status == "solved" else self.diagnose(w, par)
        if collapsed:
            message = "; ".join(filter(None, [
                f"the final time collapsed onto t0 (tf = {w[-1]:.3g}): the cost is lowest "
                "with no time at all; give time.final.lower", message]))
        if status == "acceptable":
            message = "; ".join(filter(None, [
                "IPOPT stopped at its acceptable level, not at tol "
                f"{self.solver_options.tol:g}: the optimum is not resolved to the tolerance",
                message]))
        return Solution(alpha=float(alpha), status=status, mesh=mesh, Z=Z, U=U, J=cost,
                        J_s=objective, sensitivity=sensitivity,
                        iterations=int(stats.get("iter_count", 0)), solve_s=elapsed,
                        functions_s=sum(value for key, value in stats.items()
                                        if key.startswith("t_wall_nlp_")),
                        n=self.problem.n, return_status=return_status, message=message,
                        nlp_mesh=self.mesh if self.free_time else None,
                        # CasADi DMs, handed back to IPOPT as they are by the next solve
                        warm={"x": result["x"], "lam_x": result["lam_x"],
                              "lam_g": result["lam_g"]})

    def _solved_mesh(self, w: np.ndarray) -> tuple[Mesh, bool]:
        """(the solution's own mesh, whether its horizon collapsed): a free final time
        stretches the reference mesh onto [t0, T], T held to its bounds (IPOPT may cross
        them by its bound relaxation); T within COLLAPSED of t0 leaves no horizon."""
        if not self.free_time:
            return self.mesh, False
        t0, reference = self.mesh.t0, self.mesh.tf
        T = float(np.clip(w[-1], self.problem.tf_lower, self.problem.tf_upper)) \
            if np.isfinite(w[-1]) else np.nan
        if not np.isfinite(T) or T - t0 <= COLLAPSED * (reference - t0):
            return self.mesh, True
        return self.mesh.rescaled(T), False

    def polish(self, solution: Solution, rounds: int = 6) -> Solution:
        """The solution again with the inequalities it does not touch removed: IPOPT's
        barrier keeps an iterate off inactive bounds by about sqrt(barrier / weight),
        which J hardly notices but the co-states do (NOTES-numerics). A bound or path
        inequality counts as inactive where the solution is farther from it than 1e-9
        (relative to 1 + |bound|); if the polished solution crosses one, that one is put
        back and the polish repeated. Returns `solution` itself when nothing is inactive
        or the polish does not converge."""
        if solution.reference_mesh != self.mesh or not solution.warm:
            return solution
        w, par, g = self._point(solution)
        keep_x = _touching(w, self.lbw, self.ubw) | self._flat(w, par, solution.warm["lam_g"])
        keep_g = _touching(g, self.lbg, self.ubg)
        if keep_x.all() and keep_g.all():
            return solution
        for _ in range(rounds):
            bounds = {"lbx": np.where(keep_x, self.lbw, -np.inf),
                      "ubx": np.where(keep_x, self.ubw, np.inf),
                      "lbg": np.where(keep_g, self.lbg, -np.inf),
                      "ubg": np.where(keep_g, self.ubg, np.inf)}
            warm = {"x": solution.warm["x"],
                    "lam_x": np.where(keep_x, np.asarray(solution.warm["lam_x"]).ravel(), 0.0),
                    "lam_g": np.where(keep_g, np.asarray(solution.warm["lam_g"]).ravel(), 0.0)}
            start = replace(solution, warm=warm)
            polished = self.solve(solution.alpha, warm=start, bounds=bounds, polish=True)
            if polished.status != "solved":
                return solution
            pw = np.asarray(polished.warm["x"]).ravel()
            pg = np.asarray(self._constraint_function(pw, par)).ravel()
            crossed_x = _crossed(pw, self.lbw, self.ubw) & ~keep_x
            crossed_g = _crossed(pg, self.lbg, self.ubg) & ~keep_g
            if not (crossed_x.any() or crossed_g.any()):
                return replace(polished, bounds=bounds,
                               solve_s=polished.solve_s + solution.solve_s,
                               iterations=polished.iterations + solution.iterations)
            keep_x |= crossed_x
            keep_g |= crossed_g
        return solution

    def tighten(self, solution: Solution, gap: float) -> Solution:
        """The solution again, warm-started, with IPOPT's barrier driven on down until the
        duality gap it leaves (barrier_gap) is about `gap`: each inequality's
        complementarity at most `gap` over their number. IPOPT's tol bounds each
        complementarity, not their sum, and a bang-bang control on a fine mesh has
        hundreds of active bounds (minimum fuel on 401 points: J 1.9e-6 above the NLP's
        optimum at tol 1e-8; tightened in 3 iterations, 5e-8). Returns `solution` itself
        when the tightened solve does not converge within POLISH_ITERATIONS: where the
        barrier held a control off a bound it then meets (Goddard's boundary arc), the
        tightened path is another one, dearer to find than the gap is worth."""
        if solution.reference_mesh != self.mesh or not solution.warm:
            return solution
        bounds = solution.bounds or {"lbx": self.lbw, "ubx": self.ubw, "lbg": self.lbg,
                                     "ubg": self.ubg}
        count = max(1, _inequality_count(bounds))
        each = gap / count
        options = {**self._warm_options, "ipopt.compl_inf_tol": each,
                   "ipopt.bound_relax_factor": 0.0, "ipopt.max_iter": POLISH_ITERATIONS,
                   "ipopt.mu_min": min(1e-11, each / 10),
                   "ipopt.mu_init": max(self.barrier_gap(solution) / count, each)}
        tightened = self.solve(solution.alpha, warm=solution, bounds=solution.bounds,
                               using=self._another_solver("cdoc_tight", options))
        if tightened.status != "solved":
            return solution
        return replace(tightened, bounds=solution.bounds,
                       solve_s=tightened.solve_s + solution.solve_s,
                       iterations=tightened.iterations + solution.iterations)

    def _point(self, solution: Solution) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w, par, g) of a solution of this NLP: its variables, parameters and constraints."""
        w = np.asarray(solution.warm["x"]).ravel()
        par = np.concatenate([[solution.alpha], self.problem.p0])
        return w, par, np.asarray(self._constraint_function(w, par)).ravel()

    def touches_an_inequality(self, solution: Solution) -> bool:
        """Whether the solution sits on a bound of a state or a control, or on a path
        constraint, anywhere (equalities and the final time's bounds aside): where an
        inequality becomes active the control may switch or bend inside a segment, and
        the collocation polynomials then smear the corner without any state error that
        the estimate would see."""
        if solution.reference_mesh != self.mesh or not solution.warm:
            return False
        w, _, g = self._point(solution)
        count = self.nz * self.mesh.node_count + self.problem.m * self.mesh.collocation_count
        return _touches(w[:count], self.lbw[:count], self.ubw[:count]) or \
            _touches(g, self.lbg, self.ubg)

    def barrier_gap(self, solution: Solution) -> float:
        """|The sum of the products multiplier x distance to its bound| over every finite
        bound and inequality: how far IPOPT's interior point leaves the objective from the
        optimum of the NLP, above it by its barrier (the duality gap), below it where its
        bound relaxation lets a value cross a bound by 1e-8. It grows with the number of
        active bounds (a bang-bang control on a fine mesh)."""
        if solution.reference_mesh != self.mesh or not solution.warm:
            return 0.0
        w, _, g = self._point(solution)
        total = 0.0
        for values, lam, lower, upper in (
                (w, solution.warm["lam_x"], self.lbw, self.ubw),
                (g, solution.warm["lam_g"], self.lbg, self.ubg)):
            lam = np.asarray(lam).ravel()
            inequality = lower < upper
            above = inequality & (lam > 0) & np.isfinite(upper)
            below = inequality & (lam < 0) & np.isfinite(lower)
            total += float(np.sum(lam[above] * (upper[above] - values[above])))
            total += float(np.sum(-lam[below] * (values[below] - lower[below])))
        return abs(total)

    def _flat(self, w: np.ndarray, par: np.ndarray, lam_g) -> np.ndarray:
        """Variables along which the Lagrangian has no curvature at w (a zero diagonal of
        its Hessian): the polish keeps their bounds, because without one IPOPT's step
        along a linear direction runs off (minimum fuel's cost up + un went to -4e9, at
        seconds an iteration). All of them where the Hessian is not exact."""
        try:
            hessian = self.solver.get_function("nlp_hess_l")
        except RuntimeError:
            return np.ones(w.size, dtype=bool)
        diagonal = np.abs(np.asarray(cs.diag(hessian(w, par, 1.0, lam_g))).ravel())
        return diagonal <= 1e-14 * max(1.0, float(np.max(diagonal, initial=0.0)))

    def _split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The NLP vector as (Z, U): vec(Z) then vec(U), column-major (CasADi's veccat)."""
        count = self.nz * self.mesh.node_count
        Z = w[:count].reshape((self.nz, self.mesh.node_count), order="F")
        U = w[count:count + self.problem.m * self.mesh.collocation_count].reshape(
            (self.problem.m, self.mesh.collocation_count), order="F")
        return Z, U

    def diagnose(self, w: np.ndarray, par: np.ndarray) -> str:
        """A hint for a failed solve: the worst constraint, and any runaway variable."""
        hints = []
        g = np.asarray(self._constraint_function(w, par)).ravel()
        violation = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        violation[~np.isfinite(g)] = np.inf
        if violation.size and violation.max() > 10 * self.solver_options.tol:
            index = int(np.argmax(violation))
            label, t = self.constraint_labels[index]
            hints.append(f"largest violation {violation[index]:.3g}: {label} at t = "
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
        """The time of the iterate w at reference-mesh time t: t itself on a fixed final
        time; stretched onto [t0, T] with a free one (T the last entry of w)."""
        T = w[-1] if self.free_time else None
        if T is None or not np.isfinite(T):
            return t
        t0 = self.mesh.t0
        return t0 + (t - t0) * (T - t0) / (self.mesh.tf - t0)

    def check_guess(self) -> tuple[str, str] | None:
        """(YAML path, message) of the first expression that is not finite at the guess."""
        problem, mesh = self.problem, self.mesh
        guess = self.initial_guess()
        Z, U = self._split(guess)
        X, times = Z[:problem.n, 1:], mesh.collocation_times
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


POLISH_GAP = 1e-9  # relative distance beyond which a bound counts as not touched
# Relative distance within which an inequality counts as active for suspecting a corner of
# the control (Transcription.touches_an_inequality): IPOPT ends 1e-9 to 1e-6 off an active
# bound, and a false suspicion costs only the check.
ACTIVE_GAP = 1e-4
COLLAPSED = 1e-6  # a free tf this close to t0 (relative to the guessed duration) is none
# A polish starts at the solution: every one that converged on the problems of problems/,
# problems/published/, tests/problems/ and benchmarks/ took at most 8 iterations, and one
# that does not converge can cost seconds an iteration (the Goddard rocket: 60 iterations
# in 12 s, for a solve of 0.6 s), so 20 iterations is where a polish is given up.
POLISH_ITERATIONS = 20
POLISH_RUNAWAY = 1e4  # a polish whose iterate grows this much past its start has run off


def _near(values: np.ndarray, lower: np.ndarray, upper: np.ndarray, gap: float) -> np.ndarray:
    """Entries within `gap` (relative to 1 + |bound|) of a finite bound."""
    near_lower = np.isfinite(lower) & (values - lower <= gap * (1 + np.abs(lower)))
    near_upper = np.isfinite(upper) & (upper - values <= gap * (1 + np.abs(upper)))
    return near_lower | near_upper


def _inequality_count(bounds: dict) -> int:
    """The finite bounds and inequality sides among NLP bounds (equalities aside)."""
    count = 0
    for lower, upper in ((bounds["lbx"], bounds["ubx"]), (bounds["lbg"], bounds["ubg"])):
        inequality = lower < upper
        count += int(np.sum(inequality & np.isfinite(lower)))
        count += int(np.sum(inequality & np.isfinite(upper)))
    return count


def _touching(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Entries whose value is within POLISH_GAP of a finite bound (or that are fixed)."""
    unbounded = ~np.isfinite(lower) & ~np.isfinite(upper)
    return _near(values, lower, upper, POLISH_GAP) | unbounded | (lower == upper)


def _touches(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Any inequality (lower < upper) with `values` within ACTIVE_GAP of a finite bound."""
    return bool(np.any(_near(values, lower, upper, ACTIVE_GAP) & (lower < upper)))


def _crossed(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Entries beyond a finite bound (by more than IPOPT's feasibility slack)."""
    slack = 1e-9 * (1 + np.abs(values))
    return (np.isfinite(lower) & (values < lower - slack)) | \
        (np.isfinite(upper) & (values > upper + slack))


def _profile(guess, fraction: np.ndarray) -> np.ndarray:
    if isinstance(guess, tuple):
        return guess[0] + (guess[1] - guess[0]) * fraction
    return np.full(fraction.shape, float(guess))
