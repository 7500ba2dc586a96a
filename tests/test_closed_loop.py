"""Closed loop (issue 24): each solved control tracked by a TV-LQR law on perturbed models.

Checked against numbers made here without cdoc's law: the scalar Riccati equation's closed
form, the closed loop of x' = a x + b u written out by hand and integrated with scipy,
its adjoint, finite differences of the replayed cost, and first-order (Lyapunov)
predictions of the spread, effort and tracking cost at a small parameter spread."""

import math

import numpy as np
import pytest
import yaml
from conftest import PROBLEMS
from scipy.integrate import solve_ivp

from cdoc_cli._model.problem import FeedbackWeights
from cdoc_cli._model.spec import Overrides, load_spec, parse_spec, resolve
from cdoc_cli._replay.closedloop import TVLQR
from cdoc_cli._studies.study import Study

A0, B, R1, R2, TF = -1.0, 1.0, 2.0, 2.0, 20.0  # problems/lqr_a_stable.yaml
Q, R, QF = 10.0, 0.1, 2.0  # the tracking weights of these tests
TIGHT = dict(method="DOP853", rtol=1e-12, atol=1e-14)


@pytest.fixture(scope="module")
def lqr():
    """lqr_a_stable at alpha 0 and 1000, each with its TV-LQR law."""
    path = PROBLEMS / "lqr_a_stable.yaml"
    study = Study(resolve(load_spec(path), Overrides(alpha=[0.0, 1000.0]), str(path)))
    weights = FeedbackWeights(np.array([[Q]]), np.array([[R]]), np.array([[QF]]))
    solutions = study.sweep([0.0, 1000.0])
    laws = [TVLQR(s.control, study.problem, weights, s.x0) for s in solutions]
    return study, solutions, laws


def riccati_closed_form(t):
    """P(t) of -P' = 2 a P - P^2 b^2 / R + Q, P(tf) = Qf: with beta = b^2 / R and the roots
    P1 > 0 > P2 of beta P^2 - 2 a P - Q, (P - P1) / (P - P2) decays as exp(beta (P1 - P2)
    (t - tf)) from its value at tf."""
    beta = B * B / R
    root = math.sqrt(A0 * A0 + B * B * Q / R)
    P1, P2 = (A0 + root) / beta, (A0 - root) / beta
    ratio = (QF - P1) / (QF - P2) * np.exp(beta * (P1 - P2) * (np.asarray(t) - TF))
    return (P1 - ratio * P2) / (1 - ratio)


def by_hand(solution):
    """x_ref and K made here: the nominal replay of u* (scipy) and the closed-form gain."""
    control = solution.control

    def u_star(t):
        return float(control(np.array([t]))[0, 0])

    reference = solve_ivp(lambda t, x: [A0 * x[0] + B * u_star(t)], (0, TF), [1.0],
                          dense_output=True, **TIGHT)
    return u_star, (lambda t: float(reference.sol(t)[0])), \
        (lambda t: B * float(riccati_closed_form(t)) / R)


def test_the_riccati_gain_is_the_scalar_closed_form(lqr):
    study, solutions, laws = lqr
    law = laws[0]
    mesh = solutions[0].mesh
    worst = 0.0
    for k in range(mesh.segments):
        for t in np.linspace(mesh.boundaries[k], mesh.boundaries[k + 1], 7):
            exact = B * riccati_closed_form(t) / R
            worst = max(worst, abs(law.gain(k, t)[0, 0] - exact) / abs(exact))
    assert worst < 1e-9


@pytest.mark.parametrize("which", [0, 1])
def test_closed_loop_costs_are_the_closed_loop_written_out_by_hand(lqr, which):
    # For a perturbed pole a the closed loop x' = a x + b (u* - K (x - x_ref)) is linear;
    # its cost, effort and tracking integrals, integrated here with scipy, are what the
    # replay must give draw by draw.
    study, solutions, laws = lqr
    u_star, x_ref, gain = by_hand(solutions[which])
    draws = np.array([[-1.2, -0.93, -0.8]])
    replayed = laws[which].replay(draws)
    for j, a in enumerate(draws[0]):
        def rhs(t, y, a=a):
            e = y[0] - x_ref(t)
            du = -gain(t) * e
            u = u_star(t) + du
            return [a * y[0] + B * u, 0.5 * (R1 * y[0] ** 2 + R2 * u**2), du**2,
                    Q * e**2 + R * du**2]

        # restarted at the breakpoints, where u* may jump
        y = np.array([1.0, 0.0, 0.0, 0.0])
        edges = solutions[which].mesh.boundaries
        for a_k, b_k in zip(edges[:-1], edges[1:]):
            y = solve_ivp(rhs, (a_k, b_k), y, **TIGHT).y[:, -1]
        miss = y[0] - x_ref(TF)
        assert replayed.J[j] == pytest.approx(y[1], rel=1e-9)
        assert replayed.effort[j] == pytest.approx(y[2], rel=1e-7, abs=1e-14)
        assert replayed.track[j] == pytest.approx(y[3] + QF * miss**2, rel=1e-7, abs=1e-14)
        assert replayed.miss[0, j] == pytest.approx(miss, abs=1e-10)
        assert replayed.sat_time[j] == 0.0
    nominal = laws[which].replay(np.array([[A0]]))
    # at p0 the draw is the reference: no effort (to the integration's 1e-9 in x)
    assert nominal.effort[0] < 1e-12 and abs(nominal.J[0] - solutions[which].J) < 1e-8


