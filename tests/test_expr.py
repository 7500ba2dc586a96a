"""The expression grammar: what it accepts, how it maps to CasADi, what it refuses."""

import math

import casadi as cs
import pytest
from conftest import PROBLEMS

from cdoc_cli._model.expr import ExpressionError, split_relation, to_casadi

x, y, t = cs.SX.sym("x"), cs.SX.sym("y"), cs.SX.sym("t")
SYMBOLS = {"x": x, "y": y, "t": t, "k": 3.0}


def value(text, xv=0.7, yv=-1.3, tv=0.25):
    f = cs.Function("f", [x, y, t], [cs.SX(to_casadi(text, SYMBOLS))])
    return float(f(xv, yv, tv))


@pytest.mark.parametrize("text, expected", [
    ("x + y * 2", 0.7 - 2.6),
    ("x^2 + y^2", 0.49 + 1.69),  # ^ binds like **, tighter than * and +
    ("2*x^2", 0.98),
    ("-x**2", -0.49),
    ("x ** -1", 1 / 0.7),
    ("atan2(y, x)", math.atan2(-1.3, 0.7)),
    ("min(x, y, 0)", -1.3),
    ("max(x, y)", 0.7),
    ("abs(y) + sqrt(4) + exp(0) + log(1)", 1.3 + 2 + 1),
    ("sin(pi/2) + cos(0) + tan(0) + asin(1) + acos(1) + atan(0)", 2 + math.pi / 2),
    ("sinh(0) + cosh(0) + tanh(0)", 1.0),
    ("step(t - 0.2) + step(t - 0.5)", 1.0),
    ("step(0)", 1.0),
    ("k * t", 0.75),
    ("1e-3 * x", 7e-4),
])
def test_accepted_expressions(text, expected):
    assert value(text) == pytest.approx(expected, rel=1e-14, abs=1e-15)


def test_numbers_stand_for_expressions():
    assert to_casadi(2, SYMBOLS) == 2.0
    assert to_casadi(0.5, SYMBOLS) == 0.5


@pytest.mark.parametrize("text, fragment", [
    ("z + x", "undeclared name 'z'"),
    ("x.real", "attribute access"),
    ("print(x)", "call of `print`"),
    ("__import__('os').system('true')", "not allowed"),
    ("sin(x=1)", "keyword arguments"),
    ("(lambda: 1)()", "not allowed"),
    ("x[0]", "indexing"),
    ("'a'", "only numbers"),
    ("True", "only numbers"),
    ("sin(*x)", "starred"),
    ("x if y else t", "IfExp"),
    ("[x, y]", "List"),
    ("x < y", "comparisons"),
    ("x +", "not a valid expression"),
    ("", "empty"),
    ("1e999", "finite"),
    ("10.0 ** 400", "overflows"),
    ("1 / 0", "division by zero"),
    ("x / (2 - 2)", "division by zero"),
    ("0.0 ** -1", "undefined"),
    ("sin(x, y)", "takes 1"),
    ("min(x)", "at least 2"),
    ("x" + "+x" * 1500, "characters long"),
    ("sin(" * 100 + "x" + ")" * 100, "nested too deeply"),
    ("(" * 300 + "x" + ")" * 300, "not a valid expression"),
    ("-" * 300 + "x", "nested too deeply"),
])
def test_refused_expressions(text, fragment):
    with pytest.raises(ExpressionError, match=None) as error:
        to_casadi(text, SYMBOLS)
    assert fragment in str(error.value)


def test_relations():
    assert split_relation("x + 1 <= y", ("<=", ">=")) == ("x + 1", "<=", "y")
    assert split_relation("x == 2", ("==",)) == ("x", "==", "2")
    with pytest.raises(ExpressionError):
        split_relation("x <= 2", ("==",))
    with pytest.raises(ExpressionError):
        split_relation("0 <= x <= 2", ("<=",))


def test_a_corner_in_a_state_or_control_gets_a_note_and_a_switch_in_t_does_not():
    import yaml

    from cdoc_cli._model.smoothness import nonsmooth_notes
    from cdoc_cli._model.spec import parse_spec

    data = yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text())
    data["cost"]["running"] = "0.1*abs(u) + step(t - 0.5)"  # a corner in u, a jump in t
    data["constraints"] = {"path": ["max(x1, x2) <= 10"]}
    notes = nonsmooth_notes(parse_spec(data, "z.yaml"))
    assert len(notes) == 2, notes
    assert notes[0].startswith("cost.running: abs() of u has a corner where its argument is 0")
    assert "up - un" in notes[0]
    assert notes[1].startswith("constraints.path[0]: max() of x1, x2 has a corner")
    assert nonsmooth_notes(parse_spec(yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text()),
                                      "z.yaml")) == []


def test_a_definition_of_a_state_or_control_counts_as_them_for_the_note():
    import yaml

    from cdoc_cli._model.smoothness import nonsmooth_notes
    from cdoc_cli._model.spec import parse_spec

    data = yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text())
    data["definitions"] = {"heading": "2*u", "window": "step(t - 0.5)"}
    data["cost"]["running"] = "0.1*abs(heading) + window"
    notes = nonsmooth_notes(parse_spec(data, "z.yaml"))
    assert notes == [f"cost.running: abs() of heading has a corner where its argument is "
                     f"0; {notes[0].split('; ', 1)[1]}"]


def test_definitions_give_the_numbers_of_the_expressions_written_out():
    # Zermelo with its current, its terminal reward and its weight named: the same NLP,
    # so the same solutions, wherever each definition is used.
    import yaml

    from cdoc_cli._model.spec import parse_spec
    from cdoc_cli._studies.study import Study

    data = yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text())
    plain = Study(parse_spec(data, "z.yaml")).sweep([0.0, 10.0])
    data["definitions"] = {"current": "p*x2", "downstream": "-x1", "weight": "2 - 1 + 0*t",
                           "heading": "u", "drift": "cos(heading) + current"}
    data["dynamics"]["x1"] = "drift"
    data["cost"]["terminal"] = "downstream"
    data["desensitize"]["weights"] = {"p": "weight"}
    named = Study(parse_spec(data, "z.yaml")).sweep([0.0, 10.0])
    for a, b in zip(plain, named):
        assert b.status == a.status == "solved"
        assert b.J == pytest.approx(a.J, rel=1e-12)
        assert b.J_s == pytest.approx(a.J_s, rel=1e-12)
        assert b.mu0 == pytest.approx(a.mu0, rel=1e-10)
