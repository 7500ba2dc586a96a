"""How accurate a Radau solution is, without a reference: an error estimate per segment.

The estimate of GPOPS-II (Patterson, Hager and Rao 2015; Liu, Hager and Rao 2015): on
segment k of degree d_k take the M = d_k + 1 flipped Radau points, evaluate the solution's
state and control polynomials there, and integrate the dynamics at those values from the
segment's start with the M-point integration matrix. Where the collocation polynomial
solves the differential equation the two agree; their difference, relative to
1 + the largest |z| on the segment, estimates the error of the states between and beyond
the collocation points. Every augmented state counts (x and the co-states or
sensitivities), because dJ/dp is read from them. Nothing is integrated as an initial
value problem, so unstable co-state directions do not blow the estimate up.

The NLP holds state bounds and path constraints at the nodes only; between them a
solution can cut a corner of an active constraint and look better than the optimum. So
the estimate of a segment also counts how far its polynomials leave the bounds and path
constraints at the same points, relative to 1 + the size of the bound (for a control
bound, times the segment's share of the horizon: what its overshoot moves the states by);
control bounds are also checked on a dense grid of 4 d + 1 points, both ends included.

None of that sees a switch of the control smeared inside a segment when the polynomials
stay within bounds: the states then follow the smeared control exactly. Where a solution
touches an inequality, Refinement.degree_check solves it again with every degree raised by 2
and compares J (`DegreeCheck`, `control_gaps`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre

from .._model.augmented import Desensitized
from .accuracy import DENSE_PER_DEGREE, Accuracy
from .lagrange import lagrange_matrix
from .radau_basis import radau_layout, radau_points, segment_basis
from .solution import Solution


@lru_cache(maxsize=64)
def integration_matrix(points: int) -> tuple[np.ndarray, np.ndarray]:
    """(r, I) for the `points` flipped Radau points r on (0, 1]: I[j, l] is the integral
    from 0 to r_j of the Lagrange basis polynomial l through r (exact: Gauss-Legendre)."""
    r = radau_points(points)
    gauss_x, gauss_w = legendre.leggauss(points + 1)
    I = np.empty((points, points))
    for j, end in enumerate(r):
        s = end * (gauss_x + 1.0) / 2.0
        I[j] = lagrange_matrix(r, s).T @ (gauss_w * end / 2.0)
    return r, I


def estimate(augmented: Desensitized, solution: Solution, p0: np.ndarray) -> Accuracy:
    """The relative error estimate of every segment of `solution` (at the parameters p0)."""
    mesh, Z, U = solution.mesh, solution.Z, solution.U
    offsets = radau_layout(mesh).offsets
    errors = np.zeros(mesh.segments)
    worst = np.zeros(mesh.segments, dtype=int)
    dynamics = augmented.dynamics_function()
    for degree in sorted(set(mesh.degrees.tolist())):  # np.unique imports numpy.ma: 6 ms
        segments = np.flatnonzero(mesh.degrees == degree)
        basis = segment_basis(int(degree))
        r, I = integration_matrix(int(degree) + 1)
        starts = offsets[segments]
        node_index = starts[:, None] + np.arange(degree + 1)[None, :]  # (K, d + 1)
        point_index = starts[:, None] + np.arange(degree)[None, :]  # (K, d)
        nodes = Z[:, node_index]  # (nz, K, d + 1)
        z_at = np.einsum("ikj,jm->ikm", nodes, basis.state_at(r).T)  # (nz, K, M)
        u_at = np.einsum("ikj,jm->ikm", U[:, point_index], basis.control_at(r).T)
        h = mesh.h[segments]
        t_at = mesh.boundaries[segments][:, None] + h[:, None] * r[None, :]  # (K, M)
        columns = z_at.shape[1] * z_at.shape[2]
        mapped = dynamics.map(columns)
        f = np.asarray(mapped(z_at.reshape(Z.shape[0], -1), u_at.reshape(U.shape[0], -1),
                              np.tile(p0[:, None], (1, columns)),
                              t_at.reshape(1, -1))[0]).reshape(z_at.shape)
        integrated = nodes[:, :, :1] + h[None, :, None] * np.einsum("jl,ikl->ikj", I, f)
        scale = 1.0 + np.max(np.abs(nodes), axis=2)  # (nz, K)
        relative = np.max(np.abs(integrated - z_at), axis=2) / scale  # (nz, K)
        relative[~np.isfinite(relative)] = np.inf
        errors[segments] = np.max(relative, axis=0)
        worst[segments] = np.argmax(relative, axis=0)
        # bounds are checked at the segment's start too: not a collocation point, so a
        # control polynomial leaving its bound there is seen nowhere else (issue 23)
        start = np.zeros(1)
        z_start = np.einsum("ikj,jm->ikm", nodes, basis.state_at(start).T)
        u_start = np.einsum("ikj,jm->ikm", U[:, point_index], basis.control_at(start).T)
        violation = _violations(augmented, np.concatenate([z_start, z_at], axis=2),
                                np.concatenate([u_start, u_at], axis=2),
                                np.concatenate([mesh.boundaries[segments][:, None], t_at],
                                               axis=1), p0,
                                h / (mesh.tf - mesh.t0))  # (K,)
        # and every control polynomial on a dense grid of the segment, both ends included:
        # between the points it can pass its bound (a bound exit just after a breakpoint)
        violation = np.maximum(violation, _control_excess(
            augmented.problem, _dense_controls(U, point_index, int(degree)),
            h / (mesh.tf - mesh.t0)))
        outside = violation > errors[segments]
        errors[segments] = np.maximum(errors[segments], violation)
        worst[segments[outside]] = -1  # a bound or path constraint, not a state
    return Accuracy(errors=errors, worst_state=worst)


def _dense_controls(U: np.ndarray, point_index: np.ndarray, degree: int) -> np.ndarray:
    """The control polynomials of the segments whose points are `point_index` (K, d) at
    DENSE_PER_DEGREE d + 1 equally spaced points of each, both ends: (m, K, S)."""
    dense = np.linspace(0.0, 1.0, DENSE_PER_DEGREE * degree + 1)
    return np.einsum("ikj,jm->ikm", U[:, point_index],
                     segment_basis(degree).control_at(dense).T)


def _control_excess(problem, u_at: np.ndarray, share: np.ndarray) -> np.ndarray:
    """Per segment, the largest excess of a control over its bounds at the points of
    u_at (m, K, S), relative to 1 + |bound|, times the segment's share of the horizon."""
    worst = np.zeros(u_at.shape[1])
    for i in range(u_at.shape[0]):
        for bound, sign in ((problem.control_upper[i], 1.0), (problem.control_lower[i], -1.0)):
            if np.isfinite(bound):
                excess = sign * (u_at[i] - bound) / (1.0 + abs(bound))
                worst = np.maximum(worst, share * np.max(excess, axis=1))
    return np.maximum(worst, 0.0)


