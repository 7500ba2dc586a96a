"""A second transcription written in this file alone (issue 34): trapezoidal collocation,
registered as a scheme, chosen by `transcription.method: trapezoid` in a problem file,
and run through everything a study does (sweep with continuation, refinement and its
judgement, Monte-Carlo, the co-state check) with no change to cdoc.

The scheme: states and controls at the breakpoints, z_{k+1} - z_k = h_k (f_k + f_{k+1})/2,
the running cost and the penalty by the trapezoidal rule, the control linear between
breakpoints (a `ControlSignal` of linear pieces) and the states linear too. Its error
estimate per segment is the gap between the trapezoid step and Simpson's rule on the
Hermite cubic through the segment (the trapezoid's local error, h^3 f''/12), times the
number of such segments in the horizon (what the local errors add up to); where that
passes the tolerance the segment is split so that it meets it (the error falls like h^2).
It is a test's scheme: fixed final time, penalty mode, no path or terminal constraints.
"""

import casadi as cs
import numpy as np
import pytest
from conftest import PROBLEMS
from test_optima import zermelo_analytic_x1

import cdoc_cli as cdoc
from cdoc_cli._model.schemes import SCHEMES, Scheme
from cdoc_cli._numerics.accuracy import Accuracy
from cdoc_cli._numerics.control_signal import ControlSignal, Pieces
from cdoc_cli._numerics.layout import Layout
from cdoc_cli._numerics.mesh import Mesh
from cdoc_cli._numerics.nlp_policy import NlpPolicy, SolverOptions
from cdoc_cli._numerics.nlp_scheme import NlpScheme
from cdoc_cli._numerics.solution import Solution


class TrapezoidLayout(Layout):
    """States and controls at the breakpoints, both linear in between."""

    def __init__(self, mesh: Mesh):
        self.mesh = mesh
        self.node_times = mesh.boundaries.copy()
        self.control_times = mesh.boundaries.copy()
        self.pieces = Pieces.linear(mesh.boundaries)
        k = np.arange(mesh.segments)
        self._ends = np.column_stack([k, k + 1]).ravel()  # each piece's two values

    def on(self, mesh: Mesh) -> "TrapezoidLayout":
        return TrapezoidLayout(mesh)

    def state_values(self, Z, t):
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.mesh.t0, self.mesh.tf)
        return np.vstack([np.interp(t, self.node_times, row) for row in Z])

    def control(self, U) -> ControlSignal:
        return ControlSignal(self.pieces, np.atleast_2d(U)[:, self._ends])


