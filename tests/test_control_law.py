"""The control-law seam (issue 22): every replay asks a law for u(t, x). A toy law written
in one class below (a constant offset; a state feedback) replays Monte-Carlo through the
fast, stepped, adaptive and CVODES replays, checked against numbers made without the law:
the shifted polynomial, and scipy integrating the closed loop written out by hand."""

import pickle

import numpy as np
import pytest
from conftest import PROBLEMS
from scipy.integrate import solve_ivp
from test_junctions import study_of

from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._numerics.control_law import Clipped, OpenLoop
from cdoc_cli._numerics.control_signal import ControlSignal, Pieces
from cdoc_cli._numerics.radau_basis import radau_points
from cdoc_cli._replay.simulate import CompiledReplay, Replayer
from cdoc_cli._studies.montecarlo import draw_parameters, montecarlo
from cdoc_cli._studies.study import Study


class Offset(OpenLoop):
    """u = u_ref + c: the whole of a new law."""

    def __init__(self, signal, c):
        super().__init__(signal)
        self.c, self.key = c, ("offset", c)

    def apply(self, u_ref, x, t):
        return u_ref + self.c


class Feedback(OpenLoop):
    """u = u_ref - k x2: a law that reads the state."""

    def __init__(self, signal, k):
        super().__init__(signal)
        self.k, self.key = k, ("feedback on x2", k)

    def apply(self, u_ref, x, t):
        return u_ref - self.k * x[1]


@pytest.fixture(scope="module", params=["zermelo", "rocket_min_time"])
def solved(request):
    path = PROBLEMS / f"{request.param}.yaml"
    spec = resolve(load_spec(path), Overrides(alpha=[0.0], segments=10), str(path))
    study = Study(spec, str(path))
    return study, study.sweep([0.0])[0], draw_parameters(spec, 40, 5)


def test_an_offset_law_is_the_shifted_polynomial(solved):
    study, solution, draws = solved
    c = 0.05
    with_law = montecarlo(study, [solution], draws,
                          control_law=lambda s: Offset(s.control, c))
    shifted = montecarlo(study, [solution], draws, control_law=lambda s: OpenLoop(
        ControlSignal(s.control.pieces, s.U + c)))
    plain = montecarlo(study, [solution], draws)
    a = with_law.J[0.0]
    assert np.all(np.isfinite(a))
    assert np.allclose(a, shifted.J[0.0], rtol=1e-11, atol=1e-12)
    assert np.max(np.abs(a - plain.J[0.0])) > 1e-3  # the law did something
    # the CVODES check and the adaptive reference see the same law
    p0, x0 = study.problem.p0, solution.x0
    law, moved = Offset(solution.control, c), OpenLoop(ControlSignal(solution.control.pieces,
                                                                     solution.U + c))
    cvodes = CompiledReplay(study.problem)
    assert cvodes.cost(law, p0, x0) == pytest.approx(cvodes.cost(moved, p0, x0), rel=1e-9)
    adaptive = Replayer(study.problem).run(law, p0, x0).J[0]
    assert adaptive == pytest.approx(with_law.J_replay_nominal[0.0], rel=1e-9)


def test_a_state_feedback_law_is_the_closed_loop_integrated_by_hand():
    path = PROBLEMS / "zermelo.yaml"
    spec = resolve(load_spec(path), Overrides(alpha=[0.0], segments=10), str(path))
    study = Study(spec, str(path))
    solution = study.sweep([0.0])[0]
    draws = draw_parameters(spec, 6, 1)
    k = 2.0
    result = montecarlo(study, [solution], draws,
                        control_law=lambda s: Feedback(s.control, k))
    signal = solution.control
    for j, p in enumerate(draws[0]):
        def rhs(t, x, p=p):
            u = signal(np.array([t]))[0, 0] - k * x[1]
            return [np.cos(u) + p * x[1], np.sin(u)]

        # integrated piecewise, restarted at each breakpoint like every replay of cdoc
        x = np.zeros(2)
        for a, b in zip(signal.breakpoints[:-1], signal.breakpoints[1:]):
            x = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
        assert result.J[0.0][j] == pytest.approx(-x[0], rel=1e-9)


def test_a_law_travels_to_workers():
    path = PROBLEMS / "zermelo.yaml"
    spec = resolve(load_spec(path), Overrides(alpha=[0.0], segments=5), str(path))
    solution = Study(spec, str(path)).sweep([0.0])[0]
    law = pickle.loads(pickle.dumps(OpenLoop(solution.control)))
    assert law.pieces == solution.control.pieces and np.array_equal(law.values, solution.U)


def test_the_api_takes_a_law():
    import cdoc_cli as cdoc

    problem = cdoc.load(PROBLEMS / "zermelo.yaml", alpha=[0.0], segments=5)
    sweep = problem.sweep()
    plain = problem.montecarlo(sweep, samples=20, seed=3)
    same = problem.montecarlo(sweep, samples=20, seed=3, control_law=cdoc.OpenLoop)
    moved = problem.montecarlo(sweep, samples=20, seed=3,
                               control_law=lambda s: Offset(s.control, 0.05))
    assert plain.table["J"].equals(same.table["J"])
    assert not np.allclose(moved.table["J"], plain.table["J"])
    with pytest.raises(TypeError, match="control_law"):
        problem.montecarlo(sweep, samples=20, control_law="closed")


def test_the_nominal_check_replays_the_control_held_to_its_bounds():
    # bang_bang: x' = v, v' = b u, J = -x(2), |u| <= 1. A polynomial at u = 2 is applied as
    # u = 1: x(2) = 2 (J = -2), where the polynomial itself would give x(2) = 4.
    problem = study_of("bang_bang").problem
    signal = ControlSignal(Pieces([0.0, 2.0], [radau_points(2)]), np.array([[2.0, 2.0]]))
    replay = CompiledReplay(problem, rtol=1e-12)
    clipped = Clipped(signal, problem.control_lower, problem.control_upper)
    assert replay.cost(clipped, problem.p0, np.zeros(2)) == pytest.approx(-2.0, abs=1e-10)
    assert replay.cost(signal, problem.p0, np.zeros(2)) == pytest.approx(-4.0, abs=1e-10)
    assert clipped.apply(np.array([[2.0], [-3.0]])[:1], None, 0.0).tolist() == [[1.0]]
