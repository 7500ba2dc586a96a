"""How accurate a solution is, without a reference, in terms every scheme shares: the
error estimate per segment (`Accuracy`, which each scheme computes its own way: Radau's is
radau_accuracy.estimate), the degree + 2 check's outcome (`DegreeCheck`), and where two
controls differ (`control_gaps`) or a control passes its bounds (`control_excess`), read
from the solutions' control signals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .solution import Solution

DENSE_PER_DEGREE = 4  # control bounds are checked at 4 d + 1 points of a segment


@dataclass
class Accuracy:
    """The estimate of one solution: the largest relative error on each segment."""

    errors: np.ndarray  # (segments,)
    worst_state: np.ndarray  # (segments,) row of the augmented state where it is largest

    @property
    def estimate(self) -> float:
        return float(np.max(self.errors)) if self.errors.size else 0.0

    def worst(self, solution: Solution, names: list[str]) -> str:
        """Where the estimate is largest, in words."""
        k = int(np.argmax(self.errors))
        mesh = solution.mesh
        row = int(self.worst_state[k])
        what = names[row] if row >= 0 else "a bound or path constraint left between nodes"
        return (f"largest on [{mesh.boundaries[k]:.4g}, {mesh.boundaries[k + 1]:.4g}] "
                f"({what})")


@dataclass
class DegreeCheck:
    """The degree + 2 check of a solution (Refinement.degree_check): whether J held, and if
    not, why and where to refine (per segment, `control_gaps`)."""

    holds: bool
    reason: str = ""
    errors: np.ndarray | None = None


def control_gaps(solution: Solution, other: Solution, share: float = 0.1,
                 floor: float = 1e-3) -> np.ndarray:
    """Per segment of `solution`, the largest difference between its control and `other`'s
    (the same alpha on another mesh, times mapped onto it for a free final time), relative
    to 1 + the largest |u|, at 2 d_k + 1 interior points. Segments below `share` of the
    largest gap, or below `floor`, count as 0: refinement goes only where the two
    disagree most and visibly (a smeared switch differs by a good part of its jump).
    When every gap is below `floor`, the floor is dropped: J moved although the controls
    nearly agree (a large control, or an accumulation of state-constraint contacts), and
    the largest gaps are still where the two differ."""
    mesh, there = solution.mesh, other.mesh
    steps = [np.arange(1, 2 * d + 2) / (2 * d + 2) for d in mesh.degrees]
    t = np.concatenate([a + (b - a) * s for a, b, s in
                        zip(mesh.boundaries[:-1], mesh.boundaries[1:], steps)])
    mapped = there.t0 + (t - mesh.t0) * (there.tf - there.t0) / (mesh.tf - mesh.t0)
    scale = 1.0 + np.max(np.abs(solution.U), axis=1, initial=0.0)[:, None]
    gap = np.max(np.abs(solution.control(t) - other.control(mapped)) / scale, axis=0,
                 initial=0.0)
    ends = np.cumsum([s.size for s in steps])
    gaps = np.array([np.max(gap[end - s.size:end]) for end, s in zip(ends, steps)])
    gaps[~np.isfinite(gaps)] = np.inf
    keep = gaps >= share * np.max(gaps, initial=0.0)
    if np.any(keep & (gaps >= floor)):
        keep &= gaps >= floor
    return np.where(keep, gaps, 0.0)


def control_excess(problem, solution: Solution) -> np.ndarray:
    """Per segment, the largest excess of the control signal over its bounds on a dense
    grid (4 d + 1 points of a segment with d control points, both ends), relative to
    1 + |bound|: where a control applied as an actuator would (held to its bounds) is not
    the scheme's interpolant."""
    control = solution.control
    excess = np.zeros(control.pieces.segments)
    for k in range(excess.size):
        values, nodes, _, _ = control.segment(k)
        dense = np.linspace(0.0, 1.0, DENSE_PER_DEGREE * nodes.size + 1)
        u_at = values @ control.pieces.basis(k, dense).T  # (m, S)
        for i in range(u_at.shape[0]):
            for bound, sign in ((problem.control_upper[i], 1.0),
                                (problem.control_lower[i], -1.0)):
                if np.isfinite(bound):
                    excess[k] = max(excess[k], float(np.max(
                        sign * (u_at[i] - bound) / (1.0 + abs(bound)))))
    return np.maximum(excess, 0.0)
