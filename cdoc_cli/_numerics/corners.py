"""Switches of a solution on breakpoints: where a control switches between its bounds (a
bang-bang arc), a free junction (`Mesh.free`) is placed, and the NLP then locates the
switch itself (RadauTranscription moves each free junction within its neighbours). The
polynomials on either side are smooth, so the switch costs a few nodes instead of the
hundreds of ever smaller segments an h-refinement spends smearing it (Liu, Hager and Rao
2015 detect such points and put mesh points on them; here the junction's time is also an
unknown, as a switch time is in a phase method).

A switch is seen where a control goes from an arc on one bound (MIN_ARC points at least,
within ACTIVE relative to 1 + |bound|) to an arc on the other, between two consecutive
collocation points or through a few points between them inside one or two segments (a
switch smeared by the polynomial); it is estimated where the polynomial crosses the
middle of the bounds. A switch with a breakpoint between its two points has its junction
already; otherwise the nearest breakpoint within NEAR of it moves onto it, or the segment
is split there.

Only switches. Junctions where a control enters or leaves a bound from an interior arc
were tried and hurt. At a kink (a continuous exit) the cost hardly depends on where the
junction is, and the NLP puts it where the discretisation flatters J (the damped plant of
tests/test_junctions.py: 6e-5 below its optimum). Where the control jumps onto a
singular arc, the direct method's control rings (the cost hardly depends on it), and the
NLP drags the junction along pass after pass (the desensitized minimum-time double
integrator at alpha = 2). Those corners are left to h-refinement, the degree + 2 check
and the replay of the control held to its bounds (Refinement).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import Mesh

ACTIVE = 1e-4  # a value this close to a bound (relative to 1 + |bound|) is on it
MIN_ARC = 2  # collocation points on a bound that make an arc (one alone is ringing)
NEAR = 0.1  # a breakpoint within this share of its segment moves onto a corner
MAX_JUNCTIONS = 24  # more corners than this is chattering, left to h-refinement


@dataclass(frozen=True)
class Corner:
    """Where a value changes class: between the points at `after` and `before`, best
    estimated at `at`."""

    after: float
    before: float
    at: float


def bound_classes(values: np.ndarray, lower: float, upper: float) -> np.ndarray:
    """+1 on the upper bound, -1 on the lower bound, 0 between."""
    classes = np.zeros(values.size, dtype=int)
    if np.isfinite(upper):
        classes[values >= upper - ACTIVE * (1.0 + abs(upper))] = 1
    if np.isfinite(lower):
        classes[values <= lower + ACTIVE * (1.0 + abs(lower))] = -1
    return classes


def class_runs(classes: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of equal classes."""
    edges = np.flatnonzero(np.diff(classes)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges - 1, [classes.size - 1]])
    return list(zip(starts.tolist(), ends.tolist()))


def corners_of(times: np.ndarray, values: np.ndarray, lower: float, upper: float,
               mesh: Mesh, polynomial) -> list[Corner]:
    """The switches of one value sampled at `times` (its collocation points) on `mesh`
    between its two bounds; `polynomial(t)` evaluates it between the points."""
    classes = bound_classes(values, lower, upper)
    if not np.any(classes == 1) or not np.any(classes == -1):
        return []
    runs = class_runs(classes)
    segment = mesh.segment_of(times, right_closed=True)
    corners: list[Corner] = []
    middle = 0.5 * (lower + upper)
    def arc(run: tuple[int, int]) -> bool:  # on a bound for MIN_ARC points at least
        return classes[run[0]] != 0 and run[1] - run[0] + 1 >= MIN_ARC

    for index in range(1, len(runs)):
        previous, (first, last) = runs[index - 1], runs[index]
        if not arc(previous):
            continue
        if arc(runs[index]) and classes[previous[1]] * classes[first] == -1:
            after, before = times[previous[1]], times[first]  # straight from bound to bound
        elif (classes[first] == 0 and index + 1 < len(runs) and arc(runs[index + 1])
              and segment[last] - segment[first] <= 1
              and classes[previous[1]] * classes[runs[index + 1][0]] == -1):
            after, before = times[previous[1]], times[runs[index + 1][0]]  # smeared
        else:
            continue
        corners.append(Corner(after, before, _crossing(polynomial, after, before, middle)))
    return corners


def _crossing(polynomial, start: float, end: float, level: float) -> float:
    """The first time in (start, end) where the polynomial crosses `level` (on a grid of
    64, then linear between the two points around it); the middle where it does not."""
    grid = np.linspace(start, end, 65)
    values = polynomial(grid) - level
    change = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))
    if not change.size:
        return 0.5 * (start + end)
    i = int(change[0])
    a, b = values[i], values[i + 1]
    return float(grid[i] + (grid[i + 1] - grid[i]) * a / (a - b)) if a != b else \
        float(grid[i])


def solution_corners(problem, solution) -> list[Corner]:
    """Every switch of the controls between their bounds, in time order."""
    mesh, corners = solution.mesh, []
    times = solution.layout.control_times
    for i in range(problem.m):
        if np.isfinite(problem.control_lower[i]) and np.isfinite(problem.control_upper[i]):
            corners += corners_of(times, solution.U[i],
                                  problem.control_lower[i], problem.control_upper[i], mesh,
                                  lambda t, i=i: solution.control(t)[i])
    return sorted(corners, key=lambda c: c.at)


def place_junctions(problem, solution) -> Mesh:
    """The solution's mesh with a free junction on each of its corners (and no other):
    the mesh itself where they are already there."""
    mesh = solution.mesh
    corners = solution_corners(problem, solution)
    if len(corners) > MAX_JUNCTIONS:
        corners = []
    breakpoints = list(mesh.boundaries)
    degrees = list(mesh.degrees)
    free: set[float] = set()  # the junctions' times
    for corner in corners:
        inside = [b for b in breakpoints[1:-1] if corner.after <= b <= corner.before]
        if inside:  # a breakpoint between its two points: the junction is there
            free.add(min(inside, key=lambda b: abs(b - corner.at)))
            continue
        k = int(np.searchsorted(breakpoints, corner.at, side="right") - 1)
        k = min(max(k, 0), len(degrees) - 1)
        start, end = breakpoints[k], breakpoints[k + 1]
        width = end - start
        if corner.at - start <= NEAR * width and k > 0 and start not in free:
            breakpoints[k] = corner.at
            free.add(corner.at)
        elif end - corner.at <= NEAR * width and k + 1 < len(degrees) and end not in free:
            breakpoints[k + 1] = corner.at
            free.add(corner.at)
        elif NEAR * width < corner.at - start and NEAR * width < end - corner.at:
            breakpoints.insert(k + 1, corner.at)
            degrees.insert(k + 1, degrees[k])
            free.add(corner.at)
    indices = [j for j, b in enumerate(breakpoints) if b in free and 0 < j < len(degrees)]
    placed = Mesh(breakpoints, degrees, indices)
    return mesh if placed == mesh else placed