def test_closed_loop_dJ_dp_three_ways(lqr):
    # forward sensitivity (cdoc), the closed-loop adjoint (here), central differences of
    # cdoc's closed-loop replays
    study, solutions, laws = lqr
    u_star, x_ref, gain = by_hand(solutions[1])
    edges = solutions[1].mesh.boundaries

    def adjoint(t, y):
        x, lam = x_ref(t), y[0]
        K = gain(t)
        u = u_star(t)
        # lambda' = -(dL/dx + lambda dF/dx) along the nominal path, the law's du/dx = -K
        return [-(R1 * x + R2 * u * (-K) + lam * (A0 - B * K)), -lam * x]

    y = np.array([0.0, 0.0])  # lambda(tf) = 0, then the integral of lambda dF/da = lambda x
    for a_k, b_k in zip(edges[:0:-1], edges[-2::-1]):
        y = solve_ivp(adjoint, (a_k, b_k), y, **TIGHT).y[:, -1]
    by_adjoint = y[1]  # the integral of -lambda x from tf down to 0
    forward = laws[1].cost_gradient()[0]
    h = 1e-4
    J = laws[1].replay(np.array([[A0 + h, A0 - h]])).J
    differences = (J[0] - J[1]) / (2 * h)
    assert forward == pytest.approx(by_adjoint, rel=1e-7)
    assert forward == pytest.approx(differences, rel=1e-7)


def test_monte_carlo_agrees_with_first_order_at_a_small_spread(lqr):
    # A spread 100 times smaller than the paper's (a in [-1.002, -0.998]): the draws'
    # J_std, mean effort and mean tracking cost against their first-order values from the
    # sensitivity S = dx/da, S' = (a - b K) S + x_ref, S(0) = 0, integrated here.
    study, solutions, laws = lqr
    rng = np.random.default_rng(3)
    draws = rng.uniform(-1.002, -0.998, (1, 200))
    for solution, law in zip(solutions, laws):
        u_star, x_ref, gain = by_hand(solution)
        edges = solution.mesh.boundaries

        def sensitivity(t, y, gain=gain, x_ref=x_ref):
            S, K = y[0], gain(t)
            return [(A0 - B * K) * S + x_ref(t), (K * S) ** 2, Q * S**2 + R * (K * S) ** 2]

        y = np.zeros(3)
        for a_k, b_k in zip(edges[:-1], edges[1:]):
            y = solve_ivp(sensitivity, (a_k, b_k), y, **TIGHT).y[:, -1]
        second = np.mean((draws[0] - A0) ** 2)
        replayed = law.replay(draws)
        mu = law.cost_gradient()[0]
        assert np.std(replayed.J, ddof=1) == pytest.approx(
            abs(mu) * np.std(draws[0], ddof=1), rel=1e-3)
        assert np.mean(replayed.effort) == pytest.approx(second * y[1], rel=1e-3)
        assert np.mean(replayed.track) == pytest.approx(second * (y[2] + QF * y[0] ** 2),
                                                        rel=1e-3)


