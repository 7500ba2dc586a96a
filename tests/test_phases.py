"""Multi-phase problems (issue 35, docs/phases.md): the joined NLP, C-DOC across the joins
and replays through them, against references that do not come from the joined NLP: the
same problem as one phase, central differences of replays, a hand-written scipy replay
through the jump."""

import numpy as np
import pytest
from conftest import PROBLEMS, TEST_PROBLEMS, costate_errors

import cdoc_cli as cdoc
from cdoc_cli._model.phases import parse_phased
from cdoc_cli._model.yamlfile import read_yaml
from cdoc_cli._numerics.mesh import Mesh
from cdoc_cli._studies.phased import PhasedStudy
from cdoc_cli.errors import InputError


def phased(path, **changes) -> PhasedStudy:
    data = read_yaml(path)
    for key, value in changes.items():
        data.setdefault(key, {}).update(value)
    return PhasedStudy(parse_phased(data, str(path)))


@pytest.fixture(scope="module")
def two_stage():
    study = phased(PROBLEMS / "two_stage_ascent.yaml")
    return study, study.sweep([0.0, 1.0])


def test_a_problem_split_in_two_is_the_same_problem():
    # Zermelo split at t = 0.5, on the breakpoints of the single phase's 10 segments: the
    # joined NLP is the single one with the join's state doubled, so the same optimum
    study = phased(TEST_PROBLEMS / "zermelo_two_phases.yaml",
                   transcription={"refine": False}, solver={"tol": 1e-12})
    split = study.sweep([0.0, 1.0])
    data = read_yaml(PROBLEMS / "zermelo.yaml")
    data["solver"] = {"tol": 1e-12}
    single = cdoc.load(data, alpha=[0.0, 1.0], segments=10, refine=False)
    whole = single.study.sweep([0.0, 1.0])
    for two, one in zip(split, whole):
        assert [p.mesh.segments for p in two.phases] == [5, 5]
        assert two.J == pytest.approx(one.J, abs=1e-10)
        assert two.mu0 == pytest.approx(one.Z[single.study.augmented.mu_rows, 0], abs=1e-9)
        x_join = two.phases[0].Z[:2, -1]
        assert x_join == pytest.approx(one.states_at(0.5)[:2, 0], abs=1e-9)
        assert two.phases[1].Z[:2, 0] == pytest.approx(x_join, abs=1e-12)


def test_refined_phase_by_phase_a_split_problem_keeps_its_numbers():
    study = phased(TEST_PROBLEMS / "zermelo_two_phases.yaml")
    split = study.sweep([0.0, 1.0])
    whole = cdoc.load(PROBLEMS / "zermelo.yaml", alpha=[0.0, 1.0], segments=10).sweep()
    for two, one in zip(split, whole.solutions):
        assert two.status == one.status == "solved"
        assert two.J == pytest.approx(one.J, abs=1e-8)
        assert two.mu0 == pytest.approx(one.mu0, abs=1e-8)


def test_mu0_through_a_parameter_dependent_jump_is_dj_dp_of_the_replays(two_stage):
    study, solutions = two_stage
    for solution in solutions:
        assert solution.status == "solved", solution.message
        # central differences of the replay through both stages and the drop of d
        assert solution.mu0 == pytest.approx(study.replayed_gradient(solution), rel=1e-7)
    nominal, desensitized = solutions
    # the penalty buys a smaller sensitivity for a higher (worse) cost
    assert np.all(np.abs(desensitized.mu0) < 0.2 * np.abs(nominal.mu0))
    assert desensitized.J > nominal.J


def test_the_two_stage_optimum_is_the_one_phase_formulation(two_stage):
    # the same problem as one phase (step functions, the dropped mass kept in M): its
    # mu(t0) comes through the dynamics, the phased one through the jump's adjoint
    _, (nominal, _) = two_stage
    one = cdoc.load(TEST_PROBLEMS / "two_stage_single.yaml", refine=False).study
    solution = one.on_mesh(Mesh(np.linspace(0.0, 2.0, 41), 6)).sweep([0.0])[0]
    assert solution.solved
    assert nominal.J == pytest.approx(solution.J, abs=1e-8)
    assert nominal.mu0 == pytest.approx(solution.mu0, rel=1e-7)


