"""Trust: co-state checks that pass and fail, failures per alpha, nothing lost on a kill."""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as cs
import pandas as pd
import pytest
import yaml
from conftest import PAPER, PROBLEMS, sweep

import cdoc_cli._model.spec
import cdoc_cli._studies.study
from cdoc_cli._model.formulations.costate import augment

ZERMELO = PROBLEMS / "zermelo.yaml"


@pytest.mark.parametrize("name", PAPER)
def test_check_passes_on_every_paper_problem(cli, tmp_path, name):
    code, out, err = cli("check", PROBLEMS / f"{name}.yaml", "--times", "4", "--out",
                         tmp_path / "o")
    assert code == 0, err
    frame = pd.read_csv(tmp_path / "o" / "check.csv")
    assert list(frame.columns[:6]) == ["alpha", "t", "name", "costate", "finite_difference",
                                       "rel_error"]
    alphas = sorted({s.alpha for s in sweep(name)})
    assert sorted(frame.alpha.unique()) == alphas
    n_names = len(frame.name.unique())
    assert len(frame) == len(alphas) * 4 * n_names
    assert (frame.rel_error < 1e-3).all()


def _wrong_augment(problem, method, settings=None):
    """The C-DOC problem with the mu equation off by 2 %."""
    right = augment(problem)
    n = problem.n
    right.extra_dot = cs.vertcat(right.extra_dot[:n], 1.02 * right.extra_dot[n:])
    return right


def test_check_fails_on_a_wrong_costate(cli, tmp_path, monkeypatch):
    monkeypatch.setattr(cdoc_cli._studies.study, "desensitize", _wrong_augment)
    code, out, err = cli("check", ZERMELO, "--alpha", "0,100", "--times", "3", "--out",
                         tmp_path / "o")
    assert code == 1
    assert "co-state check(s) failed" in err and "mu_p" in err
    frame = pd.read_csv(tmp_path / "o" / "check.csv")
    wrong = frame[frame.name == "p"]
    assert (wrong.rel_error > 1e-3).any()  # mu is off
    assert (frame[frame.name != "p"].rel_error < 1e-6).all()  # lambda is untouched


def _variant(tmp_path, name, change):
    problem = yaml.safe_load((PROBLEMS / f"{name}.yaml").read_text())
    change(problem)
    path = tmp_path / f"{name}-variant.yaml"
    path.write_text(yaml.safe_dump(problem))
    return path


def test_one_failing_alpha_is_recorded_and_the_rest_go_on(cli, tmp_path, monkeypatch):
    # A negative weight rewards sensitivity: at alpha = 1000 the objective is unbounded
    # below and IPOPT runs out of iterations; alpha = 0 and 1 are fine. A problem file
    # may not say so (the weight check refuses it), so the check is switched off here.
    monkeypatch.setattr(cdoc_cli._model.spec, "_check_weight", lambda *args: None)

    def change(problem):
        problem["desensitize"]["weights"] = {"b": -0.5}
        problem["solver"] = {"max_iter": 200}

    path = _variant(tmp_path, "lqr_b", change)
    code, out, err = cli("montecarlo", path, "--alpha", "0,1,1000", "--samples", "10",
                         "--out", tmp_path / "o", "--no-plots")
    assert code == 1
    last = err.strip().splitlines()[-1]
    assert "1 of 3 alpha not solved" in last and "alpha=1000: max_iter" in last
    assert "mu_b reaches" in err  # the hint names the runaway variable
    table = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert table.status.tolist() == ["solved", "solved", "max_iter"]
    assert table.J[0] == pytest.approx(sweep("lqr_b")[0].J, abs=1e-9)
    assert "collocation" in table.message[2] or "reaches" in table.message[2]
    trajectory = pd.read_csv(tmp_path / "o" / "trajectory.csv")
    assert sorted(trajectory.alpha.unique()) == [0, 1]
    summary = pd.read_csv(tmp_path / "o" / "montecarlo_summary.csv")
    assert summary.status.tolist() == ["solved", "solved", "max_iter"]
    assert summary.J_std.notna().tolist() == [True, True, False]