def zermelo_closed(tmp_path, **changes):
    data = yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text())
    data["desensitize"]["alpha"] = [0, 100]
    data["montecarlo"]["samples"] = 20
    for key, value in changes.items():
        section, name = key.split(".")
        data[section][name] = value
    path = tmp_path / "zermelo.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_closed_loop_command_writes_its_tables_beside_the_open_loop(cli, tmp_path):
    import pandas as pd

    path = zermelo_closed(tmp_path)
    code, _, err = cli("montecarlo", path, "--out", tmp_path / "open")
    assert code == 0, err
    code, out, err = cli("montecarlo", path, "--closed-loop", "--out", tmp_path / "closed",
                         "--jobs", "2")
    assert code == 0, err
    assert "Closed loop" in out
    opened = (tmp_path / "open" / "montecarlo.csv").read_text()
    assert (tmp_path / "closed" / "montecarlo.csv").read_text() == opened  # unchanged
    code, _, err = cli("montecarlo", path, "--closed-loop", "--out", tmp_path / "one",
                       "--jobs", "1", "--no-plots")
    assert code == 0, err
    for name in ("closedloop.csv", "closedloop_summary.csv", "gains.csv"):  # any --jobs
        assert (tmp_path / "one" / name).read_bytes() == \
            (tmp_path / "closed" / name).read_bytes()
    closed = pd.read_csv(tmp_path / "closed" / "closedloop.csv")
    assert list(closed.columns) == ["alpha", "sample", "p", "J", "x1_final", "x2_final",
                                    "effort", "track", "miss_x1", "miss_x2", "sat_time",
                                    "status"]
    draws = pd.read_csv(tmp_path / "open" / "montecarlo.csv")
    assert np.array_equal(closed["p"].to_numpy(), draws["p"].to_numpy())  # the same draws
    summary = pd.read_csv(tmp_path / "closed" / "closedloop_summary.csv")
    # x2' = sin(u) does not read p, so the open loop reaches the shore on every draw; the
    # feedback, correcting x1 through the heading, misses it (docs/closed-loop.md)
    assert draws["x2_final"].abs().max() < 1e-8
    assert (summary["miss_rms_x2"] > 1e-6).all()
    assert summary["effort_mean"].iloc[1] < summary["effort_mean"].iloc[0]  # alpha lowers it
    gains = pd.read_csv(tmp_path / "closed" / "gains.csv")
    assert list(gains.columns) == ["alpha", "t", "K_u_x1", "K_u_x2"]
    for name in ("closedloop.png", "effort.png", "gains.png"):
        assert (tmp_path / "closed" / name).stat().st_size > 10_000


@pytest.mark.parametrize("feedback, path, message", [
    (None, "feedback", "required key is missing"),
    ({"Q": {"x1": 1}, "R": {"u": 0}}, "feedback.R.u", "must be > 0"),
    ({"Q": {"x1": 1}, "R": {"v": 1}}, "feedback.R.v", "not a declared control"),
    ({"Q": {"x3": 1}, "R": {"u": 1}}, "feedback.Q.x3", "not a declared state"),
    ({"Q": [[1, 2], [0, 1]], "R": {"u": 1}}, "feedback.Q", "must be symmetric"),
    ({"Q": [[1, 2], [2, 1]], "R": {"u": 1}}, "feedback.Q", "positive semidefinite"),
    ({"Q": [[1]], "R": {"u": 1}}, "feedback.Q", "2 x 2"),
    ({"Q": {"x1": 1}}, "feedback.R", "required key is missing"),
])
def test_bad_feedback_blocks_are_refused_in_one_line(cli, tmp_path, feedback, path, message):
    data = yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text())
    if feedback is None:
        del data["feedback"]
    else:
        data["feedback"] = feedback
    file = tmp_path / "bad.yaml"
    file.write_text(yaml.safe_dump(data))
    code, out, err = cli("montecarlo", file, "--closed-loop", "--out", tmp_path / "out")
    assert code == 2
    line = err.strip()
    assert "\n" not in line and f"{path}:" in line and message in line, line
    assert not (tmp_path / "out").exists()


def test_a_free_final_time_with_feedback_is_refused():
    from cdoc_cli.errors import InputError

    data = yaml.safe_load((PROBLEMS / "published" / "brachistochrone.yaml").read_text())
    data["feedback"] = {"Q": {}, "R": {c: 1.0 for c in data["controls"]}}
    with pytest.raises(InputError, match="fixed final time"):
        parse_spec(data, "free.yaml")


