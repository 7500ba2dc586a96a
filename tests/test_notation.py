"""`show` writes expressions in the problem file's notation (issue 14): what it prints
parses back with the file's own grammar to the same function, for every expression of
every shipped problem."""

import casadi as cs
import numpy as np
import pytest
from conftest import ROOT

from cdoc_cli._model.desensitize import desensitize
from cdoc_cli._model.expr import to_casadi
from cdoc_cli._model.phases import is_phased, parse_phased
from cdoc_cli._model.problem import build_problem
from cdoc_cli._model.spec import load_spec
from cdoc_cli._model.yamlfile import read_yaml
from cdoc_cli._outputs.notation import write

PROBLEMS = sorted((ROOT / "problems").rglob("*.yaml"))


def expressions(path):
    data = read_yaml(path)
    specs = parse_phased(data, str(path)).phases if is_phased(data) else [load_spec(path)]
    found = []
    for spec in specs:  # a multi-phase file: every phase's
        model = build_problem(spec)
        augmented = desensitize(model, spec.desensitize.method, {})
        found += [model.f, model.running, model.terminal, augmented.extra_dot,
                  augmented.penalty, augmented.terminal_residual]
        if augmented.stop_factor is not None:
            found.append(augmented.stop_factor)
    return [cs.simplify(e[i]) for e in found for i in range(e.numel())]


@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_written_expressions_parse_back_to_the_same_function(path, monkeypatch):
    # what show prints is checked as notation: a derived co-state equation may be longer
    # than the 2000 characters a file's expression may have (the hang glider's are 3600)
    from cdoc_cli._model import expr

    monkeypatch.setattr(expr, "MAX_LENGTH", 10**6)
    rng = np.random.default_rng(0)
    for expression in expressions(path):
        text = write(expression)
        assert "@" not in text and "sq(" not in text and "+-" not in text, text
        names = cs.symvar(expression)
        symbols = {s.name(): s for s in names}
        back = to_casadi(text, symbols) if names else to_casadi(text, {"t": cs.SX.sym("t")})
        point = rng.uniform(0.3, 1.7, len(names))
        original = cs.Function("a", names, [expression])(*point) if names else \
            cs.evalf(expression)
        parsed = cs.Function("b", names, [back])(*point) if names else cs.evalf(back)
        # (in physical units a point of unit size may overflow, exp(r_earth / h0) in the
        # Delta III's drag: both sides then give NaN)
        assert float(parsed) == pytest.approx(float(original), rel=1e-12, abs=1e-14,
                                              nan_ok=True), text


@pytest.mark.parametrize("expression, text", [
    (lambda x, y: x - 1, "x - 1"),
    (lambda x, y: x**2, "x^2"),
    (lambda x, y: -(x * y), "-x*y"),
    (lambda x, y: x / (y * x + 1), "x/(y*x + 1)"),
    (lambda x, y: (x - y) ** 2.5, "(x - y)^2.5"),
    (lambda x, y: x - (y - 1), "x - (y - 1)"),
    (lambda x, y: cs.fabs(x) + cs.sqrt(y), "abs(x) + sqrt(y)"),
])
def test_written_in_the_files_operators(expression, text):
    x, y = cs.SX.sym("x"), cs.SX.sym("y")
    assert write(expression(x, y)) == text


def test_show_prints_no_casadi_syntax(cli):
    code, out, _ = cli("show", ROOT / "problems" / "lqr_b.yaml")
    assert code == 0
    assert "@" not in out and "sq(" not in out and "+-" not in out
    assert "mu_b^2" in out
