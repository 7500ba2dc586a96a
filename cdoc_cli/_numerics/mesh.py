"""The mesh every scheme is transcribed on, free of any scheme's node layout.

A mesh is breakpoints t0 = b_0 < b_1 < ... < b_N = tf, a degree d_k per segment (the
scheme's order of approximation there: a Radau segment has d_k collocation points) and
the free junctions. Where a scheme puts its unknowns on it, and the polynomials through
them, is the scheme's `Layout` (layout.py; radau_basis.RadauLayout for Radau).
"""

from __future__ import annotations

import numpy as np


class Mesh:
    """hp mesh on [t0, tf]: breakpoints and a degree for each segment (non-uniform and of
    mixed degree in general; `Mesh.uniform` makes the equal-interval, single-degree one).

    `free` names interior breakpoints (by index, 1..N-1) that are junctions: the NLP
    moves each within its neighbouring segments, so a switch of the control between its
    bounds lands on a breakpoint (`corners.place_junctions`). Here they are where they
    were guessed or solved.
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

    def spanned(self, t0: float, tf: float) -> Mesh:
        """The same mesh mapped onto [t0, tf], each breakpoint at its fraction of the
        horizon (a free start and end move the span, not the layout)."""
        t0, tf = float(t0), float(tf)
        if t0 == self.t0:
            return self.rescaled(tf)
        fractions = (self.boundaries - self.t0) / (self.tf - self.t0)
        breakpoints = t0 + (tf - t0) * fractions
        breakpoints[0], breakpoints[-1] = t0, tf
        return self.with_breakpoints(breakpoints)

    def with_breakpoints(self, breakpoints) -> Mesh:
        """The same segments, degrees and junctions with the breakpoints moved (a solve
        that placed its free junctions)."""
        return Mesh(breakpoints, self.degrees, self.free)

    @property
    def uniform_degree(self) -> int | None:
        """The degree of every segment, or None for a mixed-degree mesh."""
        return int(self.degrees[0]) if np.all(self.degrees == self.degrees[0]) else None

    @property
    def points(self) -> int:
        """sum(d_k): a Radau scheme's collocation points."""
        return int(self.degrees.sum())

    def describe(self) -> str:
        d = self.uniform_degree
        shape = f"degree {d}" if d is not None else \
            f"degrees {self.degrees.min()}..{self.degrees.max()}"
        junctions = f", {len(self.free)} free junction{'s' * (len(self.free) > 1)}" \
            if self.free else ""
        return (f"{self.segments} segments x {shape} = {self.points} collocation "
                f"points{junctions}")

    def segment_of(self, t: np.ndarray, right_closed: bool = False) -> np.ndarray:
        """Index of the segment holding each time: a boundary belongs to the next one, or
        with `right_closed` to the one it ends (as a Radau point does)."""
        return segment_of(self.boundaries, t, right_closed)

    def fine_times(self, per_segment: int = 10) -> np.ndarray:
        """A grid with `per_segment` points in each segment and tf."""
        s = np.arange(per_segment) / per_segment
        inner = (self.boundaries[:-1, None] + self.h[:, None] * s[None, :]).ravel()
        return np.concatenate([inner, [self.tf]])

    def finer(self, extra_degree: int = 2, max_degree: int = 60) -> Mesh:
        """Every degree raised by `extra_degree`, or, where that passes `max_degree`, the
        segment split in two at its degree (the mesh a p-scheme's check compares with).
        Free junctions stay free."""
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


def segment_of(boundaries: np.ndarray, t, right_closed: bool = False) -> np.ndarray:
    """Index of the interval of `boundaries` holding each time: a boundary belongs to the
    next one, or with `right_closed` to the one it ends."""
    if right_closed:  # within rounding of a boundary (b_k + h_k r_d) is at it
        t = np.asarray(t, dtype=float) - 1e-13 * (boundaries[-1] - boundaries[0])
    index = np.searchsorted(boundaries, t, side="right")
    return np.clip(index - 1, 0, boundaries.size - 2)
