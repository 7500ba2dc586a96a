"""Where a solution is not accurate enough, a better mesh: the ph strategy of Patterson,
Hager and Rao (2015), kept apart from the estimate (`accuracy`) that drives it.

A segment whose error e exceeds the tolerance needs about P = ceil(log(e / tol) / log(d))
more collocation points (the error of a smooth solution falls like d^-P). Where the
degree d + P stays within `max_degree` the segment keeps its interval and gets the higher
degree; otherwise the solution is not smooth there (a corner, an active bound) and the
segment is split into max(2, ceil((d + P) / min_degree)) equal parts of `min_degree`.
Segments that meet the tolerance are kept as they are, and free junctions stay free.
"""

from __future__ import annotations

import math

import numpy as np

from .mesh import Mesh

MIN_DEGREE = 3
MAX_DEGREE = 12


def next_mesh(mesh: Mesh, errors: np.ndarray, tolerance: float,
              min_degree: int = MIN_DEGREE, max_degree: int = MAX_DEGREE) -> Mesh | None:
    """The refined mesh, or None when every segment already meets `tolerance`."""
    if np.all(errors <= tolerance):
        return None
    breakpoints, degrees, free = [mesh.t0], [], []
    for k in range(mesh.segments):
        d, e = int(mesh.degrees[k]), float(errors[k])
        start, end = float(mesh.boundaries[k]), float(mesh.boundaries[k + 1])
        if k in mesh.free:
            free.append(len(breakpoints) - 1)  # this segment's start, already appended
        if e <= tolerance:
            breakpoints.append(end)
            degrees.append(d)
            continue
        wanted = d + max(1, math.ceil(math.log(e / tolerance) / math.log(max(d, 2)))) \
            if math.isfinite(e) else max_degree + 1
        if wanted > max_degree:
            parts = max(2, math.ceil(min(wanted, 10 * max_degree) / min_degree))
            breakpoints += list(np.linspace(start, end, parts + 1)[1:])
            degrees += [min_degree] * parts
        else:
            breakpoints.append(end)
            degrees.append(wanted)
    breakpoints[-1] = mesh.tf
    return Mesh(breakpoints, degrees, free)
