"""The rival formulations: plain optima at alpha = 0, what each desensitizes, state
counts from the built problems, and the constrained Problems 1 and 2."""

import numpy as np
import pandas as pd
import pytest
from conftest import LQR, PAPER, PROBLEMS, lqr_coefficients, riccati_cost, study, sweep
from test_optima import zermelo_analytic_x1

from cdoc_cli._model.spec import load_spec, method_variant
from cdoc_cli._studies.frontier import bounds_from_sweep, solve_frontier
from cdoc_cli._studies.montecarlo import draw_parameters, montecarlo
from cdoc_cli._studies.study import Study

METHODS = [("costate", {}), ("sensitivity-matrix", {}), ("sensitivity-function", {}),
           ("sensitivity-function", {"final_only": True})]


def variant(name, method, alphas=None, **keys):
    spec = method_variant(load_spec(PROBLEMS / f"{name}.yaml"), method)
    data = spec.model_dump()
    data["desensitize"].update(keys)
    if alphas is not None:
        data["desensitize"]["alpha"] = alphas
    return Study(type(spec).model_validate(data))


def plain_optimum(name):
    if name == "zermelo":
        return -zermelo_analytic_x1()
    return riccati_cost(*lqr_coefficients(name))


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("method, keys", METHODS, ids=["costate", "matrix", "function",
                                                       "function-final"])
def test_every_method_at_alpha_zero_is_the_plain_optimum(name, method, keys):
    solution = variant(name, method, [0.0], **keys).sweep([0.0])[0]
    assert solution.solved
    assert solution.J == pytest.approx(plain_optimum(name), abs=1e-6)


def test_transition_matrix_carries_the_costates():
    # For Zermelo J = -x1(tf), so mu_p(t) = -dx1(tf)/dp(t) = -Phi_x1_p(t) and
    # lambda_x2(t) = -Phi_x1_x2(t): two methods' derived equations must agree.
    matrix = variant("zermelo", "sensitivity-matrix", [0.0, 100.0])
    costate = study("zermelo")
    t = np.linspace(0, 1, 41)
    for alpha in (0.0, 100.0):
        a = matrix.sweep([alpha])[0]
        b = costate.transcription.solve(alpha)
        names = matrix.augmented.costate_names
        za = a.states_at(t)[2:]
        zb = b.states_at(t)
        assert za[names.index("Phi_x1_p")] == pytest.approx(-zb[4], abs=1e-6)
        assert za[names.index("Phi_x1_x2")] == pytest.approx(-zb[3], abs=1e-6)
        assert za[names.index("Phi_p_p")] == pytest.approx(1.0, abs=1e-9)


def test_zermelo_matrix_desensitizes_the_final_state_and_costate_the_cost():
    draws = None
    for method, measure in [("sensitivity-matrix", "x1_final"), ("costate", "J")]:
        s = variant("zermelo", method)
        solutions = s.sweep(s.spec.alphas)
        draws = draw_parameters(s.spec, 100, 0) if draws is None else draws
        mc = montecarlo(s, solutions, draws)
        spread = [np.std(mc.x_final[a][0] if measure == "x1_final" else mc.J[a], ddof=1)
                  for a in mc.alphas]
        assert all(b < a for a, b in zip(spread, spread[1:])), (method, spread)
        assert spread[-1] < spread[0] / 20


@pytest.mark.slow
def test_compare_reports_state_counts_from_the_built_problems(cli, tmp_path):
    for name, n, l in [("zermelo", 2, 1), ("lqr_b", 1, 1)]:
        code, _, err = cli("compare", PROBLEMS / f"{name}.yaml", "--alpha", "0,100",
                           "--samples", "20", "--out", tmp_path / name)
        assert code == 0, err
        frame = pd.read_csv(tmp_path / name / "compare.csv")
        assert list(frame.columns[:10]) == ["method", "alpha", "states", "nlp_variables",
                                            "solve_s", "iterations", "J", "J_std", "J_min",
                                            "J_max"]
        states = frame.groupby("method")["states"].first().to_dict()
        expected = {"costate": 2 * (n + l), "sensitivity-matrix": (n + l) ** 2 + n + l,
                    "sensitivity-function": n + n * l}
        if name == "zermelo":  # its file has a feedback block: the feedback method too
            expected["feedback"] = n + l + n * (n + 1) // 2 + n * l
        assert states == expected
        assert {f"{s}_final_std" for s in study(name).problem.states} <= set(frame.columns)
        assert len(frame) == 2 * len(expected) and (frame.status == "solved").all()
        assert (tmp_path / name / "compare.png").stat().st_size > 10_000
        # alpha = 0 is the same plain optimum for every method
        at_zero = frame[frame.alpha == 0].J
        assert np.ptp(at_zero) < 1e-6


@pytest.mark.parametrize("name", ["zermelo", "lqr_b"])
def test_frontier_respects_its_bounds_and_no_sweep_point_lies_below_it(name):
    s = study(name)
    solutions = list(sweep(name))
    if name == "lqr_b":  # more points along the sweep than the file's two
        solutions = s.sweep([0.0, 10.0, 100.0, 1000.0])
    bounds = bounds_from_sweep(solutions, 6, "sensitivity")
    front = solve_frontier(s, solutions, bounds)
    for point in front:
        assert point.status == "solved"
        assert point.J_c <= point.bound * (1 + 1e-7)
    # At D = J_c of each sweep point, the constrained optimum is no worse than the point.
    at_sweep = solve_frontier(s, solutions, np.array([x.sensitivity for x in solutions]))
    for point, solution in zip(at_sweep, solutions):
        assert point.status == "solved"
        assert point.J <= solution.J + 1e-7 * max(1.0, abs(solution.J)), solution.alpha
    # Problem 2 on the same family: J <= J_bar holds and J_c falls as J_bar rises.
    costs = bounds_from_sweep(solutions, 4, "cost")
    second = solve_frontier(s, solutions, costs, bound="cost")
    assert all(p.status == "solved" and p.J <= p.bound + 1e-7 for p in second)
    sensitivities = [p.J_c for p in second]
    assert all(b < a for a, b in zip(sensitivities, sensitivities[1:]))


def test_frontier_command_writes_its_table(cli, tmp_path):
    code, _, err = cli("frontier", PROBLEMS / "zermelo.yaml", "--points", "5", "--out",
                       tmp_path / "f")
    assert code == 0, err
    frame = pd.read_csv(tmp_path / "f" / "frontier.csv")
    assert list(frame.columns) == ["D", "J", "J_c", "status"] and len(frame) == 5
    assert (frame.J_c <= frame.D * (1 + 1e-7)).all()
    assert (tmp_path / "f" / "frontier.png").exists()


@pytest.mark.parametrize("name", LQR)
def test_method_keys_are_refused_where_they_do_not_apply(cli, tmp_path, name):
    import yaml

    problem = yaml.safe_load((PROBLEMS / f"{name}.yaml").read_text())
    problem["desensitize"]["final_only"] = True  # costate has no final-only form
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(problem))
    code, _, err = cli("solve", path, "--out", tmp_path / "o")
    assert code == 2 and "desensitize.final_only" in err