def test_the_costates_are_the_gradients_of_the_cost_to_go_in_every_phase(two_stage):
    # lambda_s(t) and mu_q(t) against central differences of the replay from t, on both
    # sides of the join (Theorem 1 through the jump)
    study, solutions = two_stage
    for t in (0.3, 0.999, 1.001, 1.7):
        for solved, replayed in costate_errors(study, solutions[1], t, 0 if t < 1.0 else 1):
            assert solved == pytest.approx(replayed, rel=2e-5, abs=1e-7)


def test_a_draw_replays_through_the_drop_as_a_hand_written_replay_does(two_stage):
    from scipy.integrate import solve_ivp

    study, solutions = two_stage
    solution = solutions[1]
    draws = np.array([[0.93, 1.0, 1.08], [0.26, 0.3, 0.34]])
    J, x_final, failed = study.replay(solution, draws)
    assert not failed.any()
    for j, (c2, d) in enumerate(draws.T):
        boost, sustain = solution.phases

        def rhs(t, y, c, phase):
            u = phase.control(np.array([t]))[0, 0]
            h, v, m, _ = y
            return [v, c * u / m - 0.5, -0.05 * u, 0.5 * u * u]

        y = [0.0, 0.0, 1.0, 0.0]
        for phase, c in ((boost, 1.2), (sustain, c2)):
            edges = phase.mesh.boundaries
            for a, b in zip(edges[:-1], edges[1:]):
                y = solve_ivp(rhs, (a, b), y, args=(c, phase), method="DOP853", rtol=1e-12,
                              atol=1e-13).y[:, -1]
            if phase is boost:
                y[2] -= d  # the drop
        assert J[j] == pytest.approx(-y[0] + y[3], abs=1e-9)
        assert x_final[:, j] == pytest.approx(y[:3], abs=1e-9)


@pytest.mark.parametrize("change, path", [
    ({"phases": [{"time": {"final": 0.5}, "speed": 1}, {"time": {"final": 1.0}}]},
     "phases[0].speed"),
    ({"links": [{"jump": {"x3": "x1"}}]}, "links[0].jump.x3"),
    ({"links": [{"jump": {"x1": "x1 + q"}}]}, "links[0].jump.x1"),
    ({"desensitize": {"method": "sensitivity-matrix", "alpha": [0]}}, "desensitize.method"),
])
def test_what_phases_cannot_do_yet_is_refused_in_one_line(change, path):
    data = read_yaml(TEST_PROBLEMS / "zermelo_two_phases.yaml")
    data.update(change)
    with pytest.raises(InputError) as raised:
        PhasedStudy(parse_phased(data, "two.yaml"))
    assert raised.value.path == path


def test_show_prints_each_phase_and_each_joins_conditions(cli):
    code, out, _ = cli("show", PROBLEMS / "two_stage_ascent.yaml")
    assert code == 0
    assert "== phase 1: boost ==" in out and "== phase 2: sustain ==" in out
    assert "join 1 at t = 1 (boost -> sustain):" in out
    assert "m+ = m - d (jump)" in out and "h+ = h- (continuous)" in out
    assert "mu_d- = mu_d+ - lambda_m+" in out  # g_p' lambda+: the drop's adjoint
    assert "at its end: the conditions of join 1 below" in out
    # the boost phase alone has no terminal cost, but the mission's J reads h(tf)
    assert "J reads neither" not in out
    code, out, _ = cli("show", TEST_PROBLEMS / "min_time_free_join.yaml")
    assert code == 0 and "J reads neither" in out  # J = tf sees p in no phase