def test_failed_warm_start_is_retried_cold(cli, tmp_path):
    # Warm from alpha = 0 the unstable plant needs ~50 iterations at alpha = 1000, cold
    # under 10: with a limit of 30 only the cold retry succeeds.
    def change(problem):
        problem["solver"] = {"max_iter": 30}

    path = _variant(tmp_path, "lqr_a_unstable", change)
    code, out, err = cli("sweep", path, "--out", tmp_path / "o", "--no-plots")
    assert code == 0, err
    table = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert table.status.tolist() == ["solved", "solved"]
    reference = sweep("lqr_a_unstable")[1]
    assert table.J[1] == pytest.approx(reference.J, abs=1e-6)


def test_infeasible_bound_gives_status_and_exit_1(cli, tmp_path):
    problem = yaml.safe_load(ZERMELO.read_text())
    problem["constraints"] = {"path": ["x2 <= -0.1"]}  # but x2(t0) = 0
    path = tmp_path / "infeasible.yaml"
    path.write_text(yaml.safe_dump(problem))
    code, out, err = cli("montecarlo", path, "--alpha", "0,10", "--samples", "5", "--out",
                         tmp_path / "o", "--no-plots")
    assert code == 1
    table = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert len(table) == 2 and not (table.status == "solved").any()
    assert table.message.str.contains("path constraint x2 <= -0.1|collocation").all()
    summary = pd.read_csv(tmp_path / "o" / "montecarlo_summary.csv")
    assert summary.status.tolist() == table.status.tolist()


def test_failed_warm_start_never_poisons_the_next_alpha(monkeypatch):
    from conftest import study as make_study

    s = make_study("zermelo")
    real_solve = s.transcription.solve
    warm_from = {}

    def solve(alpha, warm=None, parameters=None, **polish):
        if not polish:  # the polish re-solves from the solution itself: not a start
            warm_from.setdefault(alpha, []).append(None if warm is None else warm.alpha)
        solution = real_solve(alpha, warm, parameters, **polish)
        if alpha == 10.0:  # pretend both tries at alpha = 10 failed
            solution = dataclasses.replace(solution, status="max_iter")
        return solution

    monkeypatch.setattr(s.transcription, "solve", solve)
    solutions = s.sweep([0, 10, 100])
    assert [x.status for x in solutions] == ["solved", "max_iter", "solved"]
    assert warm_from[10.0] == [0.0, None]  # warm from alpha = 0, then one cold retry
    assert warm_from[100.0] == [0.0]  # from the last solved alpha, not the failed one


SLOW_ALPHAS = "0,1,2,5,10,20,50,100,200,500,1000,2000,5000,10000"


def _sweep_command(out: Path):
    return [sys.executable, "-m", "cdoc_cli", "sweep", str(PROBLEMS / "lqr_a_stable.yaml"),
            "--segments", "300", "--alpha", SLOW_ALPHAS, "--no-plots", "--out", str(out)]


