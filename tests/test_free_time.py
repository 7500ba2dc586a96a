"""Free final time (issue 12): the NLP, the stopping-condition adjoint and the replays
that end on the stop. References: closed forms (tests/problems/stop_or_not.yaml), central
differences of the event-stopped replay (never the NLP's states) and the first-order
spread sqrt(sum_q mu0_q^2 Var p_q)."""

import numpy as np
import pytest
from conftest import ROOT

from cdoc_cli._model.spec import Overrides, load_spec, parse_spec, resolve
from cdoc_cli._numerics.control_law import OpenLoop
from cdoc_cli._numerics.control_signal import ControlSignal
from cdoc_cli._replay.simulate import Replayer
from cdoc_cli._studies.montecarlo import DRAW_NO_STOP, DRAW_OK, montecarlo, replay_alpha
from cdoc_cli._studies.study import Study
from cdoc_cli._studies.tables import montecarlo_summary
from cdoc_cli._studies.verify import check_costates

EXAMPLES = ["rocket_min_time", "rocket_soft_target"]
ALPHAS = [0.0, 10.0, 1000.0]


def study_of(path, **overrides):
    return Study(resolve(load_spec(path), Overrides(**overrides), str(path)), str(path))


def example(name, **overrides):
    return study_of(ROOT / "problems" / f"{name}.yaml", **overrides)


@pytest.fixture(scope="module")
def sweeps():
    studies = {name: example(name, alpha=ALPHAS) for name in EXAMPLES}
    return {name: (study, study.sweep(ALPHAS)) for name, study in studies.items()}


@pytest.mark.parametrize("name", EXAMPLES)
def test_examples_solve_with_a_free_final_time(sweeps, name):
    study, solutions = sweeps[name]
    assert [s.status for s in solutions] == ["solved"] * 3, [s.message for s in solutions]
    for solution in solutions:
        assert study.problem.tf_lower < solution.tf < study.problem.tf_upper
        # the nominal replay stops where the NLP put tf, and reproduces J
        replay = Replayer(study.problem).run(solution.control, study.problem.p0[:, None],
                                             solution.x0)
        assert replay.t_final[0] == pytest.approx(solution.tf, rel=1e-9)
        assert replay.J[0] == pytest.approx(solution.J, rel=1e-8)


@pytest.mark.parametrize("name", EXAMPLES)
def test_costates_at_t0_are_the_event_stopped_replay_gradients(sweeps, name):
    study, solutions = sweeps[name]
    for solution in solutions:
        rows = check_costates(study, solution, np.array([solution.mesh.t0]))
        assert len(rows) == study.problem.l + study.problem.n
        for row in rows:
            assert row["rel_error"] <= 1e-5, row


def test_the_stopping_condition_moves_the_costates():
    # Without the stop's term, lambda_x(tf) would be 0; with it, -c s_x = -1 / vx(tf).
    study = example("rocket_min_time", alpha=[0.0])
    solution = study.sweep([0.0])[0]
    n = study.problem.n
    lambda_x_final = solution.Z[n, -1]
    vx_final, w, y_final = solution.Z[2, -1], study.problem.p0[0], solution.Z[1, -1]
    assert lambda_x_final == pytest.approx(-1.0 / (vx_final + w * y_final), rel=1e-9)
    assert abs(solution.mu0[0]) > 1e-3  # mu is not identically zero for minimum time


def test_arrival_time_spread_falls_with_alpha(sweeps):
    study, solutions = sweeps["rocket_min_time"]
    spec = study.spec
    from cdoc_cli._studies.montecarlo import draw_parameters

    draws = draw_parameters(spec, 200, 0)
    result = montecarlo(study, solutions, draws)
    summary = montecarlo_summary(study, solutions, result)
    spread = summary["tf_std"].to_numpy()
    assert np.all(np.diff(spread) < 0), spread
    assert spread[-1] < 0.6 * spread[0]
    # minimum time: the cost is the arrival time, draw by draw
    for alpha in result.alphas:
        assert np.allclose(result.J[alpha], result.t_final[alpha], rtol=0, atol=1e-14)


def test_spread_of_a_narrow_range_is_the_first_order_one():
    path = ROOT / "problems" / "rocket_min_time.yaml"
    import yaml

    data = yaml.safe_load(path.read_text())
    data["parameters"]["w"]["range"] = [0.99, 1.01]
    spec = parse_spec(data, str(path))
    spec = resolve(spec, Overrides(alpha=[0.0, 100.0], samples=400), str(path))
    study = Study(spec, str(path))
    solutions = study.sweep([0.0, 100.0])
    from cdoc_cli._studies.montecarlo import draw_parameters

    result = montecarlo(study, solutions, draw_parameters(spec, 400, 0))
    summary = montecarlo_summary(study, solutions, result)
    for row in summary.itertuples():
        assert row.J_std == pytest.approx(row.J_std_linear, rel=1e-2)


