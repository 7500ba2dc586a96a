"""Legendre-Gauss-Radau nodes, quadrature weights and differentiation matrices.

Everything lives on the unit interval s in [0, 1]. The Radau points are the flipped
ones: they include the right end s = 1 and exclude the left end, as in GPOPS-II.
A segment's state polynomial interpolates the d + 1 points [0, r_1, ..., r_d];
its control polynomial interpolates the d Radau points only.
"""

from __future__ import annotations

from functools import lru_cache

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


VECTORISED_TERMS = 50_000  # below this many factors the basis is one array operation


def lagrange_matrix(nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Values of the Lagrange basis of `nodes` at the points `s`: shape (len(s), len(nodes))."""
    nodes = np.asarray(nodes, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    n = nodes.size
    if s.size * n * n <= VECTORISED_TERMS:  # one array of every factor: no Python loops
        gaps = nodes[:, None] - nodes[None, :]
        np.fill_diagonal(gaps, 1.0)
        factors = (s[:, None, None] - nodes[None, None, :]) / gaps[None, :, :]
        factors[:, np.arange(n), np.arange(n)] = 1.0
        return np.prod(factors, axis=2)  # the loop's products, in its order: the same bits
    basis = np.ones((s.size, n))
    for j, node_j in enumerate(nodes):
        for k, node_k in enumerate(nodes):
            if k != j:
                basis[:, j] *= (s - node_k) / (node_j - node_k)
    return basis


def lagrange_symbolic(nodes: np.ndarray, s):
    """The Lagrange basis of `nodes` at a symbolic (CasADi) point s, as a column: what a
    replay that is one CasADi graph evaluates the control polynomial with."""
    return _lagrange_function(tuple(float(node) for node in nodes))(s)


@lru_cache(maxsize=64)
def _lagrange_function(nodes: tuple[float, ...]):
    """The basis as a CasADi function of s, built once per node set: called on SX it
    inlines the same operations, and building them term by term in Python at every call
    was most of a stopped replay's step choice."""
    import casadi as cs

    s = cs.SX.sym("s")
    terms = []
    for j, node_j in enumerate(nodes):
        term = cs.SX(1.0)
        for k, node_k in enumerate(nodes):
            if k != j:
                term = term * (s - node_k) / (node_j - node_k)
        terms.append(term)
    return cs.Function("lagrange", [s], [cs.vertcat(*terms)])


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


@lru_cache(maxsize=64)
def segment_basis(degree: int) -> SegmentBasis:
    """The basis of one degree, built once (its matrices are never modified)."""
    return SegmentBasis(degree)


class Mesh:
    """hp mesh on [t0, tf]: breakpoints t0 = b_0 < b_1 < ... < b_N = tf and a Radau degree
    d_k for each segment (non-uniform and of mixed degree in general; `Mesh.uniform` makes
    the equal-interval, single-degree one).

    State nodes: t0 and every Radau point, sum(d_k) + 1 in all (the last one is tf), so
    neighbouring segments share their boundary node. Collocation points: the Radau points,
    sum(d_k) in all. Segment k owns collocation points `points(k)` and state nodes
    `nodes(k)` (its start and its Radau points).

    `free` names interior breakpoints (by index, 1..N-1) that are junctions: the NLP
    moves each within its neighbouring segments (RadauTranscription), so a switch of
    the control between its bounds lands on a breakpoint (`corners.place_junctions`).
    Here they are where they were guessed or solved.
    """

    def __init__(self, breakpoints, degrees, free=()):
        boundaries = np.asarray(breakpoints, dtype=float).ravel()
        if boundaries.size < 2 or not np.all(np.diff(boundaries) > 0):
            raise ValueError("breakpoints must be at least two increasing times")
        segments = boundaries.size - 1
        degrees = np.broadcast_to(np.asarray(degrees, dtype=int), (segments,)).copy()
        if np.any(degrees < 1):
            raise ValueError("degrees must be >= 1")
        self.boundaries, self.degrees = boundaries, degrees
        self.free = tuple(sorted({int(j) for j in free}))
        if any(not 0 < j < segments for j in self.free):
            raise ValueError("free junctions must be interior breakpoints")
        self.t0, self.tf = float(boundaries[0]), float(boundaries[-1])
        self.segments = segments
        self.h = np.diff(boundaries)
        self.offsets = np.concatenate([[0], np.cumsum(degrees)])
        self.collocation_times = np.concatenate(
            [boundaries[k] + self.h[k] * self.basis(k).radau for k in range(segments)])
        self.node_times = np.concatenate([[self.t0], self.collocation_times])
        self.node_times[-1] = self.tf
        # Quadrature weights of the running cost at the collocation points.
        self.quadrature = np.concatenate([self.h[k] * self.basis(k).weights
                                          for k in range(segments)])

    @classmethod
    def uniform(cls, t0: float, tf: float, segments: int, degree: int) -> Mesh:
        """`segments` equal intervals of [t0, tf], each of degree `degree`."""
        return cls(np.linspace(float(t0), float(tf), segments + 1), degree)

    @classmethod
    def from_record(cls, record: dict) -> Mesh:
        return cls(record["breakpoints"], record["degrees"], record.get("free", ()))

    def record(self) -> dict:
        """Breakpoints, degrees (and free junctions, where there are) as plain lists
        (run.yaml, the cache, worker tasks)."""
        record = {"breakpoints": [float(b) for b in self.boundaries],
                  "degrees": [int(d) for d in self.degrees]}
        if self.free:
            record["free"] = list(self.free)
        return record

    def __eq__(self, other) -> bool:
        return isinstance(other, Mesh) and np.array_equal(self.boundaries, other.boundaries) \
            and np.array_equal(self.degrees, other.degrees) and self.free == other.free

    def __hash__(self) -> int:
        return hash((self.boundaries.tobytes(), self.degrees.tobytes(), self.free))

    def rescaled(self, tf: float) -> Mesh:
        """The same mesh stretched onto [t0, tf]: each breakpoint keeps its fraction of the
        horizon (a free final time moves tf, not the layout)."""
        tf = float(tf)
        if tf == self.tf:
            return self
        fractions = (self.boundaries - self.t0) / (self.tf - self.t0)
        breakpoints = self.t0 + (tf - self.t0) * fractions
        breakpoints[0], breakpoints[-1] = self.t0, tf
        return self.with_breakpoints(breakpoints)

    def with_breakpoints(self, breakpoints) -> Mesh:
        """The same segments, degrees and junctions with the breakpoints moved (a solve
        that placed its free junctions)."""
        return Mesh(breakpoints, self.degrees, self.free)

    @property
    def uniform_degree(self) -> int | None:
        """The degree of every segment, or None for a mixed-degree mesh."""
        return int(self.degrees[0]) if np.all(self.degrees == self.degrees[0]) else None

    def describe(self) -> str:
        d = self.uniform_degree
        shape = f"degree {d}" if d is not None else \
            f"degrees {self.degrees.min()}..{self.degrees.max()}"
        junctions = f", {len(self.free)} free junction{'s' * (len(self.free) > 1)}" \
            if self.free else ""
        return (f"{self.segments} segments x {shape} = {self.collocation_count} collocation "
                f"points{junctions}")

    def basis(self, k: int) -> SegmentBasis:
        return segment_basis(int(self.degrees[k]))

    def points(self, k: int) -> slice:
        """Indices of segment k's collocation points (and of its control values)."""
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]))

    def nodes(self, k: int) -> slice:
        """Indices of segment k's state nodes: its start and its Radau points."""
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]) + 1)

    @property
    def collocation_count(self) -> int:
        return int(self.offsets[-1])

    @property
    def node_count(self) -> int:
        return int(self.offsets[-1]) + 1

    def segment_of(self, t: np.ndarray, right_closed: bool = False) -> np.ndarray:
        """Index of the segment holding each time: a boundary belongs to the next one, or
        with `right_closed` to the one it ends (as a Radau point does)."""
        if right_closed:  # within rounding of a boundary (b_k + h_k r_d) is at it
            t = np.asarray(t, dtype=float) - 1e-13 * (self.tf - self.t0)
        index = np.searchsorted(self.boundaries, t, side="right")
        return np.clip(index - 1, 0, self.segments - 1)

    def differentiation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block matrix D, (collocation points) x (state nodes), as (rows, cols, values):
        (Z @ D.T)[:, i] is the derivative in s of the state polynomial of point i's
        segment, so collocation reads Z @ D.T = h_k f(Z_i) (dz/dt = dz/ds / h_k)."""
        rows, cols, values = [], [], []
        for k in range(self.segments):
            D = self.basis(k).D
            block_rows, block_cols = np.meshgrid(np.arange(D.shape[0]), np.arange(D.shape[1]),
                                                 indexing="ij")
            rows.append(self.offsets[k] + block_rows.ravel())
            cols.append(self.offsets[k] + block_cols.ravel())
            values.append(D.ravel())
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(values)

    def step_sizes(self) -> np.ndarray:
        """h_k at every collocation point (the factor of the collocation equations)."""
        return np.repeat(self.h, self.degrees)

    def state_values(self, nodes: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Evaluate the piecewise state polynomial with node values `nodes` (rows, nodes)."""
        return self._piecewise(lambda k: nodes[:, self.nodes(k)],
                               lambda k, s: self.basis(k).state_at(s), nodes.shape[0], t)

    def control_values(self, values: np.ndarray, t: np.ndarray,
                       right_closed: bool = False) -> np.ndarray:
        """Evaluate the piecewise control polynomial with Radau-point values (rows, points);
        at a breakpoint, the next segment's polynomial, or with `right_closed` the one
        ending there (whose last Radau point it is)."""
        return self._piecewise(lambda k: values[:, self.points(k)],
                               lambda k, s: self.basis(k).control_at(s), values.shape[0], t,
                               right_closed)

    def _piecewise(self, coefficients, basis, rows: int, t,
                   right_closed: bool = False) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((rows, t.size))
        index = self.segment_of(t, right_closed)
        for k in sorted(set(index.tolist())):  # not np.unique, which imports numpy.ma
            mask = index == k
            s = (t[mask] - self.boundaries[k]) / self.h[k]
            out[:, mask] = coefficients(k) @ basis(k, s).T
        return out

    def fine_times(self, per_segment: int = 10) -> np.ndarray:
        """A grid with `per_segment` points in each segment and tf."""
        s = np.arange(per_segment) / per_segment
        inner = (self.boundaries[:-1, None] + self.h[:, None] * s[None, :]).ravel()
        return np.concatenate([inner, [self.tf]])

    def finer(self, extra_degree: int = 2, max_degree: int = 60) -> Mesh:
        """The mesh a mesh check compares with: every degree raised by `extra_degree`, or,
        where that passes `max_degree`, the segment split in two at its degree. Free
        junctions stay free."""
        breakpoints, degrees, free = [self.t0], [], []
        for k in range(self.segments):
            d = int(self.degrees[k])
            if d + extra_degree <= max_degree:
                degrees.append(d + extra_degree)
            else:
                breakpoints.append(self.boundaries[k] + self.h[k] / 2)
                degrees += [d, d]
            breakpoints.append(self.boundaries[k + 1])
            if k + 1 in self.free:
                free.append(len(breakpoints) - 1)
        return Mesh(breakpoints, degrees, free)

    def interpolate(self, Z: np.ndarray, U: np.ndarray, other: Mesh
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Node values (Z on the state nodes, U on the collocation points) of this mesh's
        piecewise polynomials at the nodes of `other`: a warm start on another mesh. A
        collocation point on a breakpoint of this mesh takes the control of the segment
        it ends, as its own Radau point there would: across a switch on a junction the
        next segment's value would be the other bound."""
        return self.state_values(Z, other.node_times), \
            self.control_values(U, np.clip(other.collocation_times, self.t0, self.tf),
                                right_closed=True)
