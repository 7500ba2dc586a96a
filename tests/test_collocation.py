"""Radau nodes, weights and matrices against tabulated values and exactness degrees."""

import numpy as np
import pytest

from cdoc_cli._numerics.lagrange import differentiation_matrix, quadrature_weights
from cdoc_cli._numerics.mesh import Mesh
from cdoc_cli._numerics.radau_basis import SegmentBasis, radau_layout, radau_points


def test_tabulated_radau_points_and_weights():
    # Flipped Radau IIA on [0, 1] (Hairer & Wanner): d = 2 and d = 3.
    assert radau_points(2) == pytest.approx([1 / 3, 1.0], abs=1e-15)
    assert quadrature_weights(radau_points(2)) == pytest.approx([3 / 4, 1 / 4], abs=1e-15)
    s6 = np.sqrt(6.0)
    assert radau_points(3) == pytest.approx([(4 - s6) / 10, (4 + s6) / 10, 1.0], abs=1e-15)
    assert quadrature_weights(radau_points(3)) == pytest.approx(
        [(16 - s6) / 36, (16 + s6) / 36, 1 / 9], abs=1e-15)


def test_casadi_agrees_on_radau_points():
    import casadi as cs

    for degree in range(1, 10):  # CasADi tabulates up to 9
        assert radau_points(degree) == pytest.approx(cs.collocation_points(degree, "radau"),
                                                     abs=1e-13)


@pytest.mark.parametrize("degree", [1, 2, 5, 10, 20])
def test_quadrature_exact_to_degree_2d_minus_2(degree):
    nodes = radau_points(degree)
    weights = quadrature_weights(nodes)
    for k in range(2 * degree - 1):
        assert weights @ nodes**k == pytest.approx(1 / (k + 1), rel=1e-12)
    if 1 < degree <= 5:  # one degree more is not exact (visibly so for small d)
        k = 2 * degree - 1
        assert abs(weights @ nodes**k - 1 / (k + 1)) > 1e-8


@pytest.mark.parametrize("degree", [1, 3, 8])
def test_differentiation_exact_for_state_polynomials(degree):
    basis = SegmentBasis(degree)
    for k in range(degree + 1):
        values = basis.state_nodes**k
        exact = k * basis.radau ** (k - 1) if k else np.zeros(degree)
        assert basis.D @ values == pytest.approx(exact, abs=1e-10)


def test_differentiation_matrix_rows_sum_to_zero():
    nodes = np.linspace(0, 1, 7)
    assert differentiation_matrix(nodes, nodes).sum(axis=1) == pytest.approx(0, abs=1e-9)


def test_mesh_evaluates_piecewise_polynomials_exactly():
    mesh = radau_layout(Mesh.uniform(0.0, 2.0, 4, 3))
    cubic = lambda t: 1 - t + 0.5 * t**2 - 0.25 * t**3  # noqa: E731
    nodes = cubic(mesh.node_times)[None, :]
    t = np.linspace(0, 2, 37)
    assert mesh.state_values(nodes, t)[0] == pytest.approx(cubic(t), abs=1e-12)
    quadratic = lambda t: 2 + t - t**2  # noqa: E731
    values = quadratic(mesh.collocation_times)[None, :]
    assert mesh.control(values)(t)[0] == pytest.approx(quadratic(t), abs=1e-12)
    assert mesh.quadrature.sum() == pytest.approx(2.0, rel=1e-14)
