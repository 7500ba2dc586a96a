"""Budgets that hold and replays that say when they blow up (issue 32).

Every loop ends with a status within the alpha's budget (transcription.max_seconds):
refinement, IPOPT inside a factorization, the Riccati design, each closed-loop draw; and
a replay that leaves the region it can be trusted in is `diverged`, whichever replay
ran it. The commands run in-process with the replays' budget of evaluations cut to a
tenth (the mechanism, quickly); the kills run cdoc as a child process."""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import PROBLEMS

from cdoc_cli._numerics import deadline
from cdoc_cli._replay.limits import DIVERGENCE_FACTOR, TrustRegion


def write(tmp_path: Path, problem: dict) -> Path:
    path = tmp_path / f"{problem['name']}.yaml"
    path.write_text(yaml.safe_dump(problem, sort_keys=False))
    return path


# -- the deadline itself ------------------------------------------------------------------

def test_a_budget_inside_another_never_outlasts_it():
    assert deadline.remaining() == math.inf and deadline.budget() == math.inf
    with deadline.within(10.0):
        assert 9.0 < deadline.remaining() <= 10.0 and deadline.budget() == 10.0
        with deadline.within(100.0):  # the enclosing 10 s still hold
            assert deadline.remaining() <= 10.0 and deadline.budget() == 10.0
        with deadline.within(0.0):
            assert deadline.expired()
            with pytest.raises(deadline.OutOfTime, match="budget of 0 s"):
                deadline.check("the work")
        assert not deadline.expired()
    assert deadline.remaining() == math.inf


# -- refinement: the alpha's max_seconds holds whatever the mesh does ----------------------

BANG_ON_A_BREAKPOINT = {
    # the bang-bang problem of problems/published with v(tf) = 0.4: its switch at
    # ts = (tf + vf) / 2 = 1.2 sits exactly on a breakpoint of the 10-segment mesh, and at
    # alpha = 10 refinement grows past 700 segments, a tightening there spending minutes
    # inside one MUMPS factorization (issue 32: 280 s and going on a budget of 30 s)
    "name": "bang_on_a_breakpoint", "time": {"final": 2.0},
    "states": {"x": {"initial": 0.0}, "v": {"initial": 0.0, "final": 0.4}},
    "controls": {"u": {"lower": -1.0, "upper": 1.0}},
    "parameters": {"b": {"nominal": 1.0, "range": [0.95, 1.05]}},
    "dynamics": {"x": "v", "v": "b*u"}, "cost": {"terminal": "-x"},
    "transcription": {"segments": 10, "degree": 4},
    "desensitize": {"weights": {"b": 1.0}, "alpha": [10]},
}


def test_refinement_ends_within_the_alphas_budget(tmp_path):
    from cdoc_cli._model.spec import Overrides, load_spec, resolve
    from cdoc_cli._studies.study import Study

    path = write(tmp_path, BANG_ON_A_BREAKPOINT)
    budget = 3.0
    study = Study(resolve(load_spec(path), Overrides(max_seconds=budget), str(path)))
    started = time.monotonic()
    solution = study.solve(10.0)
    spent = time.monotonic() - started
    # the budget, one transcription build and a replay (before issue 32: 347 s of 10)
    assert spent < 3 * budget + 3, spent
    assert solution.status == "inaccurate"
    assert "transcription.max_seconds" in solution.message


def test_a_large_nlp_is_stopped_inside_ipopt_at_the_deadline():
    # a solve in a forked child (isolated.py) ends at the deadline, not when IPOPT does
    from cdoc_cli._numerics import isolated

    started = time.monotonic()
    finished, value = isolated.run_isolated(lambda: time.sleep(60), 0.5)
    assert not finished and value is None
    assert time.monotonic() - started < 0.5 + isolated.GRACE_SECONDS + 1.0
    assert isolated.run_isolated(lambda: np.arange(3) * 2, 10.0)[1].tolist() == [0, 2, 4]
    with pytest.raises(RuntimeError, match="ZeroDivisionError"):
        isolated.run_isolated(lambda: 1 / 0, 10.0)


