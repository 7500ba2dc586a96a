"""Meshes as data (breakpoints and a degree per segment), control signals, and solutions
that carry their own grid: the shapes refinement and free time build on."""

import numpy as np
import pytest
from conftest import PROBLEMS, study
from test_optima import zermelo_analytic_x1

from cdoc_cli._model.formulations import METHODS
from cdoc_cli._model.spec import load_spec, method_variant
from cdoc_cli._numerics.control_signal import ControlSignal
from cdoc_cli._numerics.mesh import Mesh
from cdoc_cli._numerics.radau_basis import radau_layout
from cdoc_cli._replay.simulate import Replayer
from cdoc_cli._studies.study import Study

# Crowded where Zermelo's heading turns fastest, and of three different degrees.
BREAKPOINTS = [0.0, 0.1, 0.25, 0.4, 0.47, 0.53, 0.6, 0.75, 0.9, 1.0]
DEGREES = [6, 8, 7, 10, 9, 10, 7, 8, 6]


@pytest.fixture(scope="module")
def mixed():
    return radau_layout(Mesh(BREAKPOINTS, DEGREES))


def test_a_mixed_mesh_counts_and_integrates_exactly(mixed):
    assert mixed.mesh.segments == 9 and mixed.mesh.uniform_degree is None
    assert mixed.collocation_count == sum(DEGREES) and mixed.node_count == sum(DEGREES) + 1
    assert mixed.node_times[0] == 0.0 and mixed.node_times[-1] == 1.0
    assert np.all(np.diff(mixed.node_times) > 0)
    # Radau quadrature on each segment is exact to degree 2 d_k - 2 (>= 10 here).
    assert mixed.quadrature @ mixed.collocation_times**4 == pytest.approx(0.2, rel=1e-14)
    assert "9 segments x degrees 6..10 = 71 collocation points" == mixed.mesh.describe()


def test_mixed_mesh_polynomials_and_their_derivatives_are_exact(mixed):
    cubic = lambda t: 1 - 2 * t + 3 * t**2 - 4 * t**3  # noqa: E731 - degree 3 <= every d_k
    Z = cubic(mixed.node_times)[None, :]
    t = np.linspace(0, 1, 101)
    assert mixed.state_values(Z, t)[0] == pytest.approx(cubic(t), abs=1e-12)
    rows, cols, values = mixed.differentiation()
    D = np.zeros((mixed.collocation_count, mixed.node_count))
    np.add.at(D, (rows, cols), values)
    derivative = (D @ Z[0]) / mixed.step_sizes()
    tc = mixed.collocation_times
    assert derivative == pytest.approx(-2 + 6 * tc - 12 * tc**2, abs=1e-10)


def test_interpolation_onto_another_mesh_keeps_polynomials(mixed):
    uniform = radau_layout(Mesh.uniform(0.0, 1.0, 6, 4))
    quadratic = lambda t: np.vstack([2 + t - t**2, np.cos(0 * t)])  # noqa: E731
    Z = quadratic(mixed.node_times)
    U = quadratic(mixed.collocation_times)
    Z2, U2 = mixed.interpolate(Z, U, uniform)
    assert Z2 == pytest.approx(quadratic(uniform.node_times), abs=1e-12)
    assert U2 == pytest.approx(quadratic(uniform.collocation_times), abs=1e-12)


def test_a_finer_mesh_raises_each_degree_or_splits_at_the_limit():
    mesh = Mesh([0.0, 1.0, 3.0], [4, 59])
    finer = mesh.finer()
    assert list(finer.boundaries) == [0.0, 1.0, 2.0, 3.0]
    assert list(finer.degrees) == [6, 59, 59]


def test_a_control_signal_is_its_polynomials_inside_and_held_beyond(mixed):
    values = np.vstack([mixed.collocation_times**2])
    u = mixed.control(values)
    t = np.linspace(0, 1, 57)
    assert u(t)[0] == pytest.approx(t**2, abs=1e-12)  # degree 2 <= every d_k - 1
    assert u([-1.0, 2.0])[0] == pytest.approx([0.0, 1.0], abs=1e-12)  # u(t0), u(tf) held
    with pytest.raises(ValueError, match="71 values"):
        ControlSignal(mixed.pieces, values[:, :-1])


