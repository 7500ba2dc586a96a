"""The closed loop across phases (issue 35, docs/phases.md): a TV-LQR law per phase, the
Riccati solution carried back through each join as P- = G' P+ G, against references that
do not come from the phased design: the single phase's closed loop, a Riccati equation
integrated by hand, central differences of the closed-loop replays."""

import numpy as np
import pandas as pd
import pytest
from conftest import PROBLEMS, TEST_PROBLEMS
from scipy.integrate import solve_ivp

import cdoc_cli as cdoc
from cdoc_cli._model.yamlfile import read_yaml
from cdoc_cli._replay.phased_closedloop import PhasedTVLQR

ZERMELO_FEEDBACK = {"law": "tvlqr", "Q": {"x1": 1.0, "x2": 1.0}, "R": {"u": 1.0},
                    "Qf": {"x2": 1.0}}


def test_zermelo_split_in_two_is_the_single_phase_in_closed_loop():
    # the same problem on the same breakpoints, so the same reference, Riccati solution
    # (continuous through the identity join) and tracked draws
    data = read_yaml(TEST_PROBLEMS / "zermelo_two_phases.yaml")
    data["feedback"] = ZERMELO_FEEDBACK
    two = cdoc.load(data, alpha=[0.0, 1.0])
    table, summary, gains = two.closed_loop(samples=20, seed=0)
    single = read_yaml(PROBLEMS / "zermelo.yaml")
    single["transcription"] = {"segments": 10}
    single["feedback"] = ZERMELO_FEEDBACK
    one = cdoc.load(single, alpha=[0.0, 1.0]).closed_loop(samples=20, seed=0)
    for column in ("J", "x1_final", "x2_final", "effort", "track", "miss_x2"):
        assert table[column].to_numpy() == pytest.approx(one.table[column].to_numpy(),
                                                         abs=1e-10), column
    assert set(table["status"]) == {"ok"} and set(table["failed_phase"].fillna("")) == {""}
    for column in ("J_nominal", "J_std", "mu0_cl_p", "effort_mean"):
        assert summary[column].to_numpy() == pytest.approx(
            one.summary[column].to_numpy(), abs=1e-10), column
    assert gains["K_u_x1"].to_numpy() == pytest.approx(one.gains["K_u_x1"].to_numpy(),
                                                       abs=1e-10)
    assert list(gains["phase"].unique()) == ["out", "back"]


@pytest.fixture(scope="module")
def linear_jump():
    problem = cdoc.load(TEST_PROBLEMS / "linear_jump_two_phases.yaml")
    (solution,) = problem.sweep()
    assert solution.status == "solved", solution.message
    study = problem.study
    law = PhasedTVLQR([phase.control for phase in solution.phases], study.problems,
                      study.jumps, solution.phases[0].x0)
    return problem, law


def _riccati(a: float, P_end: float, t_end: float, t_start: float) -> float:
    """-P' = 2 a P - P^2 b^2 / R + Q with b = 1, R = 0.5, Q = 2, backwards."""
    result = solve_ivp(lambda t, P: -(2 * a * P - P**2 / 0.5 + 2.0), (t_end, t_start),
                       [P_end], method="DOP853", rtol=1e-12, atol=1e-14)
    return float(result.y[0, -1])


def test_the_riccati_solution_is_carried_back_through_the_jump(linear_jump):
    # x' = a x + k u (a = -0.5, then 0.3), x+ = d x at t = 1 (d = 0.5): P(2) = Qf = 3,
    # P(1-) = d^2 P(1+), both phases' Riccati equations by hand; K = B P / R each side
    _, law = linear_jump
    first, second = law.laws
    P_after = _riccati(0.3, 3.0, 2.0, 1.0)
    P_before = 0.25 * P_after
    P_start = _riccati(-0.5, P_before, 1.0, 0.0)
    assert second.P(0, np.array([1.0]))[0, 0, 0] == pytest.approx(P_after, rel=1e-10)
    last = first.pieces.segments - 1
    assert first.P(last, np.array([1.0]))[0, 0, 0] == pytest.approx(P_before, rel=1e-10)
    assert first.P(0, np.array([0.0]))[0, 0, 0] == pytest.approx(P_start, rel=1e-10)
    assert first.gain(last, 1.0)[0, 0] == pytest.approx(P_before / 0.5, rel=1e-9)
    assert second.gain(0, 1.0)[0, 0] == pytest.approx(P_after / 0.5, rel=1e-9)
    # without the jump's map the gain before the join would be 4x larger: far outside


