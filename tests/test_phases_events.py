"""Phases that end at an event (issue 35, docs/phases.md): a phase's `time.stop` ends it
where s(x, p, t) = 0, so a perturbed replay stages at its own event, and the co-states
carry the stopping-condition terms through the join. Checked against references that do
not come from the joined NLP: central differences of the replays (each draw staging at
its own burnout), the cost-to-go replayed from t on both sides of the join, a
hand-written scipy replay with an event, and the same problem with its join held fixed
(which must differ, so the terms are not negligible)."""

import numpy as np
import pandas as pd
import pytest
from conftest import TEST_PROBLEMS, costate_errors
from scipy.integrate import solve_ivp

import cdoc_cli as cdoc
from cdoc_cli._model.yamlfile import read_yaml
from cdoc_cli._studies.study import central_gradient

BURNOUT = TEST_PROBLEMS / "two_stage_burnout.yaml"


@pytest.fixture(scope="module")
def burnout():
    problem = cdoc.load(BURNOUT)
    (solution,) = problem.sweep()
    return problem, solution


def test_mu0_through_an_event_join_is_dj_dp_of_replays_staging_at_their_own_event(burnout):
    # the boost ends where m = 0.95: k (the boost's mass flow) moves every draw's staging
    # time. Central differences extrapolated in the step (the replayed J's second
    # derivative jumps where staging changes sides of the solved join) agree to 1e-9.
    # The stop's term is no rounding: lambda_m jumps by -c = 9.3 at the join (m+ = m - d
    # alone would keep it continuous), and mu_k(t0) owes -c times the boost's fuel
    # (integral of u dt = 0.05 / k = 1) to it, half of its 18.8
    problem, solution = burnout
    study = problem.study
    assert solution.status == "solved", solution.message
    assert 0.25 < solution.joins[0] < 0.4  # interior: the NLP places the burnout
    gradient = central_gradient(study.p0, lambda P: study.replay(solution, P)[0],
                                extrapolated=True)
    assert solution.mu0 == pytest.approx(gradient, rel=1e-9)
    rows = study.studies[0].augmented.lambda_rows
    boost, sustain = solution.phases
    jump = boost.Z[rows[2], -1] - sustain.Z[rows[2], 0]
    assert jump > 5.0


def test_the_costates_are_the_cost_to_go_gradients_on_both_sides_of_the_event(burnout):
    # lambda(t) and mu(t) against central differences of the cost-to-go replayed from t,
    # just before the burnout (where the c s_x terms enter) and just after it
    problem, solution = burnout
    t_join = solution.joins[0]
    for t in (t_join - 0.05, t_join - 1e-3, t_join + 1e-3):
        for solved, replayed in costate_errors(problem.study, solution, t,
                                               0 if t < t_join else 1):
            assert solved == pytest.approx(replayed, rel=1e-6, abs=1e-8)


def test_a_draw_stages_at_its_own_burnout_as_a_hand_written_replay_does(burnout):
    # scipy's event location on the boost (m = 0.95), the drop, then the sustain stage;
    # the controls past or before the solved join held at its ends
    problem, solution = burnout
    study = problem.study
    boost, sustain = solution.phases
    t_join = solution.joins[0]
    draws = np.array([[1.05, 0.28, 0.047], [0.93, 0.33, 0.054]]).T
    flights = study.replay_draws(solution, draws)
    for j, (c2, d, k) in enumerate(draws.T):
        def u_boost(t):
            return float(boost.control(np.array([min(t, t_join)]))[0, 0])

        def u_sustain(t):
            return float(sustain.control(np.array([max(t, t_join)]))[0, 0])

        def rhs(t, y, u, c, flow):
            h, v, m, _ = y
            return [v, c * u(t) / m - 0.5, -flow * u(t), 0.5 * u(t) ** 2]

        def burnout_event(t, y, *args):
            return y[2] - 0.95
        burnout_event.terminal = True

        first = solve_ivp(rhs, (0.0, 1.5), [0.0, 0.0, 1.0, 0.0], args=(u_boost, 1.2, k),
                          events=burnout_event, method="DOP853", rtol=1e-12, atol=1e-13)
        staged = float(first.t_events[0][0])
        y = first.y_events[0][0].copy()
        y[2] -= d
        # the sustain stage piece by piece on its mesh (its control has breakpoints)
        edges = [staged] + [b for b in sustain.mesh.boundaries if b > staged]
        for a, b in zip(edges[:-1], edges[1:]):
            y = solve_ivp(rhs, (a, b), y, args=(u_sustain, c2, 0.05), method="DOP853",
                          rtol=1e-12, atol=1e-13).y[:, -1]
        assert flights.joins[0][j] == pytest.approx(staged, abs=1e-9)
        assert flights.J[j] == pytest.approx(-y[0] + y[3], abs=1e-8)
        assert flights.x_final[:, j] == pytest.approx(y[:3], abs=1e-8)
    assert flights.joins[0][0] != pytest.approx(flights.joins[0][1], abs=1e-3)


