"""Limits with a margin (issue 36, items 2 and 3; docs/robust-constraints.md): g + k
sigma_g within the limit, sigma_g the first-order spread of g along the path from S =
dx/dp, and 3 sigma of a final state bounded by `constraints.dispersion`. Checked on an
integrator x' = b u whose state is linear in b for a fixed control, so that the
first-order spread is exact and every optimum is in closed form:

    J = integral of u^2 / 2 -/+ x(1),  x(t) = b X(t),  X = integral of u,

with b ~ N(1, 0.05^2): sigma_x(t) = 0.05 X(t), and a flight breaks x <= 0.3 exactly when
b X(1) > 0.3."""

import math

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import ROOT

import cdoc_cli as cdoc

SIGMA = 0.05
BASE = yaml.safe_load((ROOT / "tests" / "problems" / "path_limit.yaml").read_text())


def problem(path=(), terminal=(), dispersion=None, cost="-x", samples=400, tolerance=1e-9,
            alpha=0.0):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["cost"]["terminal"] = cost
    data["constraints"] = {"path": list(path), "terminal": list(terminal)}
    if dispersion:
        data["constraints"]["dispersion"] = dispersion
    data["montecarlo"]["samples"] = samples
    data["desensitize"]["alpha"] = [alpha]
    data["transcription"] = {"tolerance": tolerance}
    return cdoc.load(data)


def shown(cli, tmp_path, data):
    """`cdoc show` of the problem `data`, written to a file: (exit code, stderr)."""
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(data))
    code, _, err = cli("show", path)
    return code, err


@pytest.mark.parametrize("k", [1.0, 2.0, 3.0])
def test_a_path_margin_tightens_the_limit_by_k_sigma(k):
    # x + k sigma_x = (1 + k sigma) X(t) <= 0.3: the optimum rides X(1) = 0.3 / (1 + k sigma)
    solved = problem(path=[{"constraint": "x <= 0.3", "margin": k}]).solve()
    reach = 0.3 / (1 + k * SIGMA)
    assert solved.status == "solved"
    assert solved.J == pytest.approx(reach**2 / 2 - reach, abs=1e-9)
    # mu(t0) = dJ/db for the control held fixed = -X(1): the co-states keep their meaning
    assert solved.mu0["b"] == pytest.approx(-reach, abs=1e-8)


def test_without_a_margin_the_problem_is_as_before():
    plain = problem(path=["x <= 0.3"]).solve()
    named = problem(path=[{"constraint": "x <= 0.3", "name": "wall"}]).solve()
    assert plain.J == named.J == pytest.approx(0.045 - 0.3, abs=1e-9)


@pytest.mark.parametrize("k", [1.0, 2.0, 3.0])
def test_the_draws_break_a_margin_k_limit_as_often_as_normal_theory_says(k):
    samples = 6000
    result = problem(path=[{"constraint": "x <= 0.3", "margin": k, "name": "wall"}],
                     samples=samples).montecarlo()
    row = result.summary.iloc[0]
    predicted = 0.5 * math.erfc(k / math.sqrt(2))  # 1 - Phi(k)
    assert row["violated_predicted_wall"] == pytest.approx(predicted, rel=1e-12)
    # exactly the draws with b > 1 + k sigma (b X(1) > 0.3), and within three standard
    # errors of 1 - Phi(k)
    b = result.table["b"].to_numpy()
    assert row["violated_wall"] == pytest.approx(np.mean(b > 1 + k * SIGMA + 1e-5), abs=2e-4)
    assert abs(row["violated_wall"] - predicted) < 3 * math.sqrt(predicted * (1 - predicted)
                                                                / samples)


def test_a_margin_on_a_terminal_inequality():
    # minimise integral u^2/2 + x(1) with x(1) - k sigma_x(1) >= 0.1: X(1) = 0.1 / (1 - k sigma)
    solved = problem(terminal=[{"constraint": "x >= 0.1", "margin": 2.0}], cost="x").solve()
    reach = 0.1 / (1 - 2.0 * SIGMA)
    assert solved.J == pytest.approx(reach**2 / 2 + reach, abs=1e-9)


