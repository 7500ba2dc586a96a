"""mu(t0) is dJ/dp: central differences of the replayed cost, for every example and alpha."""

import numpy as np
import pytest
from conftest import PAPER, study, sweep

from cdoc_cli._replay.simulate import Replayer


@pytest.mark.parametrize("name", PAPER)
def test_mu0_equals_finite_difference_of_replayed_cost(name):
    s = study(name)
    replayer = Replayer(s.problem)
    p0 = s.problem.p0
    for solution in sweep(name):
        mu0 = solution.mu0
        for q in range(s.problem.l):
            step = 1e-5 * max(1.0, abs(p0[q]))
            P = np.tile(p0[:, None], (1, 2))
            P[q, 0] += step
            P[q, 1] -= step
            J = replayer.run(solution.control, P).J
            finite_difference = (J[0] - J[1]) / (2 * step)
            assert mu0[q] == pytest.approx(finite_difference, rel=1e-4), (name, solution.alpha)


@pytest.mark.parametrize("name", PAPER)
def test_replayed_nominal_cost_equals_solve(name):
    s = study(name)
    replayer = Replayer(s.problem)
    for solution in sweep(name):
        J = replayer.run(solution.control, s.problem.p0[:, None]).J[0]
        assert J == pytest.approx(solution.J, abs=1e-6), (name, solution.alpha)
