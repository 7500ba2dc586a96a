"""The Legendre-Gauss-Radau layout of a mesh: the Radau points, each degree's basis, and
where a Radau scheme's unknowns sit (`RadauLayout`).

Everything per segment lives on the unit interval s in [0, 1]. The Radau points are the
flipped ones: they include the right end s = 1 and exclude the left end, as in GPOPS-II.
A segment's state polynomial interpolates the d + 1 points [0, r_1, ..., r_d]; its
control polynomial interpolates the d Radau points only.

State nodes: t0 and every Radau point, sum(d_k) + 1 in all (the last one is tf), so
neighbouring segments share their boundary node. Collocation points: the Radau points,
sum(d_k) in all. Segment k owns collocation points `points(k)` and state nodes
`nodes(k)` (its start and its Radau points).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre

from .control_signal import ControlSignal, Pieces
from .lagrange import differentiation_matrix, lagrange_matrix, quadrature_weights
from .layout import Layout
from .mesh import Mesh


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


@lru_cache(maxsize=64)
def segment_basis(degree: int) -> SegmentBasis:
    """The basis of one degree, built once (its matrices are never modified)."""
    return SegmentBasis(degree)


class RadauLayout(Layout):
    """Where the unknowns of a Radau scheme sit on `mesh`, and their polynomials."""

    def __init__(self, mesh: Mesh):
        self.mesh = mesh
        segments, h, boundaries = mesh.segments, mesh.h, mesh.boundaries
        self.offsets = np.concatenate([[0], np.cumsum(mesh.degrees)])
        self.collocation_times = np.concatenate(
            [boundaries[k] + h[k] * self.basis(k).radau for k in range(segments)])
        self.node_times = np.concatenate([[mesh.t0], self.collocation_times])
        self.node_times[-1] = mesh.tf
        self.control_times = self.collocation_times
        # Quadrature weights of the running cost at the collocation points.
        self.quadrature = np.concatenate([h[k] * self.basis(k).weights
                                          for k in range(segments)])
        self.pieces = Pieces(boundaries, tuple(self.basis(k).radau for k in range(segments)))

    def on(self, mesh: Mesh) -> RadauLayout:
        return radau_layout(mesh)

    def basis(self, k: int) -> SegmentBasis:
        return segment_basis(int(self.mesh.degrees[k]))

    def points(self, k: int) -> slice:
        """Indices of segment k's collocation points (and of its control values)."""
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]))

    def nodes(self, k: int) -> slice:
        """Indices of segment k's state nodes: its start and its Radau points."""
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]) + 1)

    @property
    def collocation_count(self) -> int:
        return int(self.offsets[-1])

    def differentiation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block matrix D, (collocation points) x (state nodes), as (rows, cols, values):
        (Z @ D.T)[:, i] is the derivative in s of the state polynomial of point i's
        segment, so collocation reads Z @ D.T = h_k f(Z_i) (dz/dt = dz/ds / h_k)."""
        rows, cols, values = [], [], []
        for k in range(self.mesh.segments):
            D = self.basis(k).D
            block_rows, block_cols = np.meshgrid(np.arange(D.shape[0]), np.arange(D.shape[1]),
                                                 indexing="ij")
            rows.append(self.offsets[k] + block_rows.ravel())
            cols.append(self.offsets[k] + block_cols.ravel())
            values.append(D.ravel())
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(values)

    def step_sizes(self) -> np.ndarray:
        """h_k at every collocation point (the factor of the collocation equations)."""
        return np.repeat(self.mesh.h, self.mesh.degrees)

    def state_values(self, Z: np.ndarray, t) -> np.ndarray:
        """The piecewise state polynomial with node values Z (rows, nodes) at the times t."""
        mesh = self.mesh
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((Z.shape[0], t.size))
        index = mesh.segment_of(t)
        for k in sorted(set(index.tolist())):  # not np.unique, which imports numpy.ma
            mask = index == k
            s = (t[mask] - mesh.boundaries[k]) / mesh.h[k]
            out[:, mask] = Z[:, self.nodes(k)] @ self.basis(k).state_at(s).T
        return out

    def control(self, U: np.ndarray) -> ControlSignal:
        """The control polynomials of the Radau-point values U: degree d_k - 1 on
        segment k."""
        return ControlSignal(self.pieces, U)


@lru_cache(maxsize=256)
def radau_layout(mesh: Mesh) -> RadauLayout:
    """The Radau layout of `mesh`, built once per mesh."""
    return RadauLayout(mesh)
