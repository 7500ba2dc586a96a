"""Path equalities (`constraints.path: ["lhs == rhs"]`, docs/problem-format.md): held at
every collocation point, not counted as limits by the Monte-Carlo (every perturbed flight
misses an equality), refused with a margin."""

import pytest

import cdoc_cli as cdoc

PROBLEM = {
    "format": 1, "name": "forced_ramp",
    "time": {"initial": 0.0, "final": 1.0},
    "states": {"x": {"initial": 0.0, "final": 1.0}},
    "controls": {"u": {}},
    "parameters": {"p": {"nominal": 1.0, "range": [0.9, 1.1]}},
    "dynamics": {"x": "p*u"},
    "cost": {"running": "u^2"},
    "constraints": {"path": ["u == 2*t"]},
    "desensitize": {"weights": {"p": 1.0}, "alpha": [0]},
    "montecarlo": {"samples": 10, "seed": 0},
}


def test_a_path_equality_holds_the_control_on_its_law():
    # u = 2 t reaches x(1) = 1 at p = 1, so it is the only control: J = 4/3 exactly
    problem = cdoc.load(PROBLEM)
    sweep = problem.sweep()
    (solution,) = sweep.solutions
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(4.0 / 3.0, abs=1e-10)
    t = solution.layout.collocation_times
    assert solution.U[0] == pytest.approx(2 * t, abs=1e-9)
    result = problem.montecarlo(sweep)
    assert not [c for c in result.table.columns if c.startswith("violation")]


def test_a_margin_on_a_path_equality_is_refused():
    data = {**PROBLEM, "constraints": {"path": [{"constraint": "u == 2*t", "margin": 3}]}}
    with pytest.raises(cdoc.InputError) as raised:
        cdoc.load(data)
    assert raised.value.path == "constraints.path[0].margin"