def _rows(path: Path) -> int:
    try:
        return max(len(path.read_text().splitlines()) - 1, 0)
    except OSError:
        return 0


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_interrupted_sweep_resumes_with_only_the_missing_alphas(tmp_path, how):
    total = len(SLOW_ALPHAS.split(","))
    reference = tmp_path / "reference"
    subprocess.run(_sweep_command(reference), check=True, capture_output=True)

    out = tmp_path / "interrupted"
    # A shell without job control starts background jobs with SIGINT ignored, and the
    # child would inherit that: give it the default disposition, as a terminal would.
    process = subprocess.Popen(_sweep_command(out), stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while _rows(out / "sweep.csv") < 3 and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(process.pid, how)
    _, stderr = process.communicate(timeout=60)
    kept = _rows(out / "sweep.csv")
    assert 3 <= kept < total, "the sweep finished before it could be interrupted"
    if how == signal.SIGINT:
        assert process.returncode == 130 and "interrupted" in stderr
        assert "Traceback" not in stderr
    rows_before = pd.read_csv(out / "sweep.csv")
    assert (rows_before.status == "solved").all()

    rerun = subprocess.run(_sweep_command(out), capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    record = yaml.safe_load((out / "run.yaml").read_text())
    assert len(record["alphas_reused"]) >= kept
    assert len(record["alphas_reused"]) + len(record["alphas_solved"]) == total
    assert set(rows_before.alpha) <= set(record["alphas_reused"])
    resumed = pd.read_csv(out / "sweep.csv").drop(columns="solve_s")
    expected = pd.read_csv(reference / "sweep.csv").drop(columns="solve_s")
    pd.testing.assert_frame_equal(resumed, expected)
    assert (out / "trajectory.csv").read_bytes() == (reference / "trajectory.csv").read_bytes()


def test_other_options_never_overwrite_silently(cli, tmp_path):
    out = tmp_path / "o"
    assert cli("solve", ZERMELO, "--alpha", "0", "--out", out)[0] == 0
    first = (out / "sweep.csv").read_text()
    key = yaml.safe_load((out / "run.yaml").read_text())["key"]
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--out", out)
    assert code == 0 and "moved to" in err
    assert (out / "archive" / key / "sweep.csv").read_text() == first
    assert pd.read_csv(out / "sweep.csv").alpha.tolist() == [10]
    # The same run again reuses its cached solve and archives nothing.
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--out", out)
    assert code == 0 and "moved to" not in err and "reused 1 cached" in err
    assert len(list((out / "archive").iterdir())) == 1
    # --force recomputes in place.
    code, _, err = cli("solve", ZERMELO, "--alpha", "10", "--out", out, "--force")
    assert code == 0 and "reused" not in err


def test_no_partial_files_are_left_behind(cli, tmp_path):
    out = tmp_path / "o"
    assert cli("sweep", ZERMELO, "--alpha", "0,10", "--out", out)[0] == 0
    leftovers = [p for p in out.rglob(".*") if p.is_file() and not p.parent.name.startswith(".")
                 and p.parent != out / ".cache"]
    assert not [p for p in leftovers if p.name.startswith(".") and p.suffix in (".csv", ".png")]



def test_check_passes_on_a_problem_with_every_feature(cli, tmp_path):
    # Two parameters (one in phi, so mu(tf) = dphi/dp != 0; one in L), t0 != 0, a
    # time-varying weight, path and terminal constraints, two controls, normal draws.
    problem = Path(__file__).parent / "problems" / "features.yaml"
    code, _, err = cli("check", problem, "--times", "5", "--out", tmp_path / "o")
    assert code == 0, err
    frame = pd.read_csv(tmp_path / "o" / "check.csv")
    assert set(frame.costate_name) == {"mu_k", "mu_c", "lambda_x", "lambda_v"}
    assert (frame.rel_error < 1e-3).all()
    at_start = frame[(frame.t == 1.0) & (frame.costate_name == "mu_c")]
    assert (at_start.costate.abs() > 1e-5).all()  # a real sensitivity, not a zero
    code, _, err = cli("montecarlo", problem, "--out", tmp_path / "o", "--no-plots")
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "o" / "montecarlo_summary.csv")
    assert (summary.samples == 50).all() and summary.J_std.notna().all()


TRANSFER = {  # rest to rest in 2 s with the cost of the control alone: J cannot see k
    "name": "transfer", "time": {"final": 2.0},
    "states": {"x": {"initial": 0.0, "final": 1.0}, "v": {"initial": 0.0, "final": 0.0}},
    "controls": {"u": {}}, "parameters": {"k": {"nominal": 1.0, "range": [0.9, 1.1]}},
    "dynamics": {"x": "v", "v": "k*u"}, "cost": {"running": "u^2"},
    "desensitize": {"weights": {"k": 1.0}, "alpha": [0, 10]},
}


def test_a_cost_no_parameter_reaches_gets_a_note_and_gives_mu_zero():
    # J = integral of u^2 for any control, whatever k: mu = 0 and alpha changes nothing,
    # which the note says before anything is solved; u = 1.5 (1 - t), J = 1.5 (by hand).
    import copy

    spec = cdoc_cli._model.spec.parse_spec(copy.deepcopy(TRANSFER), "t.yaml")
    study = cdoc_cli._studies.study.Study(spec)
    assert any(note.startswith("J reads neither the states nor the parameters")
               for note in study.notes)
    low, high = study.sweep([0.0, 10.0])
    assert low.J == pytest.approx(1.5, rel=1e-9) and high.J == pytest.approx(1.5, rel=1e-9)
    assert abs(low.mu0[0]) < 1e-9 and abs(high.mu0[0]) < 1e-9
    for change in ({"cost": {"running": "u^2 + 0.1*x^2"}},  # reads a state: k reaches it
                   {"cost": {"running": "u^2", "terminal": "k"}},
                   {"desensitize": {"method": "sensitivity-matrix", "alpha": [0]}}):
        data = {**copy.deepcopy(TRANSFER), **change}
        other = cdoc_cli._studies.study.Study(cdoc_cli._model.spec.parse_spec(data, "t.yaml"))
        assert not any(note.startswith("J reads neither") for note in other.notes), change