def _violations(augmented: Desensitized, z_at: np.ndarray, u_at: np.ndarray,
                t_at: np.ndarray, p0: np.ndarray, share: np.ndarray) -> np.ndarray:
    """Per segment, the largest relative violation of a state bound, a path constraint or
    a margin's row (the tightened limit, margins.py) at the estimate's points (z_at
    (nz, K, M), u_at (m, K, M), t_at (K, M)), and of a control bound times the segment's
    share of the horizon (`share`, (K,)): a control polynomial that overshoots its bound
    inside a segment (a switch smeared by the collocation points) moves the states by its
    excess times its duration, and h-refinement shrinks the duration, not the excess."""
    problem = augmented.problem
    n = problem.n
    x = z_at[:n]
    worst = np.zeros(z_at.shape[1])
    for lower, upper, values, weight in [
            (problem.state_lower, problem.state_upper, x, 1.0),
            (problem.control_lower, problem.control_upper, u_at, share)]:
        for i in range(values.shape[0]):
            for bound, sign in ((upper[i], 1.0), (lower[i], -1.0)):
                if np.isfinite(bound):
                    excess = sign * (values[i] - bound) / (1.0 + abs(bound))
                    worst = np.maximum(worst, weight * np.max(excess, axis=1))
    if problem.path_constraints:
        import casadi as cs

        columns = x.shape[1] * x.shape[2]
        arguments = (x.reshape(n, -1), u_at.reshape(u_at.shape[0], -1),
                     np.tile(p0[:, None], (1, columns)), t_at.reshape(1, -1))
        for constraint in problem.path_constraints:
            g = cs.Function("g", [problem.x, problem.u, problem.p, problem.t],
                            [constraint.expression]).map(columns)
            values = np.asarray(g(*arguments)).reshape(x.shape[1], x.shape[2])
            scale = 1.0 + np.max(np.abs(values))
            excess = np.maximum(values - constraint.upper, constraint.lower - values) / scale
            worst = np.maximum(worst, np.max(excess, axis=1))
    if augmented.robust_path:  # each row <= 0, relative to its size along the segment
        import casadi as cs

        columns = z_at.shape[1] * z_at.shape[2]
        arguments = (z_at.reshape(z_at.shape[0], -1), u_at.reshape(u_at.shape[0], -1),
                     np.tile(p0[:, None], (1, columns)), t_at.reshape(1, -1))
        for _, row in augmented.robust_path:
            h = cs.Function("margin", [augmented.z, problem.u, problem.p, problem.t],
                            [row]).map(columns)
            values = np.asarray(h(*arguments)).reshape(z_at.shape[1], z_at.shape[2])
            scale = 1.0 + np.max(np.abs(values))
            worst = np.maximum(worst, np.max(values, axis=1) / scale)
    return np.maximum(worst, 0.0)
