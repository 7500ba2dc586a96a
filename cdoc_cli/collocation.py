"""Legendre-Gauss-Radau nodes, quadrature weights and differentiation matrices.

Everything lives on the unit interval s in [0, 1]. The Radau points are the flipped
ones: they include the right end s = 1 and exclude the left end, as in GPOPS-II.
A segment's state polynomial interpolates the d + 1 points [0, r_1, ..., r_d];
its control polynomial interpolates the d Radau points only.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre


def radau_points(degree: int) -> np.ndarray:
    """Flipped Legendre-Gauss-Radau points on (0, 1], ascending, the last one equal to 1.

    On [-1, 1] the standard points are the roots of P_{d-1} + P_d (they include -1);
    the flipped set is their negation.
    """
    if degree < 1:
        raise ValueError("degree must be >= 1")
    if degree == 1:
        return np.array([1.0])
    coefficients = np.zeros(degree + 1)
    coefficients[degree - 1] = 1.0
    coefficients[degree] = 1.0
    roots = np.sort(np.real(legendre.legroots(coefficients)))
    roots = _polish_roots(coefficients, roots)
    flipped = np.sort(-roots)
    flipped[-1] = 1.0
    return (flipped + 1.0) / 2.0


def _polish_roots(coefficients: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """A few Newton steps on the Legendre series, keeping the fixed root at -1."""
    derivative = legendre.legder(coefficients)
    for _ in range(3):
        step = legendre.legval(roots, coefficients) / legendre.legval(roots, derivative)
        step[0] = 0.0
        roots = roots - step
    roots[0] = -1.0
    return roots


def lagrange_matrix(nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Values of the Lagrange basis of `nodes` at the points `s`: shape (len(s), len(nodes))."""
    nodes = np.asarray(nodes, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    basis = np.ones((s.size, nodes.size))
    for j, node_j in enumerate(nodes):
        for k, node_k in enumerate(nodes):
            if k != j:
                basis[:, j] *= (s - node_k) / (node_j - node_k)
    return basis


def differentiation_matrix(nodes: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Derivatives of the Lagrange basis of `nodes` at the points `at`: (len(at), len(nodes))."""
    nodes = np.asarray(nodes, dtype=float)
    at = np.asarray(at, dtype=float)
    n = nodes.size
    weights = np.array([1.0 / np.prod([nodes[j] - nodes[k] for k in range(n) if k != j])
                        for j in range(n)])
    result = np.zeros((at.size, n))
    for i, point in enumerate(at):
        for j in range(n):
            terms = 0.0
            for m in range(n):
                if m == j:
                    continue
                product = 1.0
                for k in range(n):
                    if k not in (j, m):
                        product *= point - nodes[k]
                terms += product
            result[i, j] = weights[j] * terms
    return result


def quadrature_weights(nodes: np.ndarray) -> np.ndarray:
    """Weights of the interpolatory quadrature on [0, 1] through `nodes`.

    For the Radau points this is the Radau rule, exact for polynomials of degree 2d - 2.
    """
    gauss_x, gauss_w = legendre.leggauss(nodes.size + 2)
    s = (gauss_x + 1.0) / 2.0
    return lagrange_matrix(nodes, s).T @ (gauss_w / 2.0)


class SegmentBasis:
    """The per-segment matrices of a degree-d Radau scheme on [0, 1]."""

    def __init__(self, degree: int):
        self.degree = degree
        self.radau = radau_points(degree)
        self.state_nodes = np.concatenate([[0.0], self.radau])
        self.weights = quadrature_weights(self.radau)
        # D[i, j]: derivative of state basis j at Radau point i, per unit of s.
        self.D = differentiation_matrix(self.state_nodes, self.radau)

    def state_at(self, s: np.ndarray) -> np.ndarray:
        """Basis matrix evaluating a segment's state polynomial at s."""
        return lagrange_matrix(self.state_nodes, s)

    def control_at(self, s: np.ndarray) -> np.ndarray:
        """Basis matrix evaluating a segment's control polynomial at s."""
        if self.degree == 1:
            return np.ones((np.atleast_1d(s).size, 1))
        return lagrange_matrix(self.radau, s)


class Mesh:
    """hp mesh: `segments` equal intervals of [t0, tf], each with a degree-d Radau basis.

    State nodes: the segment starts and every Radau point, N d + 1 in all (the last
    one is tf). Collocation points: the Radau points, N d in all.
    """

    def __init__(self, t0: float, tf: float, segments: int, degree: int):
        self.t0, self.tf = float(t0), float(tf)
        self.segments, self.degree = segments, degree
        self.basis = SegmentBasis(degree)
        self.boundaries = np.linspace(self.t0, self.tf, segments + 1)
        self.h = np.diff(self.boundaries)
        starts = self.boundaries[:-1, None]
        self.collocation_times = (starts + self.h[:, None] * self.basis.radau[None, :]).ravel()
        self.node_times = np.concatenate([[self.t0], self.collocation_times])
        self.node_times[-1] = self.tf
        # Quadrature weights of the running cost at the collocation points.
        self.quadrature = (self.h[:, None] * self.basis.weights[None, :]).ravel()

    @property
    def collocation_count(self) -> int:
        return self.segments * self.degree

    @property
    def node_count(self) -> int:
        return self.segments * self.degree + 1

    def segment_of(self, t: np.ndarray) -> np.ndarray:
        """Index of the segment holding each time (a boundary belongs to the next one)."""
        index = np.searchsorted(self.boundaries, t, side="right") - 1
        return np.clip(index, 0, self.segments - 1)

    def differentiation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block matrix D, (collocation points) x (state nodes), as (rows, cols, values):
        (Z @ D.T)[:, i] is the derivative in s of the state polynomial of point i's
        segment, so collocation reads Z @ D.T = h_k f(Z_i) (dz/dt = dz/ds / h_k)."""
        d = self.degree
        block_rows, block_cols = np.meshgrid(np.arange(d), np.arange(d + 1), indexing="ij")
        offsets = np.arange(self.segments)[:, None, None] * d
        rows = (offsets + block_rows[None]).ravel()
        cols = (offsets + block_cols[None]).ravel()
        values = np.broadcast_to(self.basis.D, (self.segments, d, d + 1)).ravel()
        return rows, cols, values

    def state_values(self, nodes: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Evaluate the piecewise state polynomial with node values `nodes` (rows, N d + 1)."""
        d = self.degree
        return self._piecewise(lambda k: nodes[:, k * d:k * d + d + 1], self.basis.state_at,
                               nodes.shape[0], t)

    def control_values(self, values: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Evaluate the piecewise control polynomial with Radau-point values (rows, N d)."""
        d = self.degree
        return self._piecewise(lambda k: values[:, k * d:(k + 1) * d], self.basis.control_at,
                               values.shape[0], t)

    def _piecewise(self, coefficients, basis, rows: int, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((rows, t.size))
        index = self.segment_of(t)
        for k in np.unique(index):
            mask = index == k
            s = (t[mask] - self.boundaries[k]) / self.h[k]
            out[:, mask] = coefficients(k) @ basis(s).T
        return out

    def fine_times(self, per_segment: int = 10) -> np.ndarray:
        """A grid with `per_segment` points in each segment and tf."""
        s = np.arange(per_segment) / per_segment
        inner = (self.boundaries[:-1, None] + self.h[:, None] * s[None, :]).ravel()
        return np.concatenate([inner, [self.tf]])