def test_the_closed_loop_mu0_is_dj_dp_of_the_tracked_replays(linear_jump):
    # S+ = g_x S- + g_p at the join: d enters only the jump, k both phases
    problem, law = linear_jump
    mu0 = law.cost_gradient()
    p0, h = problem.study.p0, 1e-5
    for q in range(2):
        step = np.zeros((2, 1))
        step[q] = h
        up, down = law.replay(p0[:, None] + step)[0].J[0], law.replay(p0[:, None] - step)[0].J[0]
        assert mu0[q] == pytest.approx((up - down) / (2 * h), abs=1e-8)
    assert abs(mu0[1]) > 0.05  # the dropped fraction's effect is there to be checked


def test_montecarlo_closed_loop_of_a_phased_file_writes_its_tables(cli, tmp_path):
    code, out, err = cli("montecarlo", TEST_PROBLEMS / "linear_jump_two_phases.yaml",
                         "--closed-loop", "--out", tmp_path / "out")
    assert code == 0, err
    folder = tmp_path / "out"
    for name in ("closedloop.csv", "closedloop_summary.csv", "gains.csv", "gains.png",
                 "closedloop.png", "montecarlo.csv"):
        assert (folder / name).exists(), name
    summary = pd.read_csv(folder / "closedloop_summary.csv")
    opened = pd.read_csv(folder / "montecarlo_summary.csv")
    assert summary.loc[0, "draws_ok"] == 30
    assert summary.loc[0, "draws_failed_first"] == summary.loc[0, "draws_failed_second"] == 0
    # tracking pulls the flights onto the reference: a smaller final miss than the open
    # loop's spread about it (the cost's spread need not fall: tracking is not re-optimising)
    draws = pd.read_csv(folder / "closedloop.csv")
    open_draws = pd.read_csv(folder / "montecarlo.csv")
    x_ref = draws["x_final"] - draws["miss_x"]
    open_miss = np.sqrt(np.mean((open_draws["x_final"] - x_ref) ** 2))
    assert summary.loc[0, "miss_rms_x"] < open_miss / 2
    assert summary.loc[0, "J_std_linear"] == pytest.approx(summary.loc[0, "J_std"], rel=0.1)
    assert opened.loc[0, "J_std"] > 0
    assert len(draws) == 30 and "failed_phase" in draws.columns
    gains = pd.read_csv(folder / "gains.csv")
    assert list(gains.columns) == ["alpha", "phase", "t", "K_u_x"]
    assert "closed loop" in out.lower()


def test_a_closed_loop_without_a_feedback_block_is_refused(cli):
    code, _, err = cli("montecarlo", TEST_PROBLEMS / "zermelo_two_phases.yaml",
                       "--closed-loop")
    assert code == 2 and "feedback: required key is missing" in err
    assert "Traceback" not in err


def test_a_free_join_is_tracked_where_it_was_solved():
    # the two-stage ascent staging at a free time (t = 1.733 at alpha = 1): each phase's
    # law ends at the solved join, and the closed-loop mu0 is dJ/dp of the tracked replays
    data = read_yaml(PROBLEMS / "two_stage_ascent.yaml")
    data["phases"][0]["time"] = {"final": {"guess": 1.0, "lower": 0.2, "upper": 1.8}}
    problem = cdoc.load(data, alpha=[1.0])
    (solution,) = problem.sweep()
    assert solution.status == "solved", solution.message
    study = problem.study
    law = PhasedTVLQR([phase.control for phase in solution.phases], study.problems,
                      study.jumps, solution.phases[0].x0)
    assert law.laws[0].pieces.tf == law.laws[1].pieces.t0 == solution.joins[0]
    mu0, p0, h = law.cost_gradient(), study.p0, 1e-5
    for q in range(2):
        step = np.zeros((2, 1))
        step[q] = h
        up, down = law.replay(p0[:, None] + step)[0].J[0], law.replay(p0[:, None] - step)[0].J[0]
        assert mu0[q] == pytest.approx((up - down) / (2 * h), abs=1e-7)


def test_a_closed_loop_across_phases_needs_the_same_controls_in_each(cli, tmp_path):
    data = read_yaml(TEST_PROBLEMS / "zermelo_two_phases.yaml")
    data["feedback"] = ZERMELO_FEEDBACK
    data["phases"][0].update(controls={"w": {}}, dynamics={"x1": "cos(w) + p*x2",
                                                           "x2": "sin(w)"})
    with pytest.raises(cdoc.InputError) as raised:
        cdoc.load(data)
    assert raised.value.path == "feedback" and "phase out has w" in raised.value.message