def test_a_forked_solve_gives_the_same_bits_and_a_crashed_one_a_status(monkeypatch):
    import os

    from conftest import study

    import cdoc_cli._numerics.nlp_policy as nlp_policy

    transcription = study("zermelo", segments=10).transcription
    here = transcription.solve(0.0)
    monkeypatch.setattr(nlp_policy, "ISOLATE_VARIABLES", 0)  # every solve in a child
    with deadline.within(60.0):
        forked = transcription.solve(0.0)
        assert forked.status == here.status == "solved"
        assert forked.J == here.J and np.array_equal(forked.Z, here.Z)
        monkeypatch.setattr(nlp_policy.NlpPolicy, "_run", lambda *a: os._exit(9))
        crashed = transcription.solve(0.0)
    assert crashed.status == "solver_died" and not crashed.converged


# -- closed loops: design_failed and diverged, never an endless run ------------------------

def zermelo_with_feedback(tmp_path, name, **feedback):
    problem = yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text())
    problem["name"] = name
    problem["desensitize"]["alpha"] = [0]
    problem["montecarlo"]["samples"] = 42
    problem["feedback"].update(feedback)
    return write(tmp_path, problem)


@pytest.fixture
def small_budget(monkeypatch):
    """The replays' budget of evaluations a tenth of cdoc's: the mechanism, quickly."""
    import cdoc_cli._replay.limits as limits

    monkeypatch.setattr(limits, "EVALUATIONS_BASE", 2_000)
    monkeypatch.setattr(limits, "EVALUATIONS_PER_SEGMENT", 100)


@pytest.mark.parametrize("name, feedback, why", [
    ("tiny_r", {"R": {"u": 1e-12}}, "the Riccati integration stopped"),
    ("stiff", {"R": {"u": 1e-6}, "Qf": {"x2": 1e6}}, "the Riccati integration stopped"),
    ("extremes", {"Q": {"x1": 1e308, "x2": 1.0}, "Qf": {"x2": 1e300}, "R": {"u": 1e-308}},
     "feedback.R is too small"),
])
def test_a_law_whose_gains_cannot_be_computed_is_design_failed(cli, small_budget, tmp_path,
                                                              name, feedback, why):
    path = zermelo_with_feedback(tmp_path, name, **feedback)
    out = tmp_path / "out"
    code, _, err = cli("montecarlo", path, "--closed-loop", "--segments", "10",
                       "--no-plots", "--out", out)
    assert code == 1 and "Traceback" not in err, err
    assert "42 design_failed" in err
    summary = pd.read_csv(out / "closedloop_summary.csv")
    assert summary.draws_failed.tolist() == [42] and why in summary.message[0]
    assert set(pd.read_csv(out / "closedloop.csv").status) == {"design_failed"}
    assert pd.read_csv(out / "gains.csv").empty  # the table is written, with no gains


def test_closed_loop_draws_past_a_finite_escape_time_are_diverged(cli, small_budget, tmp_path):
    # x' = p x^2 + u from x(0) = 1 escapes at t = 1 / p uncontrolled; the tracking law
    # holds the draws near the nominal p = 0.5, not those far above it
    problem = {"name": "escape", "time": {"final": 1.0}, "states": {"x": {"initial": 1.0}},
               "controls": {"u": {}}, "parameters": {"p": {"nominal": 0.5,
                                                           "range": [0.0, 6.0]}},
               "dynamics": {"x": "p*x^2 + u"}, "cost": {"running": "x^2 + u^2"},
               "transcription": {"segments": 5, "degree": 5},
               "desensitize": {"weights": {"p": 1.0}, "alpha": [0]},
               "feedback": {"law": "tvlqr", "Q": {"x": 1.0}, "R": {"u": 1.0}},
               "montecarlo": {"samples": 12, "distribution": "uniform", "seed": 0}}
    out = tmp_path / "out"
    code, _, err = cli("montecarlo", write(tmp_path, problem), "--closed-loop",
                       "--no-plots", "--max-seconds", "30", "--out", out)
    assert code == 1 and "Traceback" not in err, err
    draws = pd.read_csv(out / "closedloop.csv")
    ok = draws[draws.status == "ok"]
    assert set(draws.status) == {"ok", "diverged"}
    assert ok.p.max() < draws[draws.status == "diverged"].p.min()
    assert np.isfinite(ok.J).all() and draws[draws.status == "diverged"].J.isna().all()


