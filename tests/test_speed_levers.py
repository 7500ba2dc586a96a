"""The speed levers of issue 25 change the time a study takes, not its answers: MUMPS's
ordering on large NLPs, mesh sequencing of a first solve, the Monte-Carlo replay with the
draw-independent terms folded, and figures drawn in worker processes. Each is checked
against the slower way it replaces and against a reference from outside cdoc."""

import numpy as np
import pytest
import yaml
from conftest import ROOT, riccati_cost, study, sweep
from test_optima import zermelo_analytic_x1

from cdoc_cli._numerics.mesh import Mesh
from cdoc_cli._numerics.nlp_policy import QAMD_ORDER, QAMD_VARIABLES, SolverOptions, ipopt_settings
from cdoc_cli._numerics.sequencing import SEQUENCE_FROM, coarser, first_solve
from cdoc_cli._outputs import figures as figure_workers
from cdoc_cli._outputs.figures import Figures, Under
from cdoc_cli._outputs.plots import plot_study
from cdoc_cli._replay.fastreplay import FOLD_FROM, FastReplayer
from cdoc_cli._studies.montecarlo import draw_parameters

# -- MUMPS's ordering ------------------------------------------------------------------


def test_large_nlps_get_qamd_small_ones_the_automatic_ordering_and_the_file_wins():
    small, _ = ipopt_settings(SolverOptions(), QAMD_VARIABLES - 1)
    large, _ = ipopt_settings(SolverOptions(), QAMD_VARIABLES)
    chosen, _ = ipopt_settings(SolverOptions(ipopt={"mumps_pivot_order": 2}), 10**6)
    assert "ipopt.mumps_pivot_order" not in small
    assert large["ipopt.mumps_pivot_order"] == QAMD_ORDER
    assert chosen["ipopt.mumps_pivot_order"] == 2


def test_a_large_lqr_solved_with_qamd_gives_the_riccati_optimum():
    s = study("lqr_b", segments=200)
    assert s.transcription.policy.variable_count >= QAMD_VARIABLES  # so QAMD factors it
    solution = s.transcription.solve(0.0)
    assert solution.status == "solved"
    assert solution.J == pytest.approx(riccati_cost(-1.0, 1.0), abs=1e-9)


# -- mesh sequencing -------------------------------------------------------------------


def test_a_coarser_mesh_keeps_every_fourth_breakpoint_and_the_highest_degree():
    mesh = Mesh(np.linspace(0.0, 2.0, 83), np.arange(82) % 5 + 2)
    coarse = coarser(mesh)
    assert coarse is not None
    assert np.array_equal(coarse.boundaries, mesh.boundaries[[*range(0, 82, 4), 82]])
    assert coarse.degrees[0] == 5 and coarse.degrees[-1] == max(mesh.degrees[80:82])
    assert coarser(Mesh(np.linspace(0.0, 1.0, SEQUENCE_FROM), 4)) is None  # too small
    assert coarser(Mesh(np.linspace(0.0, 1.0, 101), 4, free=(50,))) is None


def test_a_sequenced_first_solve_reaches_the_linear_tangent_optimum_in_fewer_iterations():
    s = study("zermelo", segments=120, degree=3)
    cold = s.transcription.solve(0.0)
    sequenced = first_solve(s.nlps, 0.0)
    assert sequenced.status == cold.status == "solved"
    assert sequenced.iterations < cold.iterations
    # from the coarse optimum IPOPT stops with its barrier at about tol: within the
    # default tolerance 1e-6 of x1(tf) of the closed-form law, as the cold solve is
    assert -sequenced.J == pytest.approx(zermelo_analytic_x1(), rel=1e-7)
    assert -cold.J == pytest.approx(zermelo_analytic_x1(), rel=1e-7)


def test_a_sequenced_lqr_solve_gives_the_riccati_optimum():
    s = study("lqr_a_unstable", segments=100)
    solution = s.solve(0.0)
    assert solution.status == "solved"
    assert solution.J == pytest.approx(riccati_cost(0.1, 1.0), abs=1e-8)


# -- the folded Monte-Carlo replay -----------------------------------------------------


@pytest.mark.parametrize("name", ["zermelo", "lqr_a_stable"])
def test_the_folded_replay_gives_the_graphs_bits(name):
    s = study(name)
    solution = sweep(name)[-1]
    draws = draw_parameters(s.spec, FOLD_FROM, 5)
    fast = FastReplayer(s.problem, solution.control.pieces, 1)
    folded = fast.run(solution.control, draws)
    whole = fast.function.map(draws.shape[1])(solution.control.values.ravel(order="F"),
                                              draws, s.problem.x0)
    assert np.array_equal(folded.J, np.asarray(whole[0]).ravel())
    assert np.array_equal(folded.x_final, np.asarray(whole[1]))
    graph, specialised = fast.function.n_instructions(), fast._folded(
        solution.control, s.problem.x0).n_instructions()
    assert specialised < 0.75 * graph  # the control's terms are gone from the per-draw work