class Trapezoid(NlpScheme):
    """Trapezoidal collocation of the desensitized problem on one mesh."""

    def __init__(self, augmented, mesh, solver=None, mode="penalty", graph="SX"):
        problem = augmented.problem
        if problem.free_time or mode != "penalty" or problem.path_constraints or \
                problem.terminal_constraints or augmented.robust_path:
            raise ValueError("the test's trapezoid takes a fixed tf and no constraints")
        self.augmented, self.problem, self.mesh = augmented, problem, mesh
        self.layout = TrapezoidLayout(mesh)
        self.nz = augmented.z.numel()
        self.augmented_names = [*problem.states, *augmented.costate_names]
        self.solver_options = solver or SolverOptions()
        nodes, m, nz = mesh.segments + 1, problem.m, self.nz
        Z, U = cs.SX.sym("Z", nz, nodes), cs.SX.sym("U", m, nodes)
        alpha, P = cs.SX.sym("alpha"), cs.SX.sym("P", problem.l)
        z_dot, running, penalty = augmented.dynamics_function().map(nodes)(
            Z, U, cs.repmat(P, 1, nodes), cs.DM(mesh.boundaries).T)
        h = cs.repmat(cs.DM(mesh.h).T, nz, 1)
        defects = Z[:, 1:] - Z[:, :-1] - 0.5 * h * (z_dot[:, 1:] + z_dot[:, :-1])
        weights = cs.DM(0.5 * (np.r_[mesh.h, 0.0] + np.r_[0.0, mesh.h]))
        residual, terminal_penalty = augmented.terminal_function()(Z[:, -1], U[:, -1], P,
                                                                   problem.tf)
        cost = problem.terminal_function()(Z[:problem.n, -1], P) + cs.mtimes(running, weights)
        sensitivity = cs.mtimes(penalty, weights) + terminal_penalty
        w, par = cs.veccat(Z, U), cs.vertcat(alpha, P)
        g = cs.vertcat(cs.vec(defects), residual)
        self._report = cs.Function("report", [w, par], [cost, cost + alpha * sensitivity,
                                                         sensitivity])
        self._rates = cs.Function("rates", [augmented.z, problem.u, problem.p, problem.t],
                                  [augmented.z_dot])
        lbz, ubz = np.full((nz, nodes), -np.inf), np.full((nz, nodes), np.inf)
        lbz[:problem.n], ubz[:problem.n] = problem.state_lower[:, None], \
            problem.state_upper[:, None]
        for i in range(problem.n):
            for column, value in ((0, problem.x0[i]), (-1, problem.xf[i])):
                if not np.isnan(value):
                    lbz[i, column] = ubz[i, column] = value
        for column, fixed in ((0, augmented.initial_values), (-1, augmented.final_values)):
            for index, value in fixed.items():
                lbz[problem.n + index, column] = ubz[problem.n + index, column] = value
        lbu = np.repeat(problem.control_lower[:, None], nodes, axis=1)
        ubu = np.repeat(problem.control_upper[:, None], nodes, axis=1)
        lbw = np.concatenate([lbz.ravel(order="F"), lbu.ravel(order="F")])
        ubw = np.concatenate([ubz.ravel(order="F"), ubu.ravel(order="F")])
        self.variable_count, self.constraint_count = w.numel(), g.numel()
        self.policy = NlpPolicy({"x": w, "p": par, "f": cost + alpha * sensitivity, "g": g},
                                lbw, ubw, np.zeros(g.numel()), np.zeros(g.numel()),
                                self.solver_options)

    @classmethod
    def layout_on(cls, mesh):
        return TrapezoidLayout(mesh)

    def _split(self, w):
        nodes = self.mesh.segments + 1
        Z = w[:self.nz * nodes].reshape((self.nz, nodes), order="F")
        return Z, w[self.nz * nodes:].reshape((self.problem.m, nodes), order="F")

    def initial_guess(self):
        fraction = (self.mesh.boundaries - self.mesh.t0) / (self.mesh.tf - self.mesh.t0)

        def profile(guess):
            return guess[0] + (guess[1] - guess[0]) * fraction if isinstance(guess, tuple) \
                else np.full(fraction.size, float(guess))

        Z = np.zeros((self.nz, fraction.size))
        for i, guess in enumerate(self.problem.state_guess):
            Z[i] = profile(guess)
        U = np.array([profile(g) for g in self.problem.control_guess])
        return np.concatenate([Z.ravel(order="F"), U.ravel(order="F")])

    def start_from(self, solution):
        Z, U = solution.layout.interpolate(solution.Z, solution.U, self.layout)
        return np.concatenate([Z.ravel(order="F"), U.ravel(order="F")])

    def check_guess(self):
        return None

    def _primal_count(self):
        return self.variable_count

    def _solution(self, alpha, par, outcome):
        cost, objective, sensitivity = (float(v) for v in self._report(outcome.w, par))
        Z, U = self._split(outcome.w)
        return Solution(alpha=float(alpha), status=outcome.status, layout=self.layout, Z=Z,
                        U=U, J=cost, J_s=objective, sensitivity=sensitivity,
                        iterations=outcome.iterations, solve_s=outcome.solve_s,
                        n=self.problem.n, return_status=outcome.return_status,
                        warm=outcome.warm)

    def estimate(self, solution):
        """Simpson on the Hermite cubic against the trapezoid, per segment, times the
        segments in the horizon, relative to 1 + |z|."""
        mesh, Z, U = solution.mesh, solution.Z, solution.U
        p0, t = self.problem.p0, mesh.boundaries
        rates = self._rates.map(t.size)
        f = np.asarray(rates(Z, U, np.tile(p0[:, None], (1, t.size)), t[None, :]))
        h = mesh.h[None, :]
        z_mid = 0.5 * (Z[:, :-1] + Z[:, 1:]) + h / 8 * (f[:, :-1] - f[:, 1:])
        u_mid = 0.5 * (U[:, :-1] + U[:, 1:])
        f_mid = np.asarray(self._rates.map(mesh.segments)(
            z_mid, u_mid, np.tile(p0[:, None], (1, mesh.segments)),
            0.5 * (t[:-1] + t[1:])[None, :]))
        simpson = Z[:, :-1] + h / 6 * (f[:, :-1] + 4 * f_mid + f[:, 1:])
        scale = 1.0 + np.maximum(np.abs(Z[:, :-1]), np.abs(Z[:, 1:]))
        relative = np.abs(simpson - Z[:, 1:]) / scale * (mesh.tf - mesh.t0) / h
        return Accuracy(errors=np.max(relative, axis=0), worst_state=np.argmax(relative, 0))

    def refined_mesh(self, mesh, errors, tolerance):
        if np.all(errors <= tolerance):
            return None
        breakpoints = [mesh.t0]
        for k, error in enumerate(errors):
            parts = 1 if error <= tolerance else \
                int(np.clip(np.ceil(np.sqrt(error / tolerance)), 2, 10))
            breakpoints += list(np.linspace(mesh.boundaries[k], mesh.boundaries[k + 1],
                                            parts + 1)[1:])
        return Mesh(breakpoints, 1)

    def check_mesh(self, mesh):
        """Every segment halved."""
        middle = 0.5 * (mesh.boundaries[:-1] + mesh.boundaries[1:])
        return Mesh(np.sort(np.r_[mesh.boundaries, middle]), 1)