def test_a_dispersion_bound_on_the_final_state():
    # 3 sigma of x(1) = 3 * 0.05 X(1) <= 0.03: X(1) <= 0.2, J = 0.02 - 0.2
    solved = problem(dispersion={"x": 0.03}).solve()
    assert solved.J == pytest.approx(0.02 - 0.2, abs=1e-9)


def test_margins_work_with_alpha():
    # alpha mu^2 with mu(t) = -(X(1) - X(t)) b-free: the sweep solves, and the margin holds
    solved = problem(path=[{"constraint": "x <= 0.3", "margin": 2.0}], alpha=1.0).solve()
    assert solved.status == "solved"
    path = solved.trajectory
    reach = 0.3 / (1 + 2.0 * SIGMA)
    assert path["x"].max() <= reach + 1e-8


def test_the_costates_with_a_margin_match_finite_differences_of_the_replay():
    checked = problem(path=[{"constraint": "x <= 0.3", "margin": 2.0}],
                      tolerance=1e-8).check(tolerance=1e-5)
    assert checked.passed, checked.table


@pytest.mark.parametrize("entry, where, words", [
    ({"terminal": [{"constraint": "x == 0.2", "margin": 1.0}]}, "constraints.terminal[0].margin",
     "needs an inequality"),
    ({"path": [{"constraint": "x <= 0.3", "name": "a"}, {"constraint": "x >= -1", "name": "a"}]},
     "constraints.path[1].name", "already names"),
    ({"dispersion": {"y": 0.1}}, "constraints.dispersion.y", "not a state"),
    ({"path": [{"constraint": "x <= 0.3", "margin": -1.0}]}, "constraints.path", "margin"),
])
def test_bad_margins_are_refused_in_one_line(cli, tmp_path, entry, where, words):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["constraints"] = entry
    code, err = shown(cli, tmp_path, data)
    assert code == 2
    assert where in err and words in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_a_run_draws_the_limits_with_their_margin_band(tmp_path):
    run = problem(path=[{"constraint": "x <= 0.3", "margin": 2.0, "name": "wall"}],
                  samples=50).run(tmp_path / "out", montecarlo=True)
    out = tmp_path / "out"
    assert (out / "limits.png").stat().st_size > 10_000
    summary = pd.read_csv(out / "montecarlo_summary.csv")
    assert {"violated_wall", "violation_max_wall", "violated_predicted_wall"} <= \
        set(summary.columns)
    assert run.summary is not None


def tracked(loop: str, samples: int = 2000):
    """x <= 0.3 with margin 2 under TV-LQR tracking (Q = 10, R = 1), the margin's spread
    the open loop's or the closed loop's."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["constraints"] = {"path": [{"constraint": "x <= 0.3", "margin": 2.0, "name": "wall"}],
                           "margin_loop": loop}
    data["feedback"] = {"law": "tvlqr", "Q": {"x": 10.0}, "R": {"u": 1.0}}
    data["montecarlo"]["samples"] = samples
    data["transcription"] = {"tolerance": 1e-9}
    return cdoc.load(data)


@pytest.fixture(scope="module")
def closed_margin():
    problem = tracked("closed")
    return problem, problem.solve()


def test_a_closed_loop_margin_uses_the_tracked_sensitivity(closed_margin):
    """S' = (A - B K) S + f_p with K from the Riccati states in the NLP: S(tf) against
    central differences of cdoc's closed-loop replay of the solved control in b."""
    from cdoc_cli._replay.closedloop import TVLQR

    problem, solved = closed_margin
    study, solution = problem.study, solved.solution
    law = TVLQR(solution.control, study.problem, study.problem.feedback, solution.x0)
    h = 1e-4
    up, down = (law.replay(np.array([[1.0 + s * h]])).x_final[0, 0] for s in (1, -1))
    assert solved.trajectory["margin_dx_db"].iloc[-1] == pytest.approx((up - down) / (2 * h),
                                                                       abs=1e-8)


