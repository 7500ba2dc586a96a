"""mu(t0) judged (issue 33, item 2): each row's mu0_error_<q> compares mu(t0) with dJ/dp
of the replayed control by forward sensitivities (_replay/gradient.py), and `solved`
covers it.

The references do not come from the co-states: central differences of the adaptive
replay (DOP853, which also ends each replay at a stop), the control held fixed."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT

from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._numerics.control_law import Clipped
from cdoc_cli._replay.gradient import CostGradient
from cdoc_cli._replay.simulate import Replayer
from cdoc_cli._studies.study import Study

STEP = 1e-5  # relative step of the central differences


def study_of(path: str, **overrides) -> Study:
    spec = resolve(load_spec(ROOT / path), Overrides(**overrides), path)
    return Study(spec, path)


def central_difference(study: Study, law, x0: np.ndarray) -> np.ndarray:
    problem = study.problem
    steps = STEP * np.maximum(1.0, np.abs(problem.p0))
    columns = []
    for q in range(problem.l):
        for sign in (1.0, -1.0):
            p = problem.p0.copy()
            p[q] += sign * steps[q]
            columns.append(p)
    replay, failed = Replayer(problem, rtol=1e-12, atol=1e-14).run_each(
        law, np.array(columns).T, x0)
    assert not failed.any()
    return (replay.J[0::2] - replay.J[1::2]) / (2 * steps)


# fixed tf (Zermelo, a penalised sweep point), a state limit that is active (the damped
# cart under x <= 0.1), a free final time ended by a stop (the desensitized minimum-time
# problem, whose stop moves tf with p), a bang-bang control held to its bounds
CASES = [("problems/zermelo.yaml", 0.0), ("problems/zermelo.yaml", 100.0),
         ("tests/problems/damped_limit.yaml", 10.0),
         ("problems/published/desensitized_min_time.yaml", 0.0),
         ("problems/published/min_fuel.yaml", 0.0)]


@pytest.mark.parametrize(("path", "alpha"), CASES)
def test_the_replays_gradient_is_the_central_difference_of_its_cost(path, alpha):
    study = study_of(path)
    solution = study.solve(alpha)
    problem = study.problem
    law = Clipped(solution.control, problem.control_lower, problem.control_upper)
    gradient = CostGradient(problem).gradient(law, problem.p0, solution.x0)
    reference = central_difference(study, law, solution.x0)
    assert gradient == pytest.approx(reference, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize(("path", "alpha"), CASES)
def test_a_solved_row_has_mu0_within_the_tolerance(path, alpha):
    study = study_of(path)
    solution = study.solve(alpha)
    assert solution.status == "solved", solution.message
    assert solution.mu0_error.shape == (study.problem.l,)
    assert np.all(solution.mu0_error <= study.settings.tolerance)
    law = Clipped(solution.control, study.problem.control_lower, study.problem.control_upper)
    reference = central_difference(study, law, solution.x0)
    # the finite difference's own error is about 1e-7 relative
    assert solution.mu0 == pytest.approx(reference, rel=1e-5, abs=1e-7)


def test_a_row_whose_mu0_is_off_is_not_solved():
    study = study_of("problems/zermelo.yaml")
    solution = study.solve(0.0)
    assert solution.status == "solved"
    row = study.augmented.mu_rows[0]
    Z = solution.Z.copy()
    Z[row, 0] *= 1 + 1e-4  # J, the states and the controls untouched
    judge = study.refinement()
    off = judge.judge(replace(solution, Z=Z), study.transcription.estimate(solution))
    assert off.status == "inaccurate"
    assert "mu_p(t0)" in off.message and "mu0_error_p" in off.message
    assert off.mu0_error[0] == pytest.approx(1e-4 * abs(solution.mu0[0]) * 10
                                             / max(abs(solution.J),
                                                   abs(solution.mu0[0]) * 10), rel=1e-3)


def test_the_sweep_table_reports_mu0_error(tmp_path, cli):
    out = tmp_path / "out"
    code, _, stderr = cli("solve", ROOT / "problems" / "zermelo.yaml", "--alpha", "100",
                          "--out", out)
    assert code == 0, stderr
    header, row = (out / "sweep.csv").read_text().splitlines()[:2]
    columns = header.split(",")
    assert columns[-1] == "mu0_error_p"
    assert 0 <= float(row.split(",")[-1]) <= 1e-6
