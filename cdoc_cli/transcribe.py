"""Desensitized problem + hp Radau mesh -> one IPOPT NLP, solved for any alpha.

The NLP is built once per (problem, mesh) with alpha and the nominal parameters as NLP
parameters, so a sweep re-solves the same object. Unknowns: the states z = [x, extra]
(extra = lambda, mu for C-DOC) at the N d + 1 state nodes and the controls at the N d
Radau points. Constraints: collocation Z D^T = h f(Z, U) at the Radau points, x(t0),
x(tf) where fixed, the method's terminal conditions (lambda(tf) = dphi/dx,
mu(tf) = dphi/dp for C-DOC), terminal equalities, path inequalities. In the bound modes
alpha is the bound of the paper's Problem 1 (J_c <= D) or Problem 2 (J <= J_bar).
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from .collocation import Mesh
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


@dataclass
class Solution:
    """One solved alpha: node values and what the sweep table reports."""

    alpha: float
    status: str
    Z: np.ndarray  # (n + extra, N d + 1) states [x, extra] at the state nodes
    U: np.ndarray  # (m, N d) controls at the Radau points
    J: float
    J_s: float
    sensitivity: float
    iterations: int
    solve_s: float
    return_status: str = ""
    message: str = ""  # for a failed solve: where it went wrong
    from_cache: bool = False  # read back from the results folder, not solved in this run
    warm: dict = field(default_factory=dict, repr=False)  # x, lam_x, lam_g to restart from

    @property
    def solved(self) -> bool:
        return self.status == "solved"


class Transcription:
    """The collocation NLP of one augmented problem on one mesh."""

    MODES = ("penalty", "bound-sensitivity", "bound-cost")

    def __init__(self, augmented: Desensitized, segments: int | None = None,
                 degree: int | None = None, mode: str = "penalty"):
        if mode not in self.MODES:
            raise ValueError(f"mode must be one of {self.MODES}")
        self.mode = mode
        model = augmented.model
        spec = model.spec
        self.augmented = augmented
        self.model = model
        self.mesh = Mesh(model.t0, model.tf, segments or spec.transcription.segments,
                         degree or spec.transcription.degree)
        self.nz = augmented.z.numel()
        self.augmented_names = [*model.states, *augmented.costate_names]
        self._build()
        self._bounds()

    # -- construction -------------------------------------------------------------------

    def _build(self) -> None:
        aug, model, mesh = self.augmented, self.model, self.mesh
        n, l, nz, m = model.n, model.l, self.nz, model.m
        nodes, points = mesh.node_count, mesh.collocation_count
        Z = cs.SX.sym("Z", nz, nodes)
        U = cs.SX.sym("U", m, points)
        alpha = cs.SX.sym("alpha")
        P = cs.SX.sym("P", l)
        times = cs.DM(mesh.collocation_times).T
        dynamics = aug.dynamics_function().map(points)
        z_dot, running, penalty = dynamics(Z[:, 1:], U, cs.repmat(P, 1, points), times)
        h = cs.DM(np.repeat(mesh.h, mesh.degree)).T
        rows, cols, values = mesh.differentiation()
        D = cs.DM.triplet(rows.tolist(), cols.tolist(), cs.DM(values), points, nodes)
        defects = cs.mtimes(Z, D.T) - z_dot * cs.repmat(h, nz, 1)

        weights = cs.DM(mesh.quadrature)
        cost_running = cs.mtimes(running, weights)
        sensitivity = cs.mtimes(penalty, weights)
        z_final = Z[:, -1]
        x_final = z_final[:n]
        residual, terminal_penalty = aug.terminal_function()(z_final, P)
        sensitivity = sensitivity + terminal_penalty
        cost = model.terminal_function()(x_final, P) + cost_running
        names = self.augmented_names
        constraints = [cs.vec(defects), residual]
        lower = [np.zeros(defects.numel() + residual.numel())]
        upper = [np.zeros(defects.numel() + residual.numel())]
        labels = [(f"collocation of {names[i]}'", t) for t in mesh.collocation_times
                  for i in range(nz)]
        labels += [(f"terminal condition of {name}", model.tf)
                   for name in (names[n:] if residual.numel() else [])]
        # alpha is the penalty weight, or the bound of the paper's Problems 1 and 2.
        if self.mode == "penalty":
            objective = cost + alpha * sensitivity
        elif self.mode == "bound-sensitivity":  # Problem 1: min J s.t. J_c <= D
            objective = cost
            constraints.append(sensitivity / alpha - 1.0)  # relative: D spans decades
            lower.append(np.full(1, -np.inf))
            upper.append(np.zeros(1))
            labels.append(("bound on the sensitivity J_c <= D", model.tf))
        else:  # Problem 2: min J_c s.t. J <= J_bar
            objective = sensitivity
            constraints.append(cost - alpha)
            lower.append(np.full(1, -np.inf))
            upper.append(np.zeros(1))
            labels.append(("bound on the cost J <= J_bar", model.tf))
        spec_constraints = model.spec.constraints
        for text, psi in zip(spec_constraints.terminal, model.terminal_constraints):
            psi_function = cs.Function("psi", [model.x, model.p, model.t], [psi])
            constraints.append(psi_function(x_final, P, model.tf))
            lower.append(np.zeros(1))
            upper.append(np.zeros(1))
            labels.append((f"terminal constraint {text}", model.tf))
        x_nodes = Z[:n, 1:]
        for text, (g, low, high) in zip(spec_constraints.path, model.path_constraints):
            g_function = cs.Function("g", [model.x, model.u, model.p, model.t], [g]).map(points)
            constraints.append(cs.vec(g_function(x_nodes, U, cs.repmat(P, 1, points), times)))
            lower.append(np.full(points, low))
            upper.append(np.full(points, high))
            labels += [(f"path constraint {text}", t) for t in mesh.collocation_times]
        self.constraint_labels = labels
        self.variable_labels = ([(names[i], t) for t in mesh.node_times for i in range(nz)]
                                + [(c, t) for t in mesh.collocation_times
                                   for c in model.controls])

        w = cs.veccat(Z, U)
        parameters = cs.vertcat(alpha, P)
        self._report = cs.Function("report", [w, parameters], [cost, objective, sensitivity])
        self._constraint_function = cs.Function("g", [w, parameters], [cs.vertcat(*constraints)])
        self.lbg = np.concatenate(lower)
        self.ubg = np.concatenate(upper)
        self.variable_count = w.numel()
        self.constraint_count = self.lbg.size
        spec = model.spec.solver
        options = {
            "ipopt.tol": spec.tol,
            "ipopt.max_iter": spec.max_iter,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
            "show_eval_warnings": False,
        }
        user = {f"ipopt.{key}": value for key, value in spec.ipopt.items()}
        options.update(user)
        nlp = {"x": w, "p": parameters, "f": objective, "g": cs.vertcat(*constraints)}
        self._nlp = nlp
        self._warm_options = {**options, **WARM_START, **user}
        self._warm_solver = None  # built on the first warm-started solve
        self.solver = cs.nlpsol("cdoc", "ipopt", nlp, options)

    @property
    def warm_solver(self):
        """The same NLP with IPOPT's warm-start options (built once, when first needed)."""
        if self._warm_solver is None:
            self._warm_solver = cs.nlpsol("cdoc_warm", "ipopt", self._nlp, self._warm_options)
        return self._warm_solver

    def _bounds(self) -> None:
        model, mesh, spec = self.model, self.mesh, self.model.spec
        lbz = np.full((self.nz, mesh.node_count), -np.inf)
        ubz = np.full((self.nz, mesh.node_count), np.inf)
        _path_bounds(lbz, ubz, [spec.states[name] for name in model.states])
        for i, name in enumerate(model.states):
            state = spec.states[name]
            if state.initial is not None:
                lbz[i, 0] = ubz[i, 0] = state.initial
            if state.final is not None:
                lbz[i, -1] = ubz[i, -1] = state.final
        for index, value in self.augmented.initial_values.items():
            lbz[model.n + index, 0] = ubz[model.n + index, 0] = value
        lbu = np.full((model.m, mesh.collocation_count), -np.inf)
        ubu = np.full((model.m, mesh.collocation_count), np.inf)
        _path_bounds(lbu, ubu, [spec.controls[name] for name in model.controls])
        self.lbw = np.concatenate([lbz.ravel(order="F"), lbu.ravel(order="F")])
        self.ubw = np.concatenate([ubz.ravel(order="F"), ubu.ravel(order="F")])

    # -- guesses and solving ------------------------------------------------------------

    def initial_guess(self) -> np.ndarray:
        """The user's guesses: linear in time for pairs, co-states zero."""
        model, mesh, spec = self.model, self.mesh, self.model.spec
        Z = np.zeros((self.nz, mesh.node_count))
        fraction = (mesh.node_times - mesh.t0) / (mesh.tf - mesh.t0)
        for i, name in enumerate(model.states):
            Z[i] = _profile(_state_guess(spec.states[name]), fraction)
        U = np.zeros((model.m, mesh.collocation_count))
        fraction_u = (mesh.collocation_times - mesh.t0) / (mesh.tf - mesh.t0)
        for i, name in enumerate(model.controls):
            control = spec.controls[name]
            guess = control.guess if control.guess is not None else 0.0
            U[i] = np.clip(_profile(guess, fraction_u), _or(control.lower, -np.inf),
                           _or(control.upper, np.inf))
        return np.concatenate([Z.ravel(order="F"), U.ravel(order="F")])

    def solve(self, alpha: float, warm: Solution | None = None,
              parameters: np.ndarray | None = None, start: np.ndarray | None = None
              ) -> Solution:
        """Solve at one alpha (or bound), from the user's guess, from the primal point
        `start`, or warm-started (primal and dual) from the solution `warm`."""
        p0 = self.model.p0 if parameters is None else np.asarray(parameters, dtype=float)
        par = np.concatenate([[alpha], p0])
        arguments = dict(lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg, p=par)
        solver = self.solver
        if warm is not None and warm.warm:
            arguments.update(x0=warm.warm["x"], lam_x0=warm.warm["lam_x"],
                             lam_g0=warm.warm["lam_g"])
            solver = self.warm_solver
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
        message = "" if status == "solved" else self.diagnose(w, par)
        return Solution(alpha=float(alpha), status=status, Z=Z, U=U, J=cost, J_s=objective,
                        sensitivity=sensitivity, iterations=int(stats.get("iter_count", 0)),
                        solve_s=elapsed, return_status=return_status, message=message,
                        # CasADi DMs, handed back to IPOPT as they are by the next solve
                        warm={"x": result["x"], "lam_x": result["lam_x"],
                              "lam_g": result["lam_g"]})

    def _split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The NLP vector as (Z, U): vec(Z) then vec(U), column-major (CasADi's veccat)."""
        count = self.nz * self.mesh.node_count
        Z = w[:count].reshape((self.nz, self.mesh.node_count), order="F")
        U = w[count:].reshape((self.model.m, self.mesh.collocation_count), order="F")
        return Z, U

    def diagnose(self, w: np.ndarray, par: np.ndarray) -> str:
        """A hint for a failed solve: the worst constraint, and any runaway variable."""
        hints = []
        g = np.asarray(self._constraint_function(w, par)).ravel()
        violation = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        violation[~np.isfinite(g)] = np.inf
        if violation.size and violation.max() > 10 * self.model.spec.solver.tol:
            index = int(np.argmax(violation))
            label, t = self.constraint_labels[index]
            hints.append(f"largest violation {violation[index]:.3g}: {label} at t = {t:.4g}")
        magnitude = np.abs(w)
        magnitude[~np.isfinite(w)] = np.inf
        if magnitude.size and magnitude.max() > 1e6:
            index = int(np.argmax(magnitude))
            name, t = self.variable_labels[index]
            hints.append(f"{name} reaches {w[index]:.3g} at t = {t:.4g}: check the scaling, "
                         "bounds and guess")
        return "; ".join(hints)

    def check_guess(self) -> tuple[str, str] | None:
        """(YAML path, message) of the first expression that is not finite at the guess."""
        model, mesh = self.model, self.mesh
        guess = self.initial_guess()
        Z, U = self._split(guess)
        X, times = Z[:model.n, 1:], mesh.collocation_times
        P = np.tile(model.p0[:, None], (1, times.size))
        arguments = [model.x, model.u, model.p, model.t]
        checks = [(f"dynamics.{s}", model.f[i]) for i, s in enumerate(model.states)]
        checks.append(("cost.running", model.running))
        checks += [(f"desensitize.weights.{q}", model.weights[i])
                   for i, q in enumerate(model.parameters)]
        checks += [(f"constraints.path[{i}]", g) for i, (g, _, _) in
                   enumerate(model.path_constraints)]
        for path, expression in checks:
            function = cs.Function("check", arguments, [expression]).map(times.size)
            values = np.asarray(function(X, U, P, times)).ravel()
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                j = int(bad[0])
                where = ", ".join([f"t = {times[j]:.4g}"]
                                  + [f"{s} = {X[i, j]:.4g}" for i, s in enumerate(model.states)]
                                  + [f"{c} = {U[i, j]:.4g}" for i, c in
                                     enumerate(model.controls)])
                return path, f"evaluates to {values[j]} at the initial guess ({where}); " \
                    "change the guess or the expression"
        terminal = cs.Function("phi", [model.x, model.p], [cs.substitute(model.terminal, model.t,
                                                                          model.tf)])
        value = float(terminal(Z[:model.n, -1], model.p0))
        if not np.isfinite(value):
            return "cost.terminal", f"evaluates to {value} at the initial guess"
        return None

    # -- reading solutions back ---------------------------------------------------------

    def mu0(self, solution: Solution) -> np.ndarray:
        """mu(t0), the sensitivity dJ/dp of the cost to a constant change of p (C-DOC)."""
        if not self.augmented.has_costates:
            raise ValueError(f"method {self.augmented.method} has no co-states")
        n = self.model.n
        return solution.Z[2 * n:, 0]

    def states_at(self, solution: Solution, t) -> np.ndarray:
        """Augmented states [x, lambda, mu] at times t through the collocation polynomials."""
        return self.mesh.state_values(solution.Z, t)

    def controls_at(self, solution: Solution, t) -> np.ndarray:
        """Controls at times t through the segments' control polynomials."""
        return self.mesh.control_values(solution.U, t)


def _path_bounds(lower: np.ndarray, upper: np.ndarray, entries) -> None:
    """Fill rows of bound arrays with each entry's lower and upper bounds, where given."""
    for i, entry in enumerate(entries):
        if entry.lower is not None:
            lower[i, :] = entry.lower
        if entry.upper is not None:
            upper[i, :] = entry.upper


def _or(value, default):
    return default if value is None else value


def _state_guess(state) -> float | tuple[float, float]:
    if state.guess is not None:
        return state.guess
    if state.initial is not None and state.final is not None:
        return (state.initial, state.final)
    if state.initial is not None:
        return state.initial
    if state.final is not None:
        return state.final
    return 0.0


def _profile(guess, fraction: np.ndarray) -> np.ndarray:
    if isinstance(guess, tuple):
        return guess[0] + (guess[1] - guess[0]) * fraction
    return np.full(fraction.shape, float(guess))