def test_closed_and_open_loop_margins_compared(closed_margin):
    problem, closed = closed_margin
    open_loop = tracked("open").solve()
    reach = 0.3 / (1 + 2.0 * SIGMA)
    assert open_loop.J == pytest.approx(reach**2 / 2 - reach, abs=1e-9)
    # the tracked flights spread less, so the closed-loop margin gives up less cost ...
    assert closed.J < open_loop.J - 5e-3
    assert closed.trajectory["x"].max() > reach + 0.01
    # ... and its tracked flights break the limit about as often as 1 - Phi(2) says
    row = problem.closed_loop().summary.iloc[0]
    predicted = 0.5 * math.erfc(2.0 / math.sqrt(2))
    assert row["violated_predicted_wall"] == pytest.approx(predicted)
    assert abs(row["violated_wall"] - predicted) < 3 * math.sqrt(predicted * (1 - predicted)
                                                                / 2000)
    # while the same control flown open loop breaks it on about a fifth of the draws
    assert problem.montecarlo().summary.iloc[0]["violated_wall"] > 0.1


def test_a_closed_loop_margin_needs_the_feedback_block(cli, tmp_path):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["constraints"] = {"path": [{"constraint": "x <= 0.3", "margin": 2.0}],
                           "margin_loop": "closed"}
    code, err = shown(cli, tmp_path, data)
    assert code == 2 and "constraints.margin_loop" in err and "feedback" in err