def test_montecarlo_of_a_phased_file_writes_its_tables(cli, tmp_path):
    import pandas as pd

    code, out, err = cli("montecarlo", PROBLEMS / "two_stage_ascent.yaml", "--samples", 400,
                         "--out", tmp_path / "out", "--no-plots")
    assert code == 0, err
    sweep = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert list(sweep["status"]) == ["solved", "solved"]
    assert list(sweep["t_boost_sustain"]) == [1.0, 1.0]
    assert list(sweep["duration_sustain"]) == [1.0, 1.0]
    trajectory = pd.read_csv(tmp_path / "out" / "trajectory.csv")
    assert set(trajectory["phase"]) == {"boost", "sustain"}
    at_join = trajectory[(trajectory["alpha"] == 0) & (trajectory["t"] == 1.0)]
    before, after = at_join["m"].to_numpy()  # the drop of d = 0.3 at the join
    assert before - after == pytest.approx(0.3, abs=1e-12)
    summary = pd.read_csv(tmp_path / "out" / "montecarlo_summary.csv").set_index("alpha")
    assert summary.loc[1.0, "J_std"] < summary.loc[0.0, "J_std"] / 5  # desensitized
    # small spreads: the first-order spread from mu(t0) is the Monte-Carlo one
    assert summary["J_std_linear"].to_numpy() == pytest.approx(
        summary["J_std"].to_numpy(), rel=0.1)
    draws = pd.read_csv(tmp_path / "out" / "montecarlo.csv")
    assert len(draws) == 800 and set(draws["status"]) == {"ok"}


def test_commands_that_do_not_take_phases_say_so(cli):
    code, _, err = cli("check", PROBLEMS / "two_stage_ascent.yaml")
    assert code == 2 and "phases: this command does not take multi-phase problems" in err
    assert "Traceback" not in err


def test_an_error_inside_a_phase_names_the_phase(cli, tmp_path):
    text = (PROBLEMS / "two_stage_ascent.yaml").read_text().replace(
        "v: c2*u/m - g, m: -k*u}", "v: c2*u/mass - g, m: -k*u}")
    (tmp_path / "bad.yaml").write_text(text)
    code, _, err = cli("show", tmp_path / "bad.yaml")
    assert code == 2 and "phases[1].dynamics.v" in err and "mass" in err


def test_a_bound_arc_across_the_join_reaches_the_published_optimum():
    # Bryson-Denham split inside its arc x = 1/9 on [1/3, 2/3]: J* = 4 (Bryson and Ho 1975,
    # section 3.11), the join's state on the bound on both sides, checked on degree + 2
    study = phased(TEST_PROBLEMS / "bryson_denham_two_phases.yaml")
    (solution,) = study.sweep([0.0])
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(4.0, rel=1e-6)
    first, second = solution.phases
    # on the bound to what IPOPT's barrier leaves at 1e-6 (the single phase: 9.4e-6)
    assert first.Z[0, -1] == pytest.approx(1 / 9, abs=1e-5)
    assert second.Z[0, 0] == pytest.approx(first.Z[0, -1], abs=1e-12)
    whole = cdoc.load(PROBLEMS / "published" / "bryson_denham.yaml", alpha=[0.0]).sweep()
    assert solution.J == pytest.approx(whole.solutions[0].J, rel=2e-6)
    touches = [study.studies[k].nlps.of(p).touches_an_inequality(p)
               for k, p in enumerate(solution.phases)]
    assert touches == [True, True]  # so the degree + 2 check was made on both


def test_the_last_phase_may_end_at_a_free_final_time():
    # minimum time rest to rest over 1 with |u| <= 1: tf = 2 (Bryson and Ho, section 7.2),
    # the first phase ending at t = 0.5, before the switch at t = 1
    study = phased(TEST_PROBLEMS / "min_time_two_phases.yaml")
    (solution,) = study.sweep([0.0])
    assert solution.status == "solved", solution.message
    assert solution.tf == pytest.approx(2.0, rel=1e-6) and solution.J == solution.tf
    assert solution.joins == [0.5]
    switch = solution.phases[1]
    assert switch.control(np.array([0.9]))[0, 0] == pytest.approx(1.0, abs=1e-5)
    assert switch.control(np.array([1.1]))[0, 0] == pytest.approx(-1.0, abs=1e-5)