def test_the_closed_loop_stops_at_the_alphas_budget():
    from conftest import study

    from cdoc_cli._replay.closedloop import TVLQR

    zermelo = study("zermelo", segments=10)
    solution = zermelo.sweep([0.0])[0]
    law = TVLQR(solution.control, zermelo.problem, zermelo.problem.feedback, solution.x0)
    draws = np.linspace(9.0, 11.0, 5)[None, :]
    with deadline.within(0.0):
        started = time.monotonic()
        result = law.replay(draws)
    assert result.failed.all() and time.monotonic() - started < 5.0


# -- a blown-up replay is `diverged`, not `ok` ---------------------------------------------

def test_a_fixed_step_replay_gone_unstable_is_not_called_ok(cli, small_budget, tmp_path):
    # issue 32: with a drag of 1e8 (p - 1)^2 v no draw away from p = 1 reaches x = 1, yet
    # the fast replay, checked only at the nominal probe (the adaptive replay failed on the
    # extremes), said `ok` at tf = 0.37 with x_final = 4e109
    problem = {"name": "drag", "time": {"final": {"guess": 1.4, "lower": 0.1, "upper": 5.0},
                                        "stop": "x - 1"},
               "states": {"x": {"initial": 0.0, "final": 1.0}, "v": {"initial": 0.0}},
               "controls": {"u": {"lower": 0.0, "upper": 1.0, "guess": 1.0}},
               "parameters": {"p": {"nominal": 1.0, "range": [0.9, 1.1]}},
               "dynamics": {"x": "v", "v": "u - 1e8*(p - 1)**2*v"},
               "cost": {"terminal": "t"}, "transcription": {"segments": 4, "degree": 6},
               "desensitize": {"weights": {"p": 1.0}, "alpha": [0]},
               "montecarlo": {"samples": 4, "distribution": "uniform", "seed": 1}}
    out = tmp_path / "out"
    code, _, err = cli("montecarlo", write(tmp_path, problem), "--no-plots", "--out", out)
    assert code == 1 and "Traceback" not in err, err
    draws = pd.read_csv(out / "montecarlo.csv")
    assert "ok" not in set(draws.status), draws
    summary = pd.read_csv(out / "montecarlo_summary.csv")
    assert summary.replay[0] == "adaptive"


def test_a_state_beyond_the_trusted_region_is_diverged(cli, tmp_path):
    # x' = p x from x(0) = 1: x(1) = e^p exactly. The nominal path (p = 1) reaches e, so a
    # draw is trusted while e^p <= DIVERGENCE_FACTOR (1 + e), p <= about 15.1
    problem = {"name": "grow", "time": {"final": 1.0}, "states": {"x": {"initial": 1.0}},
               "controls": {"u": {"lower": -1.0, "upper": 1.0}},
               "parameters": {"p": {"nominal": 1.0, "range": [0.0, 20.0]}},
               "dynamics": {"x": "p*x + 0.001*u"}, "cost": {"running": "u^2",
                                                            "terminal": "x"},
               "transcription": {"segments": 4, "degree": 6},
               "desensitize": {"weights": {"p": 1.0}, "alpha": [0]},
               "montecarlo": {"samples": 40, "distribution": "uniform", "seed": 2}}
    out = tmp_path / "out"
    code, _, err = cli("montecarlo", write(tmp_path, problem), "--no-plots", "--out", out)
    assert code == 1, err
    draws = pd.read_csv(out / "montecarlo.csv")
    limit = math.log(DIVERGENCE_FACTOR * (1 + math.e))
    far = np.abs(draws.p - limit) > 0.05  # the control's 1e-3 u moves x(1) a little
    expected = np.where(draws.p > limit, "diverged", "ok")
    assert (draws.status[far] == expected[far]).all()
    assert (draws.status == "diverged").sum() >= 5 and (draws.status == "ok").sum() >= 5
    # issue 33, item 4: the summary's spread is over the draws that replayed; the
    # statistics over every draw count a diverged one at +inf, as a censored one
    summary = pd.read_csv(out / "montecarlo_summary.csv").iloc[0]
    ok = draws.status == "ok"
    assert summary.draws_ok == ok.sum() and summary.draws_failed == (~ok).sum()
    assert summary.J_std == pytest.approx(draws.J[ok].std(ddof=1), rel=1e-12)
    every = np.where(ok, draws.J, np.inf)
    assert summary.J_p50_all == np.percentile(every, 50, method="inverted_cdf")
    assert summary.J_p95_all == math.inf  # more than 5 % of the draws diverged


