"""Singular arcs: where the problem is affine in a control (the desensitized dynamics,
the running cost and the penalty all linear in it, so H_uu = 0 whatever the
multipliers) and that control stays strictly inside its bounds, minimising H does not
fix it: H_u vanishes on the whole arc and the control is set by the arc's higher
conditions. A direct method's control rings there and refinement spends hundreds of
points on what the cost hardly sees (docs/numerics.md). Found on a solution, each arc is
named in the row's message, so that a slow or `inaccurate` row says why.

An arc is a run of MIN_POINTS collocation points or more, within ACTIVE of neither bound
(corners.py's measure), over at least MIN_SHARE of the horizon and more than two
segments: a switch smeared by one or two polynomials, or over the tiny segments
h-refinement puts around it, is no arc.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from .corners import bound_classes, class_runs

MIN_POINTS = 3
MIN_SHARE = 0.02  # of the horizon


@dataclass(frozen=True)
class Arc:
    control: str
    start: float
    end: float

    def describe(self) -> str:
        return f"{self.control} on [{self.start:.6g}, {self.end:.6g}]"


def affine_controls(augmented) -> list[int]:
    """The controls in which the desensitized problem (z', L, the penalty) is affine: its
    derivative in each of them does not depend on it."""
    problem = augmented.problem
    expressions = cs.vertcat(augmented.z_dot, problem.running, augmented.penalty)
    affine = []
    for i in range(problem.m):
        u_i = problem.u[i]
        if not cs.depends_on(expressions, u_i):
            continue  # a control nothing depends on is the user's to remove, not an arc
        if not cs.depends_on(cs.jacobian(expressions, u_i), u_i):
            affine.append(i)
    return affine


def singular_arcs(problem, solution, affine: list[int]) -> list[Arc]:
    """The arcs of `solution` where a control of `affine` is strictly inside its bounds."""
    mesh = solution.mesh
    times = solution.layout.control_times
    horizon = float(mesh.tf - mesh.t0)
    segment = mesh.segment_of(times, right_closed=True)
    arcs = []
    for i in affine:
        classes = bound_classes(solution.U[i], problem.control_lower[i], problem.control_upper[i])
        for first, last in class_runs(classes):
            if classes[first] != 0 or last - first + 1 < MIN_POINTS:
                continue
            start = float(mesh.t0) if first == 0 else float(times[first - 1])
            end = float(times[last])
            if end - start >= MIN_SHARE * horizon and segment[last] - segment[first] >= 2:
                arcs.append(Arc(problem.controls[i], start, end))
    return sorted(arcs, key=lambda arc: arc.start)


def arcs_note(arcs: list[Arc]) -> str:
    """The row's words for its singular arcs ("" for none)."""
    if not arcs:
        return ""
    return ("singular arc" + ("s" if len(arcs) > 1 else "") + " (H linear in the "
            "control, the control inside its bounds): " +
            ", ".join(arc.describe() for arc in arcs))