def test_an_alpha_out_of_budget_is_recorded_and_the_sweep_goes_on(cli, tmp_path):
    import pandas as pd

    code, _, err = cli("sweep", PROBLEMS / "two_stage_ascent.yaml", "--max-seconds", 0.001,
                       "--out", tmp_path / "out", "--no-plots")
    assert code == 1 and "2 of 2 alpha not solved" in err
    sweep = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert list(sweep["status"]) == ["time_limit", "time_limit"]
    assert sweep["message"].str.contains("transcription.max_seconds").all()


def test_a_free_join_lands_on_the_switch():
    # accelerate-only then brake-only phases with a free join: the minimum-time optimum,
    # tf = 2 with the switch at t = 1, as the single phase finds it
    study = phased(TEST_PROBLEMS / "min_time_free_join.yaml")
    (solution,) = study.sweep([0.0])
    assert solution.status == "solved", solution.message
    assert solution.joins[0] == pytest.approx(1.0, rel=1e-6)
    assert solution.tf == pytest.approx(2.0, rel=1e-6)
    assert solution.phases[1].mesh.t0 == solution.joins[0]  # phase 2 starts there
    shown = cdoc.load(TEST_PROBLEMS / "min_time_free_join.yaml").describe()
    assert "join 1 at a free time (guess 0.7; brake starts when accelerate ends)" in shown
    assert "t0 free (the join before): 0.1 <= t0 <= 5" in shown
    single = cdoc.load(PROBLEMS / "published" / "min_time_double_integrator.yaml",
                       alpha=[0.0]).sweep().solutions[0]
    assert solution.J == pytest.approx(single.J, rel=2e-6)


def test_a_free_staging_time_is_the_best_fixed_one():
    # the two-stage ascent with the staging time free in [0.2, 1.8], desensitized: the
    # join is interior (t = 1.733); solved again with the join fixed there, and on either
    # side of it, the objective J_s = J + alpha J_c is the same there and higher on both
    # sides; mu(t0) is dJ/dp of the replays with the join held where it was solved
    data = read_yaml(PROBLEMS / "two_stage_ascent.yaml")
    data["phases"][0]["time"] = {"final": {"guess": 1.0, "lower": 0.2, "upper": 1.8}}
    study = PhasedStudy(parse_phased(data, "free staging"))
    (solution,) = study.sweep([1.0])
    assert solution.status == "solved", solution.message
    join = solution.joins[0]
    assert 1.6 < join < 1.8
    assert solution.mu0 == pytest.approx(study.replayed_gradient(solution), rel=1e-7)

    def fixed_at(t):
        data["phases"][0]["time"] = {"final": t}
        return PhasedStudy(parse_phased(data, "fixed staging")).sweep([1.0])[0]

    there = fixed_at(join)
    assert there.J == pytest.approx(solution.J, abs=1e-8)
    assert there.mu0 == pytest.approx(solution.mu0, rel=1e-7)
    step = 0.005
    before, after = fixed_at(join - step).J_s, fixed_at(join + step).J_s
    assert before > solution.J_s and after > solution.J_s
    # dJ_s/d(join) = 0 at the free optimum: the central difference is its O(step^2) error
    curvature = (before + after - 2 * there.J_s) / step**2
    assert abs(after - before) / (2 * step) < 0.1 * curvature * step


def test_one_problem_written_as_one_phase_is_the_problem():
    data = read_yaml(PROBLEMS / "zermelo.yaml")
    final = data["time"]["final"]
    data["time"] = {"initial": 0.0}
    data.pop("feedback")
    data["phases"] = [{"name": "whole", "time": {"final": final}}]
    one = cdoc.load(data, alpha=[0.0, 100.0], segments=10).sweep()
    whole = cdoc.load(PROBLEMS / "zermelo.yaml", alpha=[0.0, 100.0], segments=10).sweep()
    for phased_solution, solution in zip(one, whole.solutions):
        assert phased_solution.status == solution.status == "solved"
        assert phased_solution.phases[0].mesh == solution.mesh
        assert phased_solution.J == pytest.approx(solution.J, abs=1e-12)
        assert phased_solution.mu0 == pytest.approx(solution.mu0, abs=1e-12)