def test_the_trusted_region_counts_infinities_and_leaves_nan_to_the_caller():
    region = TrustRegion(np.array([[1.0, -3.0], [0.0, 0.0]]))
    assert region.bounds.tolist() == [DIVERGENCE_FACTOR * 4, DIVERGENCE_FACTOR]
    x = np.array([[1.0, 5e6, np.inf, np.nan], [0.0, 0.0, 0.0, 0.0]])
    assert region.outside(x).tolist() == [False, True, True, False]


# -- every child ends with cdoc -------------------------------------------------------------

def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            children.setdefault(int(fields[1]), []).append(int(entry))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in "ZX"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the children")
@pytest.mark.parametrize("sig, after", [
    (signal.SIGTERM, 4.0),  # in the Monte-Carlo, its workers and the figure workers up
    pytest.param(signal.SIGTERM, 2.0, marks=pytest.mark.slow),  # in the sweep
    pytest.param(signal.SIGTERM, 7.0, marks=pytest.mark.slow),  # while figures are drawn
    pytest.param(signal.SIGINT, 5.0, marks=pytest.mark.slow)])
def test_no_child_survives_cdoc(tmp_path, sig, after):
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "cdoc_cli", "montecarlo",
                                PROBLEMS / "zermelo.yaml", "--samples", "3000",
                                "--jobs", "2", "--out", out],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen: set[int] = set()
    deadline_at = time.monotonic() + after
    while time.monotonic() < deadline_at and process.poll() is None:
        seen |= _descendants(process.pid)
        time.sleep(0.1)
    if process.poll() is None:
        seen |= _descendants(process.pid)
        process.send_signal(sig)
    assert seen, "the run started no worker to check"
    _, err = process.communicate(timeout=60)  # the pipes close: no child holds them
    time.sleep(1.0)  # the workers' watch of their parent takes up to half a second
    assert not [pid for pid in seen if _alive(pid)], err
    assert b"Traceback" not in err
    if process.returncode != 0:  # exit 143 or 130; after Ctrl-C Python may also end by
        # the signal itself (one run in several did, during figures: cause not found)
        assert process.returncode in ((143,) if sig == signal.SIGTERM else (130, -sig)), err


def test_the_fast_replay_is_confirmed_where_its_draws_ended():
    # the adaptive replay re-runs the draws of lowest and highest J: a fast replay off
    # there by more than 10 x its tolerance is not used for the alpha
    from conftest import study

    from cdoc_cli._replay.simulate import Replayer
    from cdoc_cli._studies.montecarlo import FAST_TOLERANCE, _Draws

    zermelo = study("zermelo", segments=10)
    solution = zermelo.sweep([0.0])[0]
    adaptive = Replayer(zermelo.problem)
    draws = np.linspace(9.0, 11.0, 7)[None, :]
    exact = _Draws.of(None, adaptive, solution.control, draws, solution.x0)
    assert exact.tolerance == 0.0 and not exact.failed.any()
    fast_like = _Draws(J=exact.J.copy(), x_final=exact.x_final, failed=exact.failed,
                       t_final=exact.t_final, no_stop=exact.no_stop, tolerance=FAST_TOLERANCE)
    assert fast_like.agrees_with(adaptive, solution.control, draws, solution.x0)
    middle = int(np.argsort(fast_like.J)[3])
    fast_like.J[middle] += 1e-3  # between the extremes: not what is checked
    assert fast_like.agrees_with(adaptive, solution.control, draws, solution.x0)
    fast_like.J[np.argmax(fast_like.J)] *= 1 + 1e-7  # off at the highest J
    assert not fast_like.agrees_with(adaptive, solution.control, draws, solution.x0)
