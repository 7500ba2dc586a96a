"""Terminal inequalities (issue 36, item 1): `constraints.terminal` takes "lhs <= rhs"
and "lhs >= rhs" beside equalities. Checked on tests/problems/terminal_inequality.yaml,
whose optimum, multiplier and mu(t0) are in closed form (its header), and against
central differences of the optimal cost in the bound."""

import numpy as np
import pytest
import yaml
from conftest import ROOT

from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._studies.study import Study

PATH = ROOT / "tests" / "problems" / "terminal_inequality.yaml"


def solved(tmp_path, relation: str = "v <= 0.25", alpha: float = 0.0):
    """The problem with `relation` as its terminal constraint, solved at alpha:
    (the study, its solution)."""
    data = yaml.safe_load(PATH.read_text())
    data["constraints"]["terminal"] = [relation]
    path = tmp_path / f"{abs(hash(relation))}.yaml"
    path.write_text(yaml.safe_dump(data))
    study = Study(resolve(load_spec(path), Overrides(), str(path)), str(path))
    return study, study.sweep([alpha])[0]


def multiplier(study, solution, label: str) -> float:
    """IPOPT's multiplier of the terminal constraint `label` (unscaled)."""
    transcription = study.transcription_on(study.nlp_mesh(solution))
    rows = [i for i, (text, _) in enumerate(transcription.constraint_labels)
            if text == f"terminal constraint {label}"]
    assert len(rows) == 1
    return float(np.asarray(solution.warm["lam_g"]).ravel()[rows[0]])


def final_speed(study, solution) -> float:
    return float(solution.Z[study.problem.states.index("v"), -1])


def test_an_active_terminal_inequality_gives_the_closed_form_optimum(tmp_path):
    study, solution = solved(tmp_path)
    nu = 0.5 - 0.25
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(nu**2 / 2 - 1 / 6, abs=1e-9)  # -13/96
    assert final_speed(study, solution) == pytest.approx(0.25, abs=1e-9)
    # the fixed-control convention: lambda(tf) = dphi/dx, no multiplier of the limit
    assert solution.mu0[0] == pytest.approx(-(1 / 3 - nu / 2), abs=1e-8)  # -5/24
    assert solution.mu0_error[0] < 1e-8


def test_the_multiplier_is_the_cost_derivative_in_the_bound(tmp_path):
    # dJ*/dc = -nu = -0.25 in closed form, and by central differences of two more solves;
    # IPOPT's multiplier of v - c <= 0 is -dJ*/dc.
    study, solution = solved(tmp_path)
    h = 1e-3
    upper = solved(tmp_path, f"v <= {0.25 + h}")[1].J
    lower = solved(tmp_path, f"v <= {0.25 - h}")[1].J
    difference = (upper - lower) / (2 * h)
    assert difference == pytest.approx(-0.25, abs=1e-7)  # J is quadratic in c: exact
    assert -multiplier(study, solution, "v <= 0.25") == pytest.approx(difference, abs=1e-7)


def test_an_inactive_terminal_inequality_changes_nothing(tmp_path):
    # the free optimum u = 1 - t arrives at v = 0.5 >= 0: J = -1/6, multiplier 0
    study, solution = solved(tmp_path, "v >= 0")
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(-1 / 6, abs=1e-9)
    assert final_speed(study, solution) == pytest.approx(0.5, abs=1e-7)  # IPOPT tol
    assert multiplier(study, solution, "v >= 0") == pytest.approx(0.0, abs=1e-8)


def test_a_desensitized_alpha_keeps_the_limit(tmp_path):
    study, solution = solved(tmp_path, alpha=1.0)
    assert solution.status == "solved", solution.message
    assert final_speed(study, solution) <= 0.25 + 1e-9


def test_show_prints_the_inequality_and_a_strict_one_is_refused(cli, tmp_path):
    code, out, _ = cli("show", PATH)
    assert code == 0 and "v <= 0.25  at tf" in out
    data = yaml.safe_load(PATH.read_text())
    data["constraints"]["terminal"] = ["v < 0.25"]
    bad = tmp_path / "strict.yaml"
    bad.write_text(yaml.safe_dump(data))
    code, _, err = cli("solve", bad, "--out", tmp_path / "out")
    assert code == 2 and not (tmp_path / "out").exists()
    assert err.count("\n") == 1 and "constraints.terminal[0]" in err and \
        "expected a relation `lhs == or <= or >= rhs`" in err
