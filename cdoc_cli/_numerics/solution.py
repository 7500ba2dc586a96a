"""A solved alpha: what a transcription returns and every study, table and replay reads."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .control_signal import ControlSignal
from .layout import Layout
from .mesh import Mesh


@dataclass(frozen=True)
class Solution:
    """One solved alpha on its own mesh: node values and what the sweep table reports.
    Made once; a refined, judged or re-timed solution is a new one (`dataclasses.replace`)."""

    alpha: float
    status: str
    layout: Layout  # the scheme's unknowns on the solution's own mesh
    Z: np.ndarray  # (n + extra, nodes) states [x, extra] at layout.node_times
    U: np.ndarray  # (m, points) controls at layout.control_times
    J: float
    J_s: float
    sensitivity: float
    iterations: int
    solve_s: float
    n: int = 0  # the original states are the first n rows of Z
    functions_s: float = float("nan")  # of solve_s, the time IPOPT spent in the NLP's functions
    nlp_mesh: Mesh | None = None  # the NLP's reference mesh, where it is not `mesh`
    mu0: np.ndarray = field(default_factory=lambda: np.zeros(0))  # dJ/dp at p0, set once
    # per parameter, how far mu_q(t0) is from the replayed control's dJ/dp_q (forward
    # sensitivities, _replay/gradient.py), relative (Refinement._mu0_error); empty where
    # not judged (a method without co-states, a solve that did not converge)
    mu0_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    error_estimate: float = float("nan")  # largest relative state error (accuracy.py)
    return_status: str = ""
    message: str = ""  # for a failed solve: where it went wrong
    from_cache: bool = False  # read back from the results folder, not solved in this run
    warm: dict = field(default_factory=dict, repr=False)  # x, lam_x, lam_g to restart from
    bounds: dict | None = field(default=None, repr=False)  # the polish's, where it removed some

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def mesh(self) -> Mesh:
        """The solution's own time grid."""
        return self.layout.mesh

    @property
    def tf(self) -> float:
        """The final time: fixed, or solved for (free final time)."""
        return self.mesh.tf

    @property
    def reference_mesh(self) -> Mesh:
        """The mesh of the NLP this solution came from (a warm start needs the same)."""
        return self.mesh if self.nlp_mesh is None else self.nlp_mesh

    @property
    def converged(self) -> bool:
        """IPOPT found an optimum on this mesh (accurate to the tolerance or not)."""
        return self.status in ("solved", "inaccurate")

    @property
    def control(self) -> ControlSignal:
        """The open-loop control u(t): the scheme's interpolant of U on this mesh."""
        return self.layout.control(self.U)

    @property
    def x0(self) -> np.ndarray:
        """x(t0): the fixed values where the problem fixes them (held exactly by IPOPT),
        the solved ones where it leaves them free; every replay starts here."""
        return self.Z[:self.n, 0].copy()

    def states_at(self, t) -> np.ndarray:
        """The augmented states [x, extra] at times t through the scheme's interpolant."""
        return self.layout.state_values(self.Z, t)

    def controls_at(self, t) -> np.ndarray:
        return self.control(t)
