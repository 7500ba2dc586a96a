"""Lagrange interpolation on the unit interval: the basis at numbers and at CasADi
symbols, its derivatives and the interpolatory quadrature. Every scheme's polynomials
(radau_basis) and every piecewise-polynomial signal (control_signal) are built on these.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre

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
    """Weights of the interpolatory quadrature on [0, 1] through `nodes` (for the Radau
    points, the Radau rule, exact for polynomials of degree 2d - 2)."""
    gauss_x, gauss_w = legendre.leggauss(nodes.size + 2)
    s = (gauss_x + 1.0) / 2.0
    return lagrange_matrix(nodes, s).T @ (gauss_w / 2.0)
