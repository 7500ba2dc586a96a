"""The paper's problems at alpha = 0 against closed-form optima."""

import numpy as np
import pytest
from conftest import LQR, lqr_coefficients, riccati_cost, study, sweep
from scipy.integrate import solve_ivp

ZERMELO_X1 = 2.7807536  # the linear-tangent law's optimum, x1(tf), from the issue


def zermelo_analytic_x1(p=10.0):
    """x1(tf) under the linear-tangent law tan u = p (1/2 - t), integrated with scipy."""
    def rhs(t, y):
        u = np.arctan(p * (0.5 - t))
        return [np.cos(u) + p * y[1], np.sin(u)]

    return solve_ivp(rhs, (0, 1), [0, 0], rtol=1e-13, atol=1e-14, method="DOP853").y[0, -1]


def test_analytic_reference_is_what_the_issue_states():
    assert zermelo_analytic_x1() == pytest.approx(ZERMELO_X1, abs=5e-8)


def test_zermelo_alpha_zero_reproduces_linear_tangent_law():
    s = study("zermelo")
    solution = sweep("zermelo")[0]
    assert solution.alpha == 0 and solution.solved
    assert -solution.J == pytest.approx(zermelo_analytic_x1(), abs=1e-6)
    assert -solution.J == pytest.approx(ZERMELO_X1, abs=1e-6)
    # At the Radau points, where the NLP holds the control, to solver accuracy ...
    t = s.transcription.layout.control_times
    assert solution.U[0] == pytest.approx(np.arctan(10.0 * (0.5 - t)), abs=1e-6)
    # ... and between them through the degree d-1 polynomial (extrapolated to each
    # segment's start, hence looser; the heading spans 2.7 rad).
    t = np.linspace(0, 1, 201)
    u = solution.controls_at(t)[0]
    assert u == pytest.approx(np.arctan(10.0 * (0.5 - t)), abs=1e-3)


def test_zermelo_costates_are_the_pontryagin_ones():
    # lambda1 = -1, lambda2 = -p (1/2 - t) ... up to the multiplier of x2(tf) = 0: the
    # paper's lambda(tf) = dphi/dx gives lambda2(tf) = 0, so lambda2 = -p (1 - t) here.
    solution = sweep("zermelo")[0]
    t = np.linspace(0, 1, 51)
    z = solution.states_at(t)
    assert z[2] == pytest.approx(-1.0, abs=1e-9)
    assert z[3] == pytest.approx(-10.0 * (1 - t), abs=1e-8)


@pytest.mark.parametrize("name", LQR)
def test_lqr_alpha_zero_reproduces_riccati(name):
    a, b = lqr_coefficients(name)
    solution = sweep(name)[0]
    assert solution.alpha == 0 and solution.solved
    assert solution.J == pytest.approx(riccati_cost(a, b), abs=1e-6)


def test_riccati_reference_matches_closed_form():
    # Infinite-horizon limit for a = -1, b = 1: J = sqrt(2) - 1; tf = 20 is long enough.
    assert riccati_cost(-1.0, 1.0) == pytest.approx(np.sqrt(2) - 1, abs=1e-12)
    assert sweep("lqr_a_stable")[0].J == pytest.approx(0.4142136, abs=1e-6)


@pytest.mark.parametrize("name", LQR)
def test_lqr_stationarity_u_equals_minus_b_lambda_over_R2(name):
    s = study(name)
    a, b = lqr_coefficients(name)
    solution = sweep(name)[0]
    t = s.transcription.layout.control_times
    u = solution.controls_at(t)[0]
    lam = solution.states_at(t)[1]
    assert u == pytest.approx(-b * lam / s.spec.constants["R2"], abs=1e-6)


def test_desensitized_solutions_trade_cost_for_sensitivity():
    for name in ["zermelo", *LQR]:
        solutions = sweep(name)
        assert all(s.solved for s in solutions), name
        costs = [s.J for s in solutions]
        sensitivities = [s.sensitivity for s in solutions]
        assert costs == sorted(costs), name
        assert sensitivities == sorted(sensitivities, reverse=True), name
