"""An open-loop control as a signal of time: the collocation polynomial of a solution.

On segment k of its mesh the signal is the degree d_k - 1 Lagrange polynomial through its
values at the segment's Radau points (evaluated at the segment's start too, which is not
a Radau point); it may jump at the breakpoints. Outside [t0, tf] it holds its value at the
nearer end, u(t0) before and u(tf) after: a replay that runs past tf sees the last value.
Every replay takes a signal; none re-derives the layout of the values on the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collocation import Mesh


@dataclass(frozen=True)
class ControlSignal:
    """u(t), m rows, piecewise polynomial over `mesh.boundaries`."""

    mesh: Mesh
    values: np.ndarray  # (m, collocation points): the values at the Radau points

    def __post_init__(self):
        values = np.atleast_2d(np.asarray(self.values, dtype=float))
        if values.shape[1] != self.mesh.collocation_count:
            raise ValueError(f"a control on this mesh has {self.mesh.collocation_count} "
                             f"values per row, got {values.shape[1]}")
        object.__setattr__(self, "values", values)

    @property
    def breakpoints(self) -> np.ndarray:
        return self.mesh.boundaries

    @property
    def t0(self) -> float:
        return self.mesh.t0

    @property
    def tf(self) -> float:
        return self.mesh.tf

    def __call__(self, t) -> np.ndarray:
        """u at the times t, (m, len(t)); held constant beyond [t0, tf]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t0, self.tf)
        return self.mesh.control_values(self.values, t)

    def __reduce__(self):
        """Pickled as its mesh's record and the values (worker tasks carry signals)."""
        return _signal, (self.mesh.record(), self.values)

    def segment(self, k: int) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(values (m, d_k), Radau points on [0, 1], start, width) of segment k: what a
        replay needs to evaluate u inside the segment as values @ basis(s)."""
        mesh = self.mesh
        return (self.values[:, mesh.points(k)], mesh.basis(k).radau,
                float(mesh.boundaries[k]), float(mesh.h[k]))


def _signal(record, values) -> ControlSignal:
    return ControlSignal(Mesh.from_record(record), values)