def test_montecarlo_records_each_draws_staging_time(cli, tmp_path):
    code, out, err = cli("montecarlo", BURNOUT, "--out", tmp_path / "out", "--no-plots")
    assert code == 0, err
    draws = pd.read_csv(tmp_path / "out" / "montecarlo.csv")
    assert set(draws["status"]) == {"ok"}
    staged = draws["t_boost_sustain"]
    sweep = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert staged.std() > 0.005  # each draw at its own burnout
    assert staged.mean() == pytest.approx(sweep.loc[0, "t_boost_sustain"], abs=0.01)
    summary = pd.read_csv(tmp_path / "out" / "montecarlo_summary.csv")
    assert summary.loc[0, "J_std_linear"] == pytest.approx(summary.loc[0, "J_std"], rel=0.15)


def test_a_desensitized_event_join_whose_terms_read_the_controls_is_refused(cli):
    code, _, err = cli("solve", BURNOUT, "--alpha", "1")
    assert code == 2 and "phases[0].time.stop" in err and "alpha = 0 solves" in err
    assert "Traceback" not in err
    code, out, _ = cli("show", BURNOUT)
    assert code == 0 and "join 1 at the event m - 0.95 = 0" in out
    assert "lambda_m- = lambda_m+ - c" in out and "alpha > 0 is refused" in out
    # the boost's own free-tf stop terms are the join's, not printed as its own
    assert "terminal co-states with the stop" not in out


def test_the_last_phase_may_end_at_its_own_stop():
    # the sustain stage ends where h reaches 2 at a free final time, J = tf + integral of
    # 0.5 u^2: after the event join, the single phase's stopping-condition terms at tf;
    # each draw stages at its own burnout and ends at its own arrival
    data = read_yaml(BURNOUT)
    data["phases"][1]["time"] = {"final": {"guess": 2.0, "lower": 1.2, "upper": 6.0},
                                 "stop": "h - 2"}
    data["cost"] = {"terminal": "t", "running": "0.5*u^2"}
    problem = cdoc.load(data)
    (solution,) = problem.sweep()
    assert solution.status == "solved", solution.message
    assert 1.2 < solution.tf < 6.0
    study = problem.study
    gradient = central_gradient(study.p0, lambda P: study.replay(solution, P)[0],
                                extrapolated=True)
    assert solution.mu0 == pytest.approx(gradient, rel=1e-8)
    flights = study.replay_draws(solution, np.array([[1.05, 0.28, 0.047]]).T)
    assert flights.t_final[0] != pytest.approx(solution.tf, abs=1e-3)  # its own arrival
    assert flights.joins[0][0] != pytest.approx(solution.joins[0], abs=1e-3)


def test_a_closed_loop_across_an_event_join_is_refused_in_one_line():
    data = read_yaml(BURNOUT)
    data["feedback"] = {"law": "tvlqr", "Q": {"h": 1.0, "v": 1.0}, "R": {"u": 1.0}}
    with pytest.raises(cdoc.InputError) as raised:
        cdoc.load(data)
    assert raised.value.path == "feedback" and "phases[0].time.stop" in raised.value.message
