"""The fast Monte-Carlo replay against the adaptive one, and its fall-back."""

import numpy as np
import pytest
import yaml
from conftest import PAPER, study, sweep

from cdoc_cli._replay.fastreplay import FastReplayer, choose_fast_replayer, probe_columns
from cdoc_cli._replay.simulate import Replayer
from cdoc_cli._studies.montecarlo import draw_parameters, montecarlo
from cdoc_cli._studies.study import Study


@pytest.mark.parametrize("name", PAPER)
def test_fast_replay_agrees_with_adaptive_replay(name):
    s = study(name)
    draws = draw_parameters(s.spec, 30, 11)
    adaptive = Replayer(s.problem)
    for solution in sweep(name):
        fast = choose_fast_replayer(s.problem, solution.control,
                                    probe_columns(s.problem.p0, draws))
        assert fast is not None
        replay = fast.run(solution.control, draws)
        J, x_final = replay.J, replay.x_final
        reference = adaptive.run(solution.control, draws)
        scale = np.maximum(1.0, np.abs(reference.J))
        assert np.all(np.abs(J - reference.J) <= 1e-9 * scale), (name, solution.alpha)
        assert x_final == pytest.approx(reference.x_final, rel=1e-8, abs=1e-9)


def laid(s):
    """The pieces of the controls solved on the study's mesh."""
    return s.transcription.layout.pieces


def test_the_order_of_the_fast_replay_is_twelve():
    # Halving the step divides the error by about 2^12 while it is above round-off.
    s = study("lqr_a_stable")
    solution = sweep("lqr_a_stable")[1]
    P = s.problem.p0.reshape(-1, 1) * np.array([[0.8, 1.2]])
    reference = Replayer(s.problem).run(solution.control, P).J
    errors = [np.max(np.abs(FastReplayer(s.problem, laid(s), k).run(solution.control, P).J
                            - reference)) for k in (1, 2)]
    assert errors[0] > 1e-9
    assert 2**10 < errors[0] / errors[1] < 2**14


def test_every_alpha_on_one_mesh_replays_with_one_graph():
    # The replay graph takes the control as an input: built once per problem, mesh, step
    # count and law, and shared by every alpha's replayer, with the numbers of a graph
    # built afresh.
    import casadi as cs

    from cdoc_cli._numerics.control_law import Clipped, as_law
    from cdoc_cli._replay.fastreplay import _build

    s = study("zermelo")
    first, second = sweep("zermelo")[:2]
    graphs = [FastReplayer(s.problem, laid(s), 1, as_law(solution.control)).function
              for solution in (first, second)]
    assert graphs[0] is graphs[1]
    assert FastReplayer(s.problem, laid(s), 2).function is not graphs[0]
    assert FastReplayer(s.problem, laid(s), 1).calls is not graphs[0]  # MX, not SX
    clipped = Clipped(second.control, [-1.0], [1.0])
    assert FastReplayer(s.problem, laid(s), 1, clipped).function is not graphs[0]
    P = s.problem.p0.reshape(-1, 1) * np.array([[0.9, 1.1]])
    U = cs.DM(second.control.values.ravel(order="F"))
    x0 = cs.DM(s.problem.x0)
    fresh = _build(s.problem, laid(s), 1, as_law(second.control))
    for shared, built in zip(graphs[1].map(2)(U, P, x0), fresh.map(2)(U, P, x0)):
        assert np.array_equal(np.asarray(shared), np.asarray(built))


def test_chunks_of_one_size_replay_with_one_map():
    # A Monte-Carlo call replays equal chunks: the folded replay's map over a chunk is
    # built once, and a new control or chunk size gets its own, with the same numbers.
    from cdoc_cli._replay.fastreplay import FOLD_FROM

    s = study("zermelo")
    first, second = sweep("zermelo")[:2]
    fast = FastReplayer(s.problem, laid(s), 2)
    draws = draw_parameters(s.spec, 2 * FOLD_FROM, 5)
    chunks = [draws[:, :FOLD_FROM], draws[:, FOLD_FROM:]]
    J = np.concatenate([fast.run(first.control, chunk).J for chunk in chunks])
    (folded, mapped), = fast._mapped._maps.values()
    assert fast.run(first.control, chunks[1]).J == pytest.approx(J[FOLD_FROM:], rel=0, abs=0)
    assert fast._mapped._maps[FOLD_FROM][1] is mapped
    fast.run(second.control, chunks[0])
    assert fast._mapped._maps[FOLD_FROM][1] is not mapped  # another control: another map
    assert np.array_equal(FastReplayer(s.problem, laid(s), 2).run(first.control, draws).J, J)