STOP_OR_NOT = ROOT / "tests" / "problems" / "stop_or_not.yaml"


def test_a_replay_stops_at_the_first_zero_to_1e_10():
    study = study_of(STOP_OR_NOT)
    solution = study.sweep([0.0])[0]
    assert solution.status == "solved" and solution.tf == pytest.approx(1.0, rel=1e-6)
    # u = 1 exactly on the solution's mesh, held past tf: x = p t reaches 1 at 1 / p
    control = ControlSignal(solution.control.pieces, np.ones_like(solution.U))
    p = np.array([[0.7, 1.3, 0.5, 1.0]])
    replay = Replayer(study.problem).run(control, p, solution.x0)
    assert np.allclose(replay.t_final, 1.0 / p[0], rtol=1e-10, atol=0)
    assert np.allclose(replay.J, 1.0 / p[0], rtol=1e-10, atol=0)  # J = t at the stop
    assert not replay.no_stop.any()


def test_a_draw_that_never_stops_is_reported_and_leaves_the_others_alone():
    study = study_of(STOP_OR_NOT)
    solution = study.sweep([0.0])[0]
    good = np.array([[0.6, 0.9, 1.2, 1.4]])
    bad = np.array([[0.25]])  # would stop at t = 4, past the upper bound 3
    mixed = replay_alpha(study.spec, OpenLoop(solution.control),
                         np.hstack([good[:, :2], bad, good[:, 2:]]), solution.x0)
    alone = replay_alpha(study.spec, OpenLoop(solution.control), good, solution.x0)
    J, status, t_final = mixed[0], mixed[4], mixed[5]
    assert list(status) == [DRAW_OK, DRAW_OK, DRAW_NO_STOP, DRAW_OK, DRAW_OK]
    assert np.isnan(J[2]) and np.isnan(t_final[2])
    assert np.allclose(np.delete(J, 2), alone[0], rtol=1e-10, atol=0)


def test_control_in_the_stop_rate_gets_a_note_at_alpha_zero():
    study = study_of(STOP_OR_NOT)
    assert any("depends on the control at tf" in note for note in study.notes)


def test_free_time_without_stop_says_what_mu_leaves_out():
    study = study_of(ROOT / "problems" / "published" / "brachistochrone.yaml")
    assert any("does not move with p" in note for note in study.notes)


def test_cli_tables_carry_tf(cli, tmp_path):
    out = tmp_path / "out"
    code, _, err = cli("montecarlo", STOP_OR_NOT, "--out", out)
    assert code == 1 and "no_stop" in err  # some draws have p < 1/3
    import pandas as pd

    sweep = pd.read_csv(out / "sweep.csv")
    assert sweep["tf"].iloc[0] == pytest.approx(1.0, rel=1e-6)
    draws = pd.read_csv(out / "montecarlo.csv")
    ok = draws["status"] == "ok"
    assert np.allclose(draws.loc[ok, "tf"], 1.0 / draws.loc[ok, "p"], rtol=1e-6)
    assert (draws.loc[~ok, "status"] == "no_stop").all()
    assert (draws.loc[~ok, "p"] < 1 / 3 + 1e-12).all() and (~ok).sum() > 0
    summary = pd.read_csv(out / "montecarlo_summary.csv")
    assert summary["draws_failed"].iloc[0] == (~ok).sum()
    assert summary["tf_mean"].iloc[0] == pytest.approx(draws.loc[ok, "tf"].mean(), rel=1e-12)
    # the censored draws are counted, and the statistic over every draw (a censored one
    # at +inf) is not below the one conditional on stopping
    row = summary.iloc[0]
    assert row["draws_no_stop"] == (~ok).sum()
    assert row["no_stop_fraction"] == pytest.approx((~ok).mean(), rel=1e-12)
    every = np.where(ok, draws["J"], np.inf)
    assert row["J_p95_all"] == np.percentile(every, 95, method="inverted_cdf")
    assert row["J_p95_all"] >= row["J_p95"] and row["J_p50_all"] >= np.median(
        draws.loc[ok, "J"])


@pytest.mark.parametrize("name", EXAMPLES)
def test_fast_replay_stops_where_the_adaptive_one_does(sweeps, name):
    from cdoc_cli._replay.fastreplay import choose_fast_replayer, probe_columns
    from cdoc_cli._studies.montecarlo import draw_parameters

    study, solutions = sweeps[name]
    draws = draw_parameters(study.spec, 60, 5)
    for solution in solutions:
        fast = choose_fast_replayer(study.problem, solution.control,
                                    probe_columns(study.problem.p0, draws), x_start=solution.x0)
        assert fast is not None
        ours = fast.run(solution.control, draws, solution.x0)
        reference = Replayer(study.problem).run(solution.control, draws, solution.x0)
        assert np.allclose(ours.t_final, reference.t_final, rtol=1e-12, atol=0)
        assert np.allclose(ours.J, reference.J, rtol=1e-11, atol=0)