@pytest.mark.parametrize("k", [1.0, 3.0])
def test_sigma_points_fly_the_limit_at_p0_plus_and_minus_k_sigma(k):
    """margin_method: sigma-points asks the limit on the flights at b = 1 +- k sigma: for
    x = b X the one at 1 + k sigma binds, the same optimum as the first order's."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["constraints"] = {"path": [{"constraint": "x <= 0.3", "margin": k}],
                           "margin_method": "sigma-points"}
    data["transcription"] = {"tolerance": 1e-9}
    solved = cdoc.load(data).solve()
    reach = 0.3 / (1 + k * SIGMA)
    assert solved.J == pytest.approx(reach**2 / 2 - reach, abs=1e-9)
    assert solved.mu0["b"] == pytest.approx(-reach, abs=1e-8)
    flight = solved.trajectory[f"margin_x_at_b+{k:g}sigma"]
    assert flight.iloc[-1] == pytest.approx(0.3, abs=1e-8)  # the flight that rides it


def test_sigma_points_need_every_initial_state(cli, tmp_path):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["states"]["x"] = {"lower": -1.0}
    data["constraints"] = {"path": [{"constraint": "x <= 0.3", "margin": 1.0}],
                           "margin_method": "sigma-points"}
    code, err = shown(cli, tmp_path, data)
    assert code == 2 and "constraints.margin_method" in err and "x has no initial" in err


ROCKET = ROOT / "problems" / "rocket_climb_limit.yaml"


def rocket(margin: float, method: str = "linear"):
    data = yaml.safe_load(ROCKET.read_text())
    data["constraints"]["path"][0]["margin"] = margin
    data["constraints"]["margin_method"] = method
    return cdoc.load(data)


@pytest.fixture(scope="module")
def rocket_runs():
    return {key: rocket(*key).montecarlo() for key in
            [(0.0, "linear"), (3.0, "linear"), (3.0, "sigma-points")]}


def test_on_a_nonlinear_problem_a_3_sigma_margin_keeps_the_draws_inside(rocket_runs):
    """The rocket rides vy <= 0.4 (free tf, a stop, nonlinear in the thrust angle): about
    half of the draws break it without a margin, a few per thousand with margin 3."""
    rows = {key: result.summary.iloc[0] for key, result in rocket_runs.items()}
    assert 0.4 < rows[0.0, "linear"]["violated_climb"] < 0.6
    for key in [(3.0, "linear"), (3.0, "sigma-points")]:
        assert rows[key]["status"] == "solved"
        assert rows[key]["violated_climb"] < 0.005, key
    # the price: a slightly longer flight, the same for both methods to 1e-6
    assert rows[3.0, "linear"]["J_nominal"] > rows[0.0, "linear"]["J_nominal"] + 1e-3
    assert rows[3.0, "linear"]["J_nominal"] == pytest.approx(
        rows[3.0, "sigma-points"]["J_nominal"], abs=1e-6)


def test_the_tightened_limit_is_ridden_where_the_nominal_one_was(rocket_runs):
    from cdoc_cli._model.margins import sigma_along

    plain = rocket_runs[0.0, "linear"].sweep.trajectories
    tight = rocket_runs[3.0, "linear"].sweep.trajectories
    model = rocket(3.0).study.problem
    sigma = sigma_along(model, model.path_constraints[0], tight)
    riding = plain["t"][plain["vy"] > 0.4 - 1e-5]
    tightened = tight["t"][tight["vy"] + 3 * sigma > 0.4 - 1e-5]
    assert len(riding) > 5 and len(tightened) > 5
    # over the whole of the nominal limit's arc (0.63 to tf): the tightened one from
    # earlier (0.48) to the same end
    step = 0.01
    assert tightened.min() < riding.min() + step < riding.max()
    assert tightened.max() == pytest.approx(riding.max(), abs=step)
    assert tightened.max() == pytest.approx(tight["t"].max(), abs=step)


@pytest.mark.parametrize("method", ["costate", "sensitivity-matrix", "sensitivity-function",
                                    "feedback"])
def test_every_method_carries_a_margin(method):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["constraints"] = {"path": [{"constraint": "x <= 0.3", "margin": 2.0}]}
    data["desensitize"].update(method=method, alpha=[1.0])
    data["feedback"] = {"law": "tvlqr", "Q": {"x": 1.0}, "R": {"u": 1.0}}
    data["transcription"] = {"tolerance": 1e-8}
    solved = cdoc.load(data).solve()
    assert solved.status == "solved"
    assert solved.trajectory["x"].max() <= 0.3 / (1 + 2.0 * SIGMA) + 1e-8


def test_a_closed_loop_margin_keeps_mu_the_open_loop_sensitivity(closed_margin):
    # J = integral u^2/2 - b X(1) for the solved control held fixed: dJ/db = -X(1)
    _, solved = closed_margin
    assert solved.mu0["b"] == pytest.approx(-solved.trajectory["x"].iloc[-1], abs=1e-8)


def test_show_prints_the_margin_and_its_sensitivities(cli):
    code, out, err = cli("show", ROCKET)  # a stop, too: the co-states' lines stay theirs
    assert code == 0, err
    assert "vy <= 0.4 (climb, margin 3 sigma)" in out
    assert "margin_dvy_da' = " in out and "margin_dvy_da(t0) = 0" in out


def test_a_dispersion_at_a_stop_takes_the_stop_time_into_account():
    """The rocket ends where x = 1: a draw's y(tf) moves with its own arrival time,
    dy(tf)/da = S_y + y' dtf/da, dtf/da = -(S_x) / x'. Bounding 3 sigma of y(tf) to half
    its free spread, the draws' own spread of y_final meets the bound (first order, 2,000
    draws: to 5 %), where S_y(tf) alone would be far from it."""
    data = yaml.safe_load(ROCKET.read_text())
    data["constraints"] = {"dispersion": {"y": 0.0104}}
    data["montecarlo"]["samples"] = 2000
    data["transcription"] = {"tolerance": 1e-8}
    result = cdoc.load(data).montecarlo()
    solved = result.sweep[0.0]
    assert solved.status == "solved"
    finals = result.table[result.table["status"] == "ok"]["y_final"]
    assert 3 * finals.std() == pytest.approx(0.0104, rel=0.05)
    sigma_a = 0.1
    fixed_time = 3 * sigma_a * abs(solved.trajectory["margin_dy_da"].iloc[-1])
    assert abs(fixed_time - 0.0104) > 0.2 * 0.0104


def test_solved_means_the_tightened_limit_holds_between_the_nodes_too():
    # the estimate counts how far a margin's row passes 0 between collocation points, as it
    # does for a plain path constraint: on the rocket at margin 3 it was 4.2e-6 (relative)
    # past it with `solved` at 1e-6 before, 8.6e-8 after one more refinement
    import casadi as cs

    problem = cdoc.load(ROOT / "problems" / "rocket_climb_limit.yaml")
    study = problem.study
    augmented, model = study.augmented, study.problem
    (solution,) = study.sweep(problem.spec.alphas[:1])
    assert solution.solved
    t = np.linspace(solution.mesh.t0, solution.tf, 20001)
    z, u = solution.states_at(t), solution.control(t)
    for _, row in augmented.robust_path:
        h = cs.Function("h", [augmented.z, model.u, model.p, model.t], [row]).map(t.size)
        values = np.asarray(h(z, u, np.tile(model.p0[:, None], (1, t.size)),
                              t[None, :])).ravel()
        assert values.max() / (1 + np.abs(values).max()) <= problem.tolerance