def test_the_folded_replay_on_numpy_columns_gives_the_bits_of_a_call():
    # The folded replay runs through a FunctionBuffer on numpy arrays: the numbers of a
    # call on DMs; a function with a sparse output is called as usual.
    import casadi as cs

    from cdoc_cli._numerics.control_law import as_law
    from cdoc_cli._replay.fastreplay import _on_columns

    s = study("zermelo")
    solution = sweep("zermelo")[1]
    draws = draw_parameters(s.spec, 7, 2)
    fast = FastReplayer(s.problem, laid(s), 2)
    mapped = fast._folded(as_law(solution.control), s.problem.x0).map(7)
    for got, want in zip(_on_columns(mapped, draws), mapped(cs.DM(draws)), strict=True):
        assert np.array_equal(got, np.asarray(want))
    P = cs.SX.sym("P")
    sparse = cs.SX(2, 1)
    sparse[1] = P ** 2
    (got,) = _on_columns(cs.Function("f", [P], [sparse]).map(3), np.array([[1.0, 2.0, 3.0]]))
    assert np.array_equal(got, [[0.0, 0.0, 0.0], [1.0, 4.0, 9.0]])


def test_a_stopped_replay_shares_its_graph_too():
    # With a stop (free final time) the stepped graph is the shared one as well.
    s = study("rocket_min_time")
    graphs = [FastReplayer(s.problem, laid(s), k).stepped.function for k in (1, 1, 2)]
    assert graphs[0] is graphs[1] and graphs[2] is not graphs[0]


def test_a_problem_keeps_a_bounded_number_of_replay_graphs():
    # Alphas refined to meshes of their own must not pile up graphs: the least recently
    # used go first, and a graph in use stays.
    from cdoc_cli._numerics.mesh import Mesh
    from cdoc_cli._numerics.radau_basis import radau_layout
    from cdoc_cli._replay.fastreplay import _GRAPHS, GRAPHS_KEPT

    s = study("lqr_a_stable")
    kept = FastReplayer(s.problem, laid(s), 1).function
    for segments in range(2, GRAPHS_KEPT + 4):
        mesh = Mesh.uniform(s.mesh.t0, s.mesh.tf, segments, 3)
        other = FastReplayer(s.problem, radau_layout(mesh).pieces, 1)
        assert other.function is not kept
        assert FastReplayer(s.problem, laid(s), 1).function is kept
        assert len(_GRAPHS[id(s.problem)]) <= GRAPHS_KEPT


@pytest.mark.parametrize("sparse", [False, True])
def test_the_adaptive_replay_evaluates_the_dynamics_with_the_bits_of_a_call(sparse):
    # Its dynamics go through a FunctionBuffer on arrays of its own (column-major): the
    # numbers of calling the ode function on the same arrays, a structurally sparse
    # right-hand side included (its zeros written as zeros), and a one-column u broadcast.
    import dataclasses

    import casadi as cs

    problem = study("zermelo").problem
    if sparse:  # x1' = 0 as a structural zero, as a Jacobian can leave
        f = cs.SX(problem.n, 1)
        f[1] = problem.f[1]
        problem = dataclasses.replace(problem, f=f)
        assert problem.ode_function().sparsity_out(0).nnz() == 1
    rng = np.random.default_rng(3)
    P = problem.p0[:, None] * rng.uniform(0.5, 1.5, (problem.l, 5))
    x, u = rng.normal(size=(problem.n, 5)), rng.normal(size=(problem.m, 5))
    ode = Replayer(problem)._ode_on(P)
    called = problem.ode_function()
    for u_in, t in ((u, 0.3), (u[:, :1], 0.7)):
        xdot, L = (value.copy() for value in ode(x, u_in, t))
        want = called(x, u_in, P, t)
        assert np.array_equal(xdot, np.asarray(want[0]))
        assert np.array_equal(L, np.asarray(want[1]).reshape(-1))
    assert sparse == bool(np.all(xdot[0] == 0.0))


def test_stiff_problem_falls_back_to_the_adaptive_replay(tmp_path):
    from cdoc_cli._model.spec import parse_spec

    problem = {
        "name": "stiff", "time": {"final": 1.0},
        "states": {"x": {"initial": 0.0}}, "controls": {"u": {"lower": -1, "upper": 1}},
        "parameters": {"k": {"nominal": 2000.0, "range": [1800.0, 2200.0]}},
        "dynamics": {"x": "-k*(x - u)"}, "cost": {"running": "(x - 0.5)^2 + 0.01*u^2"},
        "desensitize": {"weights": {"k": 1.0}, "alpha": [0]},
        # Accuracy is not the point here, the replay is: no refinement, a loose tolerance.
        # As written: scaled (lambda ~ 5e-4 here), IPOPT stops 7 % above this coarse NLP's
        # optimum with u(tf) = 0.66, whose reference replay needs more evaluations than a
        # replay may take (noted on issue 33).
        "transcription": {"segments": 4, "degree": 6, "refine": False, "tolerance": 0.1,
                          "scaling": "none"},
    }
    spec = parse_spec(yaml.safe_load(yaml.safe_dump(problem)), "stiff.yaml")
    s = Study(spec)
    solutions = s.sweep([0.0])
    assert solutions[0].converged  # inaccurate (a stiff co-state): replayed all the same
    draws = draw_parameters(spec, 8, 0)
    result = montecarlo(s, solutions, draws)
    assert result.replay[0.0] == "adaptive"  # explicit steps cannot reach 1e-10 here
    reference = Replayer(s.problem).run(solutions[0].control, draws).J
    assert result.J[0.0] == pytest.approx(reference, rel=1e-12)