@pytest.fixture
def trapezoid_file(monkeypatch, tmp_path):
    """Zermelo (a fixed tf, the paper's section 4.1) with the file choosing the scheme."""
    monkeypatch.setitem(SCHEMES, "trapezoid", Scheme("trapezoid", "trapezoidal collocation",
                                                     lambda: Trapezoid))
    text = (PROBLEMS / "zermelo.yaml").read_text()
    path = tmp_path / "zermelo_trapezoid.yaml"
    path.write_text(text.replace("method: radau", "method: trapezoid"))
    return path


def test_the_scheme_is_second_order_on_the_linear_tangent_optimum(trapezoid_file):
    # uniform meshes, no refinement: the error in J falls by 4 when h halves
    exact = -zermelo_analytic_x1(10.0)
    errors = []
    for segments in (20, 40, 80):
        problem = cdoc.load(trapezoid_file, alpha=[0.0], segments=segments, refine=False)
        assert isinstance(problem.study.transcription, Trapezoid)
        solved = problem.solve(0.0)
        errors.append(abs(solved.J - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert ratios == pytest.approx([4.0, 4.0], rel=0.05)
    assert "transcription: trapezoidal collocation (trapezoid)" in \
        cdoc.load(trapezoid_file).describe()


def test_refinement_sweep_montecarlo_and_check_run_on_the_scheme(trapezoid_file):
    from scipy.integrate import solve_ivp

    tolerance = 1e-6
    problem = cdoc.load(trapezoid_file, alpha=[0.0, 1.0], segments=10, tolerance=tolerance)
    sweep = problem.sweep()
    exact = -zermelo_analytic_x1(10.0)
    radau = cdoc.load(PROBLEMS / "zermelo.yaml", alpha=[0.0, 1.0], tolerance=1e-9).sweep()
    for solved, reference in zip(sweep.solutions, radau.solutions):
        # refined by its own estimate and moves until J replays to the tolerance and
        # mu(t0) matches the replayed control's dJ/dp: judged `solved` by cdoc's judge
        assert solved.status == "solved", solved.message
        assert solved.layout.__class__ is TrapezoidLayout
        assert solved.mesh.segments > 100  # second order: many segments for 1e-6
        # the other scheme, solved independently at 1e-9, agrees to the tolerance
        # (measured: J 1.05e-6 relative, mu(t0) 4.2e-7)
        assert solved.J == pytest.approx(reference.J, rel=2 * tolerance)
        assert solved.mu0 == pytest.approx(reference.mu0, rel=2 * tolerance)
    assert sweep.solutions[0].J == pytest.approx(exact, rel=2 * tolerance)
    # Monte-Carlo: each draw is the linear control replayed on its perturbed model, as a
    # hand-written scipy replay of np.interp(u) gives it
    result = problem.montecarlo(sweep, samples=6, seed=3)
    solution = sweep.solutions[1]
    t_nodes, u_nodes = solution.mesh.boundaries, solution.U[0]
    frame = result.table[result.table["alpha"] == 1.0]
    assert len(frame) == 6
    for p, J in zip(result.draws[0], frame["J"]):
        def rhs(t, x, p=p):
            u = np.interp(t, t_nodes, u_nodes)
            return [np.cos(u) + p * x[1], np.sin(u)]
        x = [0.0, 0.0]
        for a, b in zip(t_nodes[:-1], t_nodes[1:]):  # restarted at every kink of u
            x = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        assert J == pytest.approx(-x[0], abs=1e-9)
    # the co-states are the cost-to-go's gradients (central differences of replays)
    check = problem.check(sweep, times=3, tolerance=1e-3)
    assert check.passed, check.table


def test_a_run_writes_its_tables_and_reads_its_solutions_back_with_the_scheme(
        trapezoid_file, tmp_path):
    # the cache keeps only values and the mesh: they are laid out again by the scheme
    problem = cdoc.load(trapezoid_file, alpha=[0.0], segments=40, refine=False, samples=4)
    first = problem.run(tmp_path / "out", montecarlo=True, plots=False)
    again = problem.run(tmp_path / "out", montecarlo=True, plots=False)
    (solution,), (cached,) = first.solutions, again.solutions
    assert cached.from_cache and isinstance(cached.layout, TrapezoidLayout)
    assert cached.J == solution.J and np.array_equal(cached.U, solution.U)
    assert cached.control(0.37) == pytest.approx(solution.control(0.37), abs=0)
    assert (tmp_path / "out" / "montecarlo.csv").exists()