def test_a_signal_may_jump_at_a_breakpoint():
    mesh = radau_layout(Mesh([0.0, 1.0, 2.0], [2, 2]))
    values = np.array([[1.0, 1.0, 5.0, 5.0]])  # 1 on the first segment, 5 on the second
    u = mesh.control(values)
    assert u([0.5, 0.999999, 1.0, 1.5])[0] == pytest.approx([1, 1, 5, 5])


@pytest.fixture(scope="module")
def zermelo_on_mixed(mixed):
    spec = load_spec(PROBLEMS / "zermelo.yaml")
    s = Study(spec, mesh=mixed.mesh)
    return s, s.sweep([0.0, 100.0])


def test_zermelo_solves_on_a_mixed_mesh_and_replays_to_its_J(zermelo_on_mixed, mixed):
    s, solutions = zermelo_on_mixed
    replayer = Replayer(s.problem)
    for solution in solutions:
        assert solution.solved and solution.mesh is mixed.mesh
        replayed = replayer.run(solution.control, s.problem.p0[:, None], solution.x0).J[0]
        assert replayed == pytest.approx(solution.J, abs=1e-9)
    # 71 points placed where the heading turns: the linear-tangent optimum to 1e-9.
    assert -solutions[0].J == pytest.approx(zermelo_analytic_x1(), abs=1e-9)


def test_the_solution_knows_its_grid_and_its_sensitivity(zermelo_on_mixed):
    s, solutions = zermelo_on_mixed
    for solution in solutions:
        assert solution.mu0.shape == (1,)
        assert solution.mu0[0] == solution.states_at(0.0)[4, 0]  # mu_p(t0), computed once
    # A warm start on another mesh goes through the interpolated solution.
    uniform = s.on_mesh(Mesh.uniform(0.0, 1.0, 20, 4))
    warm = uniform.transcription.solve(100.0, warm=solutions[1])
    cold = study("zermelo").transcription.solve(100.0)
    assert warm.solved and warm.J == pytest.approx(cold.J, abs=1e-7)
    assert warm.iterations < cold.iterations


@pytest.mark.parametrize("name", sorted(METHODS))
def test_every_registered_method_builds_what_its_entry_says(name):
    spec = method_variant(load_spec(PROBLEMS / "zermelo.yaml"), name)
    s = Study(spec)
    n, l = s.problem.n, s.problem.l
    assert s.transcription.nz == n + METHODS[name].extra_states(n, l)
    assert s.augmented.has_costates == (METHODS[name].dJ_dp == "costates")


def test_the_fine_grid_ends_on_each_breakpoint_exactly(zermelo_on_mixed):
    # a + (b - a) * 10 / 10 rounds past b for these two (found by search); solve_ivp refuses a
    # t_eval outside its span, which broke montecarlo_trajectories.png on a free-time run.
    a, b = 0.033585575305464355, 0.8574042765875693
    assert a + (b - a) * 10 / 10 > b
    s, solutions = zermelo_on_mixed
    control = solutions[0].control
    mesh = radau_layout(Mesh([a, b], [control.pieces.nodes[0].size]))
    moved = mesh.control(control.values[:, :mesh.collocation_count])
    replayer = Replayer(s.problem)
    t, x = replayer.trajectories(moved, s.problem.p0[:, None], per_segment=10)
    assert t[-1] == b and np.array_equal(t, Replayer.grid(moved))
    assert np.all(np.isfinite(x))


class _Control:
    """A stand-in for a Solution: a mesh and a control given as a function of t."""

    def __init__(self, mesh, law):
        self.mesh, self.law = mesh, law
        self.U = law(radau_layout(mesh).collocation_times)[None, :]

    def control(self, t):
        return self.law(np.asarray(t))[None, :]


def test_control_gaps_mark_where_two_controls_differ_visibly():
    from cdoc_cli._numerics.accuracy import control_gaps

    mesh = Mesh(np.linspace(0.0, 1.0, 11), [4] * 10)
    smooth = _Control(mesh, lambda t: np.sin(t))
    # a jump of 0.5 on segment 3, a barely visible 2e-3 bump on segment 7: only the jump
    bumped = _Control(mesh, lambda t: np.sin(t) + 0.5 * ((t > 0.3) & (t < 0.4))
                      + 2e-3 * ((t > 0.7) & (t < 0.8)))
    assert np.flatnonzero(control_gaps(smooth, bumped)).tolist() == [3]


