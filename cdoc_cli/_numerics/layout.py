"""Where a scheme's unknowns sit on a mesh, and the polynomials through them.

Every scheme has one `Layout` per mesh: the times of its state values (the columns of a
solution's Z) and of its control values (the columns of U), the state interpolant, and
the control as a `ControlSignal`. A `Solution` carries the layout it was solved on, so
tables, replays, plots and warm starts read a solution without knowing its scheme.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from .control_signal import ControlSignal
from .mesh import Mesh


class Layout(ABC):
    """One scheme's unknowns on one mesh."""

    mesh: Mesh
    node_times: np.ndarray  # the times of the state values, Z's columns
    control_times: np.ndarray  # the times of the control values, U's columns

    @property
    def node_count(self) -> int:
        return int(self.node_times.size)

    @property
    def control_count(self) -> int:
        return int(self.control_times.size)

    @abstractmethod
    def on(self, mesh: Mesh) -> Layout:
        """The same scheme's layout on another mesh."""

    @abstractmethod
    def state_values(self, Z: np.ndarray, t) -> np.ndarray:
        """The states interpolated from their node values Z (rows, nodes) at the times t."""

    @abstractmethod
    def control(self, U: np.ndarray) -> ControlSignal:
        """The control u(t) of the control values U (rows, control points)."""

    def interpolate(self, Z: np.ndarray, U: np.ndarray, other: Layout
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Node values of this layout's interpolants at the nodes of `other` (a warm start
        on another mesh or scheme). A control point on a breakpoint of this mesh takes the
        control of the segment it ends, as a Radau point there would: across a switch on
        a junction the next segment's value would be the other bound."""
        mesh = self.mesh
        return self.state_values(Z, other.node_times), self.control(U)(
            np.clip(other.control_times, mesh.t0, mesh.tf), right_closed=True)