def free_join(path, tolerance: float, alphas=(0.0, 1.0)) -> cdoc.PhasedProblem:
    """The two-phase file with its join at a free time in [0.4, 0.6] (guess 0.5)."""
    data = read_yaml(path)
    data["phases"][0]["time"]["final"] = {"guess": 0.5, "lower": 0.4, "upper": 0.6}
    return cdoc.load(data, alpha=list(alphas), tolerance=tolerance)


def test_a_split_at_a_free_join_is_the_single_phase_with_its_draws():
    # any join time gives Zermelo's optimum: the free join lands where IPOPT leaves it
    two = free_join(TEST_PROBLEMS / "zermelo_two_phases.yaml", 1e-9)
    split = two.sweep()
    one = cdoc.load(PROBLEMS / "zermelo.yaml", alpha=[0.0, 1.0], tolerance=1e-9)
    whole = one.sweep()
    for a, b in zip(split, whole.solutions):
        assert a.status == b.status == "solved", a.message
        assert 0.4 < a.joins[0] < 0.6
        assert a.J == pytest.approx(b.J, abs=1e-8)
        assert a.mu0 == pytest.approx(b.mu0, abs=1e-8)
    table, summary = two.montecarlo(split, samples=40, seed=3)
    single = one.montecarlo(whole, samples=40, seed=3)
    # the single phase's columns, and which phase a censored draw stopped in
    assert [c for c in table.columns if c != "failed_phase"] == list(single.table.columns)
    assert table["J"].to_numpy() == pytest.approx(single.table["J"].to_numpy(), abs=1e-8)
    assert table["x1_final"].to_numpy() == pytest.approx(
        single.table["x1_final"].to_numpy(), abs=1e-8)
    assert set(table["status"]) == {"ok"} and set(table["failed_phase"]) == {""}
    shared = [c for c in single.summary.columns if c not in ("replay",)]
    assert set(shared) <= set(summary.columns)
    assert summary["J_std"].to_numpy() == pytest.approx(single.summary["J_std"].to_numpy(),
                                                        abs=1e-8)
    assert list(summary["draws_failed_out"]) == list(summary["draws_failed_back"]) == [0, 0]


def test_a_switch_inside_a_phase_moves_onto_a_free_junction_of_that_phase():
    # minimum time rest to rest (tf = 2, the switch at t = 1 inside the second phase)
    problem = cdoc.load(TEST_PROBLEMS / "min_time_two_phases.yaml", tolerance=1e-8)
    solution = problem.solve(0.0)
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(2.0, abs=2e-8)
    boost, rest = solution.phases
    assert not boost.mesh.free and len(rest.mesh.free) == 1
    assert rest.mesh.boundaries[rest.mesh.free[0]] == pytest.approx(1.0, abs=1e-7)
    assert rest.mesh.points == 80  # no h-refinement around the switch


def test_a_bound_arc_across_a_free_join_is_the_single_phase():
    # Bryson-Denham's arc x = 1/9 on [1/3, 2/3] across a free join. IPOPT's duality gap
    # at the arc's bounds leaves J 3.4e-7 below the NLP's optimum until the joined NLP is
    # tightened as one phase is: then both reach J* = 4 (Bryson and Ho 1975, section 3.11)
    # to 1e-8 relative, and the draws are the single phase's
    two = free_join(TEST_PROBLEMS / "bryson_denham_two_phases.yaml", 1e-8, alphas=[0.0])
    (solution,) = two.sweep()
    one = cdoc.load(PROBLEMS / "published" / "bryson_denham.yaml", alpha=[0.0],
                    tolerance=1e-8)
    whole = one.sweep()
    (single,) = whole.solutions
    assert solution.status == single.status == "solved", solution.message
    assert 0.4 < solution.joins[0] < 0.6
    for J in (solution.J, single.J):
        assert J == pytest.approx(4.0, rel=1e-8)
    assert solution.J == pytest.approx(single.J, rel=1e-8)
    assert solution.mu0 == pytest.approx(single.mu0, abs=1e-8)
    table, _ = two.montecarlo([solution], samples=20, seed=0)
    draws = one.montecarlo(whole, samples=20, seed=0)
    assert table["J"].to_numpy() == pytest.approx(draws.table["J"].to_numpy(), rel=1e-7)


