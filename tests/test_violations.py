"""Monte-Carlo violation counts (issue 36, item 4): each draw's largest excess over every
path constraint and terminal inequality (montecarlo.csv `violation_<name>`), and per
alpha the share of the draws that break it and the largest excess
(montecarlo_summary.csv `violated_<name>`, `violation_max_<name>`). Checked on problems
whose perturbed paths are in closed form (their headers)."""

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import ROOT

import cdoc_cli as cdoc
from cdoc_cli._replay.violations import _peak

PROBLEMS = ROOT / "tests" / "problems"


@pytest.fixture(scope="module")
def riding():
    """path_limit.yaml: the optimum rides x <= 0.3 at tf and x >= 0.29 is 0.01 below it."""
    return cdoc.load(PROBLEMS / "path_limit.yaml").montecarlo()


def test_each_draw_breaks_the_limits_it_rides_by_the_closed_form(riding):
    table = riding.table
    b = table["b"].to_numpy()
    path = np.maximum(0.0, 0.3 * (b - 1.0))  # x(t) = 0.3 b t, largest at tf
    final = np.maximum(0.0, 0.29 - 0.3 * b)
    # the solve's u = 0.3 to IPOPT's 1e-8: the excesses to a few times that
    assert np.max(np.abs(table["violation_c1"] - path)) < 3e-8
    assert np.max(np.abs(table["violation_c2"] - final)) < 3e-8
    assert (table["violation_c1"] > 0).sum() > 150 and (table["violation_c2"] > 0).sum() > 50


def test_the_summary_counts_the_draws_that_break_each_limit(riding):
    table, row = riding.table, riding.summary.iloc[0]
    b = table["b"].to_numpy()
    assert row["violated_c1"] == pytest.approx(np.mean(b > 1.0 + 1e-6))
    assert row["violated_c2"] == pytest.approx(np.mean(b < 29 / 30 - 1e-6))
    assert row["violation_max_c1"] == pytest.approx(0.3 * (b.max() - 1.0), abs=3e-8)
    assert row["violation_max_c2"] == pytest.approx(0.29 - 0.3 * b.min(), abs=3e-8)
    # a gain drawn normal about 1: about half the flights pass the limit the optimum rides
    assert abs(row["violated_c1"] - 0.5) < 3 * np.sqrt(0.25 / len(b))


def test_a_path_limit_broken_between_the_dense_points_is_measured_at_its_peak():
    result = cdoc.load(PROBLEMS / "path_peak.yaml").montecarlo()
    b = result.table["b"].to_numpy()
    exact = np.maximum(0.0, b / (2 * np.pi) - 0.2)  # sin(2 pi t) b / (2 pi) at t = 1/4
    assert np.max(np.abs(result.table["violation_c1"] - exact)) < 2e-7
    assert result.summary.iloc[0]["violated_c1"] == pytest.approx(np.mean(exact > 1e-6))


def test_the_peak_between_samples_is_sharpened_to_third_order():
    t = np.linspace(0.0, 1.0, 15)  # spacing 1/14: the peak at 0.3 falls between samples
    values = np.sin(np.pi * (t - 0.3) + np.pi / 2)[None, :]  # peak 1 at t = 0.3
    inside = np.ones_like(t, dtype=bool)
    raw = values.max()
    assert 1.0 - raw > 1e-3  # the largest sample misses the peak by more than that
    assert abs(_peak(values, t, inside)[0] - 1.0) < 1e-4
    # at a segment boundary (a kink may sit there) the sample stands as it is
    assert _peak(values, t, np.zeros_like(inside))[0] == raw


def test_a_problem_without_limits_has_no_violation_columns():
    result = cdoc.load(ROOT / "problems" / "zermelo.yaml").montecarlo(samples=20)
    assert not [c for c in result.table.columns if c.startswith("violation")]
    assert not [c for c in result.summary.columns if c.startswith("violat")]



def test_the_closed_loop_counts_the_violations_of_its_own_flights():
    """Tracked by TV-LQR with Q = 10, R = 1 and Qf = 0, K(t) = P(t) = r tanh(r (1 - t)),
    r = sqrt(10), and the error e = x - 0.3 t obeys e' = 0.3 (b - 1) - b K(t) e, e(0) = 0:
    rising on a draw with b > 1, so x - 0.3 peaks at tf, at e(1); replayed here by scipy,
    not by cdoc."""
    from scipy.integrate import solve_ivp

    data = yaml.safe_load((PROBLEMS / "path_limit.yaml").read_text())
    data["feedback"] = {"law": "tvlqr", "Q": {"x": 10.0}, "R": {"u": 1.0}}
    data["montecarlo"]["samples"] = 60
    problem = cdoc.load(data)
    result = problem.closed_loop()
    b = result.table["b"].to_numpy()
    r = np.sqrt(10.0)
    e1 = np.array([solve_ivp(lambda t, e, g=g: 0.3 * (g - 1) - g * r * np.tanh(r * (1 - t)) * e,
                             (0.0, 1.0), [0.0], rtol=1e-11, atol=1e-13).y[0, -1] for g in b])
    assert np.max(np.abs(result.table["violation_c1"] - np.maximum(0.0, e1))) < 1e-7
    assert np.max(np.abs(result.table["violation_c2"] - np.maximum(0.0, -0.01 - e1))) < 1e-7
    # feedback pulls every flight back toward the reference: smaller excesses than open loop
    open_loop = problem.montecarlo(samples=60).summary.iloc[0]
    row = result.summary.iloc[0]
    assert 0 < row["violation_max_c1"] < 0.5 * open_loop["violation_max_c1"]
    assert row["violated_c1"] == pytest.approx(np.mean(e1 > 1e-6))


def test_the_batch_report_lists_the_limits_the_draws_break(cli, tmp_path):
    config = tmp_path / "limits.yaml"
    config.write_text(yaml.safe_dump({"jobs": 1, "plots": False, "overrides": {"samples": 40},
                                      "problems": [{"file": str(PROBLEMS / "path_limit.yaml")}]}))
    code, _, err = cli("batch", config, "--out", tmp_path / "b")
    assert code == 0, err
    report = (tmp_path / "b" / "report.md").read_text()
    summary = pd.read_csv(tmp_path / "b" / "path_limit" / "montecarlo_summary.csv")
    heading = report.index("Limits broken by the draws")
    table = report[heading:].splitlines()[2:5]
    assert "violated_c1" in table[0] and "violated_predicted_c2" in table[0]
    assert f"{summary['violated_c1'][0]:.7g}" in table[2]


def test_the_terminal_shows_the_limits_the_draws_break(cli, tmp_path):
    code, out, err = cli("montecarlo", PROBLEMS / "path_limit.yaml", "--samples", "40",
                         "--out", tmp_path / "o")
    assert code == 0, err
    assert "Limits broken by the draws" in out
    assert "violated_c1" in out and "violated_predicted_c2" in out


def test_a_problem_without_limits_shows_no_limits_table(cli, tmp_path):
    code, out, err = cli("montecarlo", ROOT / "problems" / "lqr_b.yaml", "--samples", "10",
                         "--alpha", "0", "--out", tmp_path / "o")
    assert code == 0, err
    assert "Monte-Carlo" in out and "Limits broken" not in out