def test_the_python_api_gives_the_closed_loop_tables(tmp_path):
    import cdoc_cli as cdoc

    problem = cdoc.load(PROBLEMS / "lqr_a_stable.yaml", alpha=[0.0], samples=5)
    with pytest.raises(cdoc.InputError, match="feedback"):
        problem.closed_loop()
    data = yaml.safe_load((PROBLEMS / "lqr_a_stable.yaml").read_text())
    data["feedback"] = {"Q": {"x": Q}, "R": {"u": R}, "Qf": {"x": QF}}
    result = cdoc.load(data, alpha=[0.0], samples=5).closed_loop()
    assert isinstance(result, cdoc.ClosedLoopResult)
    assert list(result.table["status"]) == ["ok"] * 5
    # alpha 0 of the LQR problem is an unconstrained optimum: feedback leaves dJ/da as the
    # open loop's mu(t0) (docs/closed-loop.md, pitfalls)
    assert result.summary["mu0_cl_a"].iloc[0] == pytest.approx(
        result.sweep.table["mu0_a"].iloc[0], rel=1e-7)
    assert result.gains["K_u_x"].iloc[-1] == pytest.approx(B * QF / R, rel=1e-9)  # K(tf)


def feedback_method(name, alphas, feedback, spread=None, weights=None):
    """`name` desensitized by the feedback method with the tracking weights `feedback`."""
    import cdoc_cli as cdoc

    data = yaml.safe_load((PROBLEMS / f"{name}.yaml").read_text())
    data["desensitize"].update(method="feedback", alpha=alphas)
    if weights is not None:
        data["desensitize"]["weights"] = weights
    data["feedback"] = feedback
    if spread is not None:
        for parameter in data["parameters"].values():
            nominal = parameter["nominal"]
            parameter["range"] = [nominal - spread, nominal + spread]
    return cdoc.load(data, samples=100)


def test_the_feedback_penalty_is_the_expected_tracking_cost():
    # Sigma = w Var(a) with w = 1: the penalty J_c of the solution is the closed loop's
    # mean tracking cost to first order; at a spread of +-0.002 the draws' mean (rescaled
    # from the distribution's variance to the draws' second moment) agrees to 1e-3.
    problem = feedback_method("lqr_a_stable", [0.0, 100.0],
                              {"Q": {"x": Q}, "R": {"u": R}, "Qf": {"x": QF}}, spread=0.002,
                              weights={"a": 1.0})
    sweep = problem.sweep()
    assert list(sweep.table["status"]) == ["solved", "solved"]
    result = problem.closed_loop(sweep)
    second = np.mean((result.draws[0] - A0) ** 2)
    variance = 0.004**2 / 12
    for i in range(2):
        expected = sweep.table["sensitivity"].iloc[i] * second / variance
        assert result.summary["track_mean"].iloc[i] == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("name, weights", [
    pytest.param("lqr_a_stable", {"Q": {"x": Q}, "R": {"u": R}, "Qf": {"x": QF}},
                 marks=pytest.mark.slow),
    pytest.param("lqr_b", {"Q": {"x": Q}, "R": {"u": R}, "Qf": {"x": QF}},
                 marks=pytest.mark.slow),
    ("zermelo", {"Q": {"x1": 1.0, "x2": 1.0}, "R": {"u": 1.0}, "Qf": {"x2": 1.0}}),
])
def test_the_feedback_method_lowers_the_feedback_effort(name, weights):
    problem = feedback_method(name, [0.0, 100.0, 1000.0], weights)
    sweep = problem.sweep()
    assert set(sweep.table["status"]) == {"solved"}
    effort = problem.closed_loop(sweep).summary["effort_mean"].to_numpy()
    assert effort[1] < effort[0] and effort[2] < effort[1], effort


def test_a_saturating_law_leaves_its_first_order_spread_empty_and_says_why(tmp_path):
    # minimum fuel: the thrusts ride their bounds most of the horizon, so the tracking
    # law is clipped on the draws; its unsaturated first order is no prediction there
    from cdoc_cli import load

    data = yaml.safe_load((PROBLEMS / "published" / "min_fuel.yaml").read_text())
    data["desensitize"]["alpha"] = [0]
    data["transcription"] = {"segments": 10, "degree": 4, "refine": False}
    data["feedback"] = {"law": "tvlqr", "Q": {"x": 1.0, "v": 1.0}, "R": {"up": 1.0, "un": 1.0}}
    data["montecarlo"] = {"samples": 20, "distribution": "uniform", "seed": 0}
    problem = load(data)
    closed = problem.closed_loop(problem.sweep())
    row = closed.summary.iloc[0]
    assert row.draws_saturated > 0 and row.sat_time_mean > 0
    assert math.isnan(row.J_std_linear) and "J_std_linear left empty" in row.message
    assert np.isfinite(row.J_std) and np.isfinite(row.mu0_cl_k)
    data["feedback"]["saturate"] = False  # the unclipped law: its first order stands
    unclipped = load(data)
    row = unclipped.closed_loop(unclipped.sweep()).summary.iloc[0]
    assert np.isfinite(row.J_std_linear)