def test_control_gaps_keep_the_largest_when_every_gap_is_below_the_floor():
    # Robbins' problem: J moves on degree + 2 although the controls agree to 1e-4 of
    # their size everywhere. Dropping every segment stopped refinement silently; the
    # segments that differ most are still where to refine.
    from cdoc_cli._numerics.accuracy import control_gaps

    mesh = Mesh(np.linspace(0.0, 1.0, 11), [4] * 10)
    smooth = _Control(mesh, lambda t: np.sin(t))
    nudged = _Control(mesh, lambda t: np.sin(t) + 1e-4 * ((t > 0.5) & (t < 0.6))
                      + 1e-6 * ((t > 0.1) & (t < 0.2)))
    gaps = control_gaps(smooth, nudged)
    assert np.flatnonzero(gaps).tolist() == [5]
    assert gaps[5] == pytest.approx(1e-4 / (1 + np.sin(radau_layout(mesh).collocation_times).max()))


def test_a_control_leaving_its_bound_at_a_segment_start_counts_in_the_estimate():
    # issue 23, item 2: the segment's start is not a collocation point, so a control
    # polynomial that leaves its bound there (u = -5.058 for a bound of -5 in the report)
    # was seen by no check; the estimate now counts it. u does not enter the dynamics
    # here, so only the bound can raise the estimate of the bent control.
    from dataclasses import replace

    import cdoc_cli as cdoc

    problem = cdoc.load({
        "name": "bent", "time": {"initial": 0.0, "final": 1.0},
        "states": {"x": {"initial": 1.0}}, "controls": {"u": {"lower": -1.0, "upper": 1.0}},
        "parameters": {"p": {"nominal": 1.0, "range": [0.9, 1.1]}},
        "dynamics": {"x": "-p*x"}, "cost": {"running": "x^2 + (u - 0.5)^2"},
        "desensitize": {"weights": {"p": 1.0}, "alpha": [0]},
        "transcription": {"segments": 10, "degree": 4}})
    transcription = problem.study.transcription
    solution = transcription.solve(0.0)
    before = transcription.estimate(solution).errors[0]
    radau = solution.layout.basis(0).radau  # (0, 1]: the start is not among them
    U = solution.U.copy()
    U[0, :4] = 1.0 - 2.0 * (radau - radau[0])  # on the bound at the first Radau point,
    # inside it at the others, past it before them (a falling line through them)
    start = float(np.polyval(np.polyfit(radau, U[0, :4], 3), 0.0))  # u(s = 0), by numpy
    assert start > 1.1
    share = solution.mesh.h[0] / (solution.mesh.tf - solution.mesh.t0)
    excess = (start - 1.0) / 2.0 * share
    after = transcription.estimate(replace(solution, U=U)).errors[0]
    assert before < 1e-6 < excess and after == pytest.approx(excess, rel=1e-9)


def test_a_signal_may_be_held_or_linear_on_pieces_of_its_own():
    import pickle

    from cdoc_cli._numerics.control_signal import Pieces

    held = ControlSignal(Pieces.held([0.0, 1.0, 2.0]), np.array([[3.0, 5.0]]))
    assert held([0.5, 1.0, 1.5, 9.0])[0] == pytest.approx([3.0, 5.0, 5.0, 5.0], abs=0)
    linear = ControlSignal(Pieces.linear([0.0, 1.0, 2.0]), np.array([[0.0, 1.0, 1.0, 3.0]]))
    assert linear([0.25, 1.0, 1.5, -1.0])[0] == pytest.approx([0.25, 1.0, 2.0, 0.0],
                                                               abs=1e-15)
    assert linear(1.0, right_closed=True)[0] == pytest.approx([1.0], abs=1e-15)
    again = pickle.loads(pickle.dumps(linear))
    assert again.pieces == linear.pieces and np.array_equal(again.values, linear.values)