def _zermelo_replay_to_compile():
    """A Zermelo control's fast replay on 300 draws, before compiling: (study, solution,
    draws, the replayer, its interpreted replay)."""
    s = study("zermelo")
    solution = sweep("zermelo")[1]
    draws = draw_parameters(s.spec, 300, 6)
    fast = FastReplayer(s.problem, solution.control.pieces, 1)
    return s, solution, draws, fast, fast.run(solution.control, draws)


def test_the_compiled_folded_replay_gives_the_interpreted_bits(tmp_path):
    from cdoc_cli._replay.compiled import compiler

    if compiler() is None:
        pytest.skip("no C compiler")
    s, solution, draws, fast, interpreted = _zermelo_replay_to_compile()
    assert fast.compile(tmp_path, None, solution.control) == ""
    assert fast.label.endswith("compiled")
    assert np.array_equal(fast.run(solution.control, draws).J, interpreted.J)
    other = sweep("zermelo")[0]  # another control: not the compiled one's
    assert np.array_equal(fast.run(other.control, draws).J,
                          FastReplayer(s.problem, other.control.pieces, 1).run(
                              other.control, draws).J)


def test_a_folded_c_too_large_gives_way_to_the_per_segment_c(tmp_path, monkeypatch):
    from cdoc_cli._replay import fastreplay
    from cdoc_cli._replay.compiled import compiler

    if compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setattr(fastreplay, "FOLDED_MAX_SOURCE", 1000)  # even with `always`
    _, solution, draws, fast, interpreted = _zermelo_replay_to_compile()
    assert fast.compile(tmp_path, None, solution.control) == ""
    assert fast.compiled  # the per-segment C, the one a large problem compiles
    assert np.array_equal(fast.run(solution.control, draws).J, interpreted.J)


# -- figures in worker processes -------------------------------------------------------


def _zermelo_tables():
    import pandas as pd

    from cdoc_cli._studies.tables import trajectory_frame

    s = study("zermelo")
    frame = trajectory_frame(s, list(sweep("zermelo"))).to_frame()
    assert isinstance(frame, pd.DataFrame)
    return s.problem, frame


def test_figures_drawn_in_workers_are_the_bytes_drawn_here(tmp_path):
    problem, frame = _zermelo_tables()
    args = (problem.title, problem.states, problem.controls, problem.parameters, frame)
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    serial = Figures(parallel=False)
    serial.draw(plot_study, Under(here), *args)
    parallel = Figures(parallel=True)
    parallel.draw(plot_study, Under(there), *args)
    written = parallel.wait()
    assert [p.name for p in written] == [p.name for p in serial.wait()]
    assert {p.name for p in written} >= {"trajectories.png", "mu2.png", "summary.png"}
    for path in written:
        assert path.parent == there
        assert path.read_bytes() == (here / path.name).read_bytes()


def test_a_broken_figure_pool_draws_the_figures_here(tmp_path, monkeypatch):
    from concurrent.futures.process import BrokenProcessPool

    class Broken:
        def shutdown(self, wait, cancel_futures):
            assert cancel_futures

    class Failed:
        def result(self):
            raise BrokenProcessPool("a worker died")

    problem, frame = _zermelo_tables()
    figures = Figures(parallel=False)
    figures._pending.append((Failed(), plot_study, (Under(tmp_path), problem.title,
                                                     problem.states, problem.controls,
                                                     problem.parameters, frame)))
    monkeypatch.setattr(figure_workers, "_pool", Broken())
    written = figures.wait()
    assert (tmp_path / "mu2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert tmp_path / "mu2.png" in written
    assert figure_workers._pool is None  # dropped: the next study starts a new one


def test_run_yaml_records_the_speed_levers(cli, tmp_path):
    code, _, err = cli("sweep", ROOT / "problems" / "zermelo.yaml", "--alpha", "0",
                       "--no-plots", "--out", tmp_path / "o")
    assert code == 0, err
    levers = yaml.safe_load((tmp_path / "o" / "run.yaml").read_text())["levers"]
    assert levers["mumps_pivot_order"] == {"from_variables": QAMD_VARIABLES,
                                           "order": QAMD_ORDER, "below": "automatic"}
    assert levers["mesh_sequencing"]["from_segments"] == SEQUENCE_FROM


# -- Monte-Carlo workers only for work that pays for them ------------------------------


def test_a_small_monte_carlo_runs_here_whatever_jobs_says(monkeypatch):
    from cdoc_cli._studies import montecarlo as mc

    s = study("lqr_a_stable")
    solutions = list(sweep("lqr_a_stable"))
    draws = draw_parameters(s.spec, mc.POOL_FROM_DRAWS // len(solutions) - 1, 9)
    here = mc.montecarlo(s, solutions, draws, jobs=1)

    def no_pool(*args):
        raise AssertionError("workers started for a small Monte-Carlo")

    monkeypatch.setattr(mc, "_parallel", no_pool)
    two = mc.montecarlo(s, solutions, draws, jobs=2)
    for alpha in here.alphas:
        assert np.array_equal(two.J[alpha], here.J[alpha])
    big = draw_parameters(s.spec, mc.POOL_FROM_DRAWS // len(solutions) + 1, 9)
    with pytest.raises(AssertionError, match="workers started"):
        mc.montecarlo(s, solutions, big, jobs=2)
