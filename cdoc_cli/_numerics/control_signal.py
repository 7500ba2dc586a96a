"""An open-loop control as a signal of time: piecewise polynomial over breakpoints.

On segment k the signal is the Lagrange polynomial through its values at the segment's
own points s in [0, 1] (`Pieces.nodes[k]`): one point makes it constant there (a hold),
two at the ends linear, a Radau segment's points its collocation polynomial. It may jump
at the breakpoints. Outside [t0, tf] it holds its value at the nearer end, u(t0) before
and u(tf) after: a replay that runs past tf sees the last value. Every replay takes a
signal; none knows which scheme or law made it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lagrange import lagrange_matrix
from .mesh import segment_of


class Pieces:
    """Where a piecewise-polynomial signal's values sit: breakpoints and, per segment, the
    points of [0, 1] its polynomial interpolates."""

    def __init__(self, breakpoints, nodes):
        self.boundaries = np.asarray(breakpoints, dtype=float).ravel()
        self.segments = self.boundaries.size - 1
        self.nodes = tuple(np.asarray(points, dtype=float).ravel() for points in nodes)
        if self.segments < 1 or len(self.nodes) != self.segments or \
                not np.all(np.diff(self.boundaries) > 0):
            raise ValueError("a signal needs increasing breakpoints and points per segment")
        self.t0, self.tf = float(self.boundaries[0]), float(self.boundaries[-1])
        self.h = np.diff(self.boundaries)
        self.offsets = np.concatenate([[0], np.cumsum([p.size for p in self.nodes])])
        self.count = int(self.offsets[-1])
        self._key = (self.boundaries.tobytes(), tuple(p.tobytes() for p in self.nodes))

    @classmethod
    def held(cls, breakpoints) -> Pieces:
        """Constant on each segment (its value at the segment's start)."""
        return cls(breakpoints, [np.zeros(1)] * (len(breakpoints) - 1))

    @classmethod
    def linear(cls, breakpoints) -> Pieces:
        """Linear on each segment, through its two ends."""
        return cls(breakpoints, [np.array([0.0, 1.0])] * (len(breakpoints) - 1))

    def __eq__(self, other) -> bool:
        return isinstance(other, Pieces) and self._key == other._key

    def __hash__(self) -> int:
        return hash(self._key)

    def points(self, k: int) -> slice:
        """The columns of segment k's values."""
        return slice(int(self.offsets[k]), int(self.offsets[k + 1]))

    def basis(self, k: int, s) -> np.ndarray:
        """Segment k's Lagrange basis at the fractions s: (len(s), its points)."""
        return lagrange_matrix(self.nodes[k], s)

    def segment_of(self, t, right_closed: bool = False) -> np.ndarray:
        return segment_of(self.boundaries, t, right_closed)

    def describe(self) -> str:
        sizes = sorted({p.size for p in self.nodes})
        each = f"{sizes[0]}" if len(sizes) == 1 else f"{sizes[0]}..{sizes[-1]}"
        return f"{self.segments} pieces of {each} points"

    def record(self) -> dict:
        return {"breakpoints": [float(b) for b in self.boundaries],
                "nodes": [[float(s) for s in p] for p in self.nodes]}

    @classmethod
    def from_record(cls, record: dict) -> Pieces:
        return cls(record["breakpoints"], record["nodes"])


@dataclass(frozen=True)
class ControlSignal:
    """u(t), m rows, piecewise polynomial over `pieces.boundaries`."""

    pieces: Pieces
    values: np.ndarray  # (m, pieces.count): the values at every segment's points

    def __post_init__(self):
        values = np.atleast_2d(np.asarray(self.values, dtype=float))
        if values.shape[1] != self.pieces.count:
            raise ValueError(f"a control on these pieces has {self.pieces.count} "
                             f"values per row, got {values.shape[1]}")
        object.__setattr__(self, "values", values)

    @property
    def breakpoints(self) -> np.ndarray:
        return self.pieces.boundaries

    @property
    def t0(self) -> float:
        return self.pieces.t0

    @property
    def tf(self) -> float:
        return self.pieces.tf

    def __call__(self, t, right_closed: bool = False) -> np.ndarray:
        """u at the times t, (m, len(t)); held constant beyond [t0, tf]. At a breakpoint,
        the next segment's polynomial, or with `right_closed` the one ending there."""
        pieces = self.pieces
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t0, self.tf)
        out = np.empty((self.values.shape[0], t.size))
        index = pieces.segment_of(t, right_closed)
        for k in sorted(set(index.tolist())):  # not np.unique, which imports numpy.ma
            mask = index == k
            s = (t[mask] - pieces.boundaries[k]) / pieces.h[k]
            out[:, mask] = self.values[:, pieces.points(k)] @ pieces.basis(k, s).T
        return out

    def __reduce__(self):
        """Pickled as its pieces' record and the values (worker tasks carry signals)."""
        return _signal, (self.pieces.record(), self.values)

    def segment(self, k: int) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(values (m, points), the points on [0, 1], start, width) of segment k: what a
        replay needs to evaluate u inside the segment as values @ basis(s)."""
        pieces = self.pieces
        return (self.values[:, pieces.points(k)], pieces.nodes[k],
                float(pieces.boundaries[k]), float(pieces.h[k]))


def _signal(record, values) -> ControlSignal:
    return ControlSignal(Pieces.from_record(record), values)