@pytest.mark.parametrize("alpha", [0.0, 1.0, 10.0])
def test_a_desensitized_jump_reaches_its_closed_form_optimum(alpha):
    # tests/problems/jump_lq_two_phases.yaml: d enters only the jump x+ = x - d, so
    # mu_d = -q x(2) lives before the join only; the desensitized problem is LQ with the
    # terminal weight Q = q + 2 alpha q^2 (the file's comment derives it)
    q, d = 2.0, 0.3
    Q = q + 2 * alpha * q**2
    x_final = (1.0 - d) / (1.0 + 2 * Q)
    problem = cdoc.load(TEST_PROBLEMS / "jump_lq_two_phases.yaml", alpha=[alpha])
    (solution,) = problem.sweep()
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx((Q**2 + q / 2) * x_final**2, rel=1e-9)
    assert solution.mu0 == pytest.approx([-q * x_final], rel=1e-9)
    assert solution.J_s == pytest.approx(solution.J + alpha * (q * x_final) ** 2, rel=1e-9)
    first, second = solution.phases
    assert first.U[0] == pytest.approx(-Q * x_final, abs=1e-9)
    assert second.U[0] == pytest.approx(-Q * x_final, abs=1e-9)


def test_a_duration_bound_holds_a_phase_with_a_free_start_and_end():
    # minimum time rest to rest over 1 (tests/problems/min_time_free_join.yaml), the
    # braking phase at most 0.8 long: accelerate to v = 0.8 (0.8, x = 0.32), coast 0.36 at
    # 0.8 (0.45), brake 0.8: tf = 2.05 (without the bound the join is at 1, tf = 2)
    data = read_yaml(TEST_PROBLEMS / "min_time_free_join.yaml")
    data["phases"][1]["time"]["duration"] = {"upper": 0.8}
    (solution,) = cdoc.load(data, tolerance=1e-8).sweep()
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(2.05, abs=2e-8)
    assert solution.joins[0] == pytest.approx(1.25, abs=1e-7)
    brake = solution.phases[1]
    assert brake.tf - brake.mesh.t0 == pytest.approx(0.8, abs=2e-8)


def test_a_duration_of_a_phase_with_both_ends_fixed_is_refused():
    data = read_yaml(TEST_PROBLEMS / "zermelo_two_phases.yaml")
    data["phases"][0]["time"]["duration"] = {"upper": 0.4}
    with pytest.raises(InputError) as raised:
        cdoc.load(data)
    assert raised.value.path == "phases[0].time.duration"


def test_a_batch_runs_a_phased_problem_beside_a_single_phase_one(cli, tmp_path):
    import pandas as pd

    config = tmp_path / "mixed.yaml"
    config.write_text(f"out: {tmp_path / 'out'}\nplots: false\noverrides: {{samples: 20}}\n"
                      f"problems:\n  - file: {PROBLEMS / 'two_stage_ascent.yaml'}\n"
                      f"  - {{file: {PROBLEMS / 'zermelo.yaml'}, alpha: [0], segments: 10}}\n")
    code, out, err = cli("batch", config)
    assert code == 0, err
    summary = pd.read_csv(tmp_path / "out" / "batch_summary.csv")
    assert list(summary["problem"]) == ["two_stage_ascent"] * 2 + ["zermelo"]
    phased = pd.read_csv(tmp_path / "out" / "two_stage_ascent" / "montecarlo_summary.csv")
    assert summary["J_std"].iloc[:2].to_numpy() == pytest.approx(phased["J_std"].to_numpy(),
                                                                 rel=1e-12)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## two\\_stage\\_ascent" in report and "t_boost_sustain" in report.replace("\\", "")
    assert "two_stage_ascent: sweep (2 phases)" in out