def test_show_prints_the_stop_and_the_terminal_costates(cli):
    code, out, _ = cli("show", ROOT / "problems" / "rocket_soft_target.yaml")
    assert code == 0
    assert "tf free: 0.1 <= tf <= 5, guess 1" in out
    assert "stopping condition:" in out and "c = (phi_x f + phi_t + L) / sdot" in out
    assert "lambda_x(tf) =" in out and "mu_a(tf) =" in out


def test_compare_takes_only_the_methods_that_take_a_free_tf(cli, tmp_path):
    path = ROOT / "problems" / "rocket_min_time.yaml"
    code, _, err = cli("compare", path, "--methods", "costate,sensitivity-function",
                       "--out", tmp_path / "c")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "sensitivity-function does not take a free final time" in err
    assert not (tmp_path / "c").exists()


def test_batch_and_frontier_take_a_free_final_time(cli, tmp_path):
    import pandas as pd

    config = tmp_path / "batch.yaml"
    config.write_text(f"out: {tmp_path / 'b'}\njobs: 1\nplots: false\n"
                      "overrides: {samples: 20, seed: 1}\nproblems:\n"
                      f"  - {{file: {ROOT / 'problems' / 'rocket_min_time.yaml'}, "
                      "alpha: [0, 1000]}\n")
    code, _, err = cli("batch", config)
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "b" / "rocket_min_time" / "montecarlo_summary.csv")
    assert summary["tf_std"].iloc[1] < summary["tf_std"].iloc[0]
    code, _, err = cli("frontier", ROOT / "problems" / "rocket_min_time.yaml", "--out",
                       tmp_path / "f", "--points", "3")
    assert code == 0, err
    frontier = pd.read_csv(tmp_path / "f" / "frontier.csv")
    assert (frontier["status"] == "solved").all() and len(frontier) == 3


def test_a_solution_that_meets_its_stop_tangentially_is_not_solved():
    from types import SimpleNamespace

    from cdoc_cli._model.freetime import tangential_stop

    study = study_of(STOP_OR_NOT)
    solution = study.sweep([0.0])[0]
    assert tangential_stop(study.problem, solution) == ""  # crosses at rate p u = 1
    flat = SimpleNamespace(Z=solution.Z, U=np.zeros_like(solution.U), tf=solution.tf,
                           mesh=solution.mesh)  # u(tf) = 0: x' = p u = 0 at the stop
    assert "meets the stop tangentially" in tangential_stop(study.problem, flat)


def test_a_final_time_that_collapses_onto_t0_is_said_and_not_refined():
    study = study_of(ROOT / "tests" / "problems" / "collapsing_tf.yaml")
    solution = study.solve(0.0)
    assert solution.status == "tf_collapsed" and not solution.converged
    assert "collapsed onto t0" in solution.message and "time.final.lower" in solution.message
    assert solution.mesh == study.mesh  # the reference mesh, never one stretched onto ~0


def test_a_solved_path_that_reaches_its_stop_early_is_not_solved():
    from types import SimpleNamespace

    from cdoc_cli._model.freetime import early_stop

    study = study_of(STOP_OR_NOT)
    solution = study.sweep([0.0])[0]
    assert early_stop(study.problem, solution) == ""  # x = t reaches 1 at tf only
    mesh = solution.mesh

    def overshooting(t):  # x passes 1 at t = tf / 2, comes back down to 1 at tf
        tau = np.atleast_1d(t) / mesh.tf
        return np.vstack([np.where(tau < 0.75, 2 * tau, 1.5 - 2 * (tau - 0.75))])

    fake = SimpleNamespace(mesh=mesh, states_at=overshooting)
    assert "reaches the stop before tf" in early_stop(study.problem, fake)


def test_a_failed_solve_names_times_on_its_own_horizon():
    """diagnose reports where a free-time iterate is wrong in its own time, the reference
    mesh stretched onto [t0, T], not on the reference mesh [t0, guess]."""
    import re

    transcription = example("rocket_min_time").transcription
    w = transcription.initial_guess().copy()
    t0, guess = transcription.mesh.t0, transcription.mesh.tf
    w[-1] = t0 + 2 * (guess - t0)  # the guess on a horizon twice as long
    par = np.concatenate([[0.0], transcription.problem.p0])
    g = transcription.constraint_values(w, par)
    worst = int(np.argmax(np.maximum(np.maximum(transcription.lbg - g, g - transcription.ubg),
                                     0.0)))
    t_reference = transcription.constraint_labels[worst][1]
    message = transcription.diagnose(w, par)
    shown = float(re.search(r"at t = ([-0-9.e+]+)", message).group(1))
    assert shown == pytest.approx(t0 + 2 * (t_reference - t0), rel=1e-3)
    assert t_reference != pytest.approx(t0, abs=1e-9)  # a time that the stretch moves
