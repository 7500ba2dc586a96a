"""Where a replay stops trusting itself, the same for every replay (adaptive, fast,
compiled, closed loop): a draw is `diverged` when its integration passes its budget of
evaluations, when its steps shrink to nothing, when the alpha's time budget runs out
(`_numerics.deadline`), or when a state leaves the trusted region around the nominal
path (`TrustRegion`: DIVERGENCE_FACTOR times 1 + the largest |x_i| the nominal path
reaches), however finite its numbers still are (docs/problem-format.md, draw status).
"""

from __future__ import annotations

import numpy as np

from .._numerics import deadline

# Evaluations of the dynamics one replay may take: EVALUATIONS_BASE + EVALUATIONS_PER_SEGMENT
# a segment of the mesh (the nominal replays of problems/ take 30-130 a segment: Zermelo
# 33, Goddard 82, the hang glider 133); past it the draw is `diverged` (a pole of the cost,
# a state oscillating ever faster, a stiff closed loop), never an endless run.
EVALUATIONS_BASE = 20_000
EVALUATIONS_PER_SEGMENT = 1_000
# ...and a replay whose time advances less than STALL_FRACTION of the segment's width over
# STALL_EVALUATIONS evaluations (steps of 1e-9 of it: a pole of the cost) stops at once.
STALL_EVALUATIONS = 1_000
STALL_FRACTION = 1e-7
# A state farther than this many times (1 + the largest |x_i| of the nominal path) from
# zero is not a flight the replay can be trusted on: a fixed-step replay gone unstable
# (x = 4e109 where the nominal stays below 2), a finite escape time.
DIVERGENCE_FACTOR = 1e6


class Meter:
    """The evaluations one replay may still take; `segment(width)` counts those of one
    segment, watching for steps that shrink to nothing and for the alpha's deadline."""

    def __init__(self, segments: int, what: str = "replay"):
        self.what = what
        self.left = EVALUATIONS_BASE + EVALUATIONS_PER_SEGMENT * segments

    def segment(self, width: float):
        """tick(t), to call at every evaluation on a segment of this width: raises
        FloatingPointError (deadline.OutOfTime for the time budget) to end the replay.
        The deadline is asked here, at the segment's start, and every STALL_EVALUATIONS."""
        deadline.check(f"the {self.what}")
        scale = STALL_FRACTION * float(width)
        since: list[float] = []  # the time of the last checkpoint
        count = [0]  # evaluations since it

        def tick(t: float) -> None:
            self.left -= 1
            if self.left < 0:
                raise FloatingPointError(f"{self.what} stopped: it needed more evaluations "
                                         f"than a replay may take ({EVALUATIONS_BASE:,} + "
                                         f"{EVALUATIONS_PER_SEGMENT:,} a segment)")
            count[0] += 1
            if count[0] >= STALL_EVALUATIONS:
                if since and abs(t - since[0]) <= scale:
                    raise FloatingPointError(f"{self.what} stopped: its steps shrank to "
                                             f"nothing near t = {t:.6g} (a pole or a "
                                             "singularity)")
                since[:], count[0] = [t], 0
                deadline.check(f"the {self.what}")
        return tick


class TrustRegion:
    """|x_i| <= DIVERGENCE_FACTOR (1 + max over the nominal path of |x_i|) per state."""

    def __init__(self, nominal_path: np.ndarray):
        path = np.asarray(nominal_path, dtype=float)
        path = path.reshape(path.shape[0], -1)
        with np.errstate(invalid="ignore"):
            largest = np.nanmax(np.where(np.isfinite(path), np.abs(path), np.nan), axis=1,
                                initial=0.0)
        self.bounds = DIVERGENCE_FACTOR * (1.0 + largest)

    def outside(self, x: np.ndarray) -> np.ndarray:
        """Per column of x (n, S): whether some state is outside (an infinite one is; NaN,
        a replay that has no state to give, is left to the caller)."""
        x = np.asarray(x, dtype=float).reshape(self.bounds.size, -1)
        with np.errstate(invalid="ignore"):
            return np.any(np.abs(x) > self.bounds[:, None], axis=0)
