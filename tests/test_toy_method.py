"""A desensitization method is one file and one registration (issue 22): a toy method,
written below, that adds no states and penalises nothing, so every alpha is the nominal
optimum. Solved through a problem file, it gives Zermelo's linear-tangent optimum, and its
dJ/dp (finite differences of the replayed cost, as for every method without co-states)
is the co-state mu(t0) of C-DOC at alpha = 0."""

import casadi as cs
import pytest
import yaml
from conftest import PROBLEMS
from test_optima import zermelo_analytic_x1

from cdoc_cli._model.augmented import Desensitized
from cdoc_cli._model.formulations import METHODS, Method, ShowText, register


def build(model, settings):
    """No added states, no penalty: the original problem, as a desensitized one."""
    return Desensitized(problem=model, method="nothing", extra=cs.SX(0, 1),
                        extra_dot=cs.SX(0, 1), extra_names=[], penalty=cs.SX(0.0),
                        terminal_penalty=cs.SX(0.0), terminal_residual=cs.SX(0, 1),
                        counted_states=list(model.states))


def show(problem, text):
    """Its own lines of `cdoc show`: the cost it leaves alone, and its count."""
    return ShowText(penalty=f"penalty: none, J = {text(problem.problem.running)} stays",
                    count=f"states n = {problem.state_count}")


NOTHING = Method("nothing", build, (), lambda n, l: 0, "n", "nothing added", "replay",
                 show=show)


@pytest.fixture
def registered(monkeypatch):
    monkeypatch.setitem(METHODS, NOTHING.name, NOTHING)  # gone again after the test
    return NOTHING


def test_a_registered_method_solves_a_problem_file(registered, tmp_path):
    import cdoc_cli as cdoc

    problem = yaml.safe_load((PROBLEMS / "zermelo.yaml").read_text())
    problem["desensitize"]["method"] = "nothing"
    problem = cdoc.load(problem, alpha=[0.0, 100.0], segments=10)
    assert problem.method == "nothing" and "nothing" in cdoc.methods()
    sweep = problem.sweep()
    assert list(sweep.table["status"]) == ["solved", "solved"]
    J = zermelo_analytic_x1(10.0)  # the linear-tangent optimum, with any alpha
    assert sweep.table["J"].tolist() == pytest.approx([-J, -J], rel=1e-7)
    costate = cdoc.load(PROBLEMS / "zermelo.yaml", alpha=[0.0], segments=10).sweep()
    assert sweep.table["mu0_p"].iloc[1] == pytest.approx(costate.table["mu0_p"].iloc[0],
                                                         rel=1e-6)
    text = problem.describe()
    assert "nothing added" in text
    assert "penalty: none, J = 0 stays" in text and "\nstates n = 2\n" in text


def test_a_name_is_registered_once(registered):
    with pytest.raises(ValueError, match="already registered"):
        register(Method("nothing", build, (), lambda n, l: 0, "n", "again", "replay"))
