"""Mesh sequencing: a first solve on a large mesh started from a coarse mesh's solution.

IPOPT's iterations from a guess grow with the mesh (the quadrotor of benchmarks/: 14,
18, 40, 34 and 101 at 25, 50, 100, 200 and 400 segments, issue 25), while a start
interpolated from the optimum of a mesh a quarter the size needs few. So a mesh of
SEQUENCE_FROM segments or more is first solved on every SEQUENCE_FACTOR-th breakpoint
(itself sequenced in turn), and the large mesh starts from that solution. The answer is
the large mesh's own optimum either way; where the coarse solve or the start from it
fails, the large mesh is solved from the guess as before. The large mesh's start goes to
its cold solver: a solver of its own (as refinement's capped one) would cost another
build, 0.46 s on lqr_b's 200 x 4, for a solve of 0.03 s.
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh
from .solution import Solution
from .transcription import Nlps

SEQUENCE_FROM = 80  # segments from which a first solve starts from a coarser mesh
SEQUENCE_FACTOR = 4  # the coarser mesh keeps every fourth breakpoint


def coarser(mesh: Mesh) -> Mesh | None:
    """Every SEQUENCE_FACTOR-th breakpoint of `mesh` (tf kept), each new segment of the
    highest degree it merges; None for a mesh below SEQUENCE_FROM segments or with free
    junctions (a mesh refinement placed, which is never solved first)."""
    if mesh.segments < SEQUENCE_FROM or mesh.free:
        return None
    keep = np.unique(np.r_[np.arange(0, mesh.segments, SEQUENCE_FACTOR), mesh.segments])
    degrees = [int(mesh.degrees[a:b].max()) for a, b in zip(keep[:-1], keep[1:])]
    return Mesh(mesh.boundaries[keep], degrees)


def first_solve(nlps: Nlps, alpha: float) -> Solution:
    """The first NLP's mesh solved at `alpha` with no solution to start from: through the
    coarser meshes where it is large (the NLP of each intermediate one built as an MX
    graph, cheap to build for a mesh solved once), from the guess otherwise."""
    transcription = nlps.first
    return _solved(nlps, transcription.mesh, alpha, transcription)


def _solved(nlps: Nlps, mesh: Mesh, alpha: float, transcription=None) -> Solution:
    transcription = transcription or nlps.on(mesh, graph="MX")
    coarse_mesh = coarser(mesh)
    if coarse_mesh is not None:
        coarse = _solved(nlps, coarse_mesh, alpha)
        if coarse.converged:  # the cold solver, from the coarse optimum
            started = transcription.solve(alpha, start=transcription.start_from(coarse))
            if started.converged:
                return started
    return transcription.solve(alpha)
