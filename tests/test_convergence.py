"""Spectral convergence in the degree at a fixed number of segments (alpha = 0)."""

import numpy as np
import pytest
from conftest import riccati_cost, study
from test_optima import zermelo_analytic_x1


def errors(name, segments, degrees, exact):
    result = []
    for degree in degrees:
        solution = study(name, segments, degree).transcription.solve(0.0)
        assert solution.solved
        result.append(abs(solution.J - exact))
    return np.array(result)


def test_lqr_error_falls_geometrically_with_degree():
    exact = riccati_cost(-1.0, 1.0)
    e = errors("lqr_a_stable", 4, [3, 5, 7, 9, 11], exact)
    # Each step of two degrees gains more than a factor 10 until the solver floor.
    for before, after in zip(e[:-1], e[1:]):
        assert after < before / 10 or after < 1e-10
    assert e[0] > 1e-4 and e[-1] < 1e-8


def test_zermelo_error_falls_geometrically_with_degree():
    exact = -zermelo_analytic_x1()
    e = errors("zermelo", 4, [2, 4, 6, 8], exact)
    for before, after in zip(e[:-1], e[1:]):
        assert after < before / 30
    assert e[0] > 1e-4 and e[-1] < 1e-9


def test_single_segment_converges_spectrally_not_algebraically():
    exact = -zermelo_analytic_x1()
    degrees = np.array([4, 8, 12, 16, 20])
    e = errors("zermelo", 1, [int(d) for d in degrees], exact)
    assert np.all(e[1:] < e[:-1] / 7)
    # Algebraic convergence e ~ d^-k would need k > 6 to fall this far: log e is close
    # to linear in d (geometric), not in log d.
    slope_linear = np.polyfit(degrees, np.log(e), 1, full=True)[1][0]
    slope_loglog = np.polyfit(np.log(degrees), np.log(e), 1, full=True)[1][0]
    assert slope_linear < slope_loglog


def test_mesh_check_estimates_the_true_error(cli, tmp_path):
    # On a coarse mesh the difference to degree + 2 is the error itself, to a few per cent:
    # the finer solution is far more accurate (spectral convergence).
    import pandas as pd
    from conftest import PROBLEMS

    code, _, err = cli("solve", PROBLEMS / "zermelo.yaml", "--segments", "4", "--degree", "3",
                       "--no-refine", "--mesh-check", "--out", tmp_path / "o")
    assert code == 1, err  # the coarse mesh is not accurate to 1e-6, and says so
    row = pd.read_csv(tmp_path / "o" / "sweep.csv").iloc[0]
    assert row.status == "inaccurate" and "error estimate" in row.message
    true_error = abs(row.J + zermelo_analytic_x1())
    assert true_error > 1e-5
    assert row.J_mesh_error == pytest.approx(true_error, rel=0.05)
    assert 0 < row.mu0_mesh_error < 1e-3
