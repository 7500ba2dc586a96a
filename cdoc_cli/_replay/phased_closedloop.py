"""The closed loop across phases: a TV-LQR law per phase (closedloop.TVLQR), the
reference and the Riccati solution carried through every join (docs/phases.md).

At a join x+ = g(x-, p) (the identity for continuous states):

- the reference continues from x_ref+ = g(x_ref-, p0), so a draw at p0 has no error;
- the Riccati solution ends phase a on P_a(t_j) = G' P_b(t_j) G, G = g_x at (x_ref-, p0):
  the tracking cost-to-go e' P e of the phase after, seen through the jump's
  linearisation e+ = G e- (Qf belongs to the last phase only);
- a draw's state is jumped with the draw's own parameters, and the next phase's law
  tracks from there;
- the closed-loop sensitivity S = dx/dp is carried as S+ = G S- + g_p.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from .closedloop import TVLQR, ClosedLoop


class PhasedTVLQR:
    """One TVLQR per phase of a multi-phase solution, chained through the joins.

    `signals[k]` is phase k's solved control, `problems[k]` its Problem (with its
    feedback weights), `jumps[j]` the cs.Function (x-, p) -> x+ of join j and `x0` the
    first phase's initial state."""

    def __init__(self, signals: list, problems: list, jumps: list[cs.Function],
                 x0: np.ndarray):
        self.problems, self.jumps = problems, jumps
        p0 = problems[0].p0
        last = len(problems) - 1
        weights = problems[last].feedback  # the file's one block (phases.py)
        self.laws: list[TVLQR] = []
        self._G: list[tuple[np.ndarray, np.ndarray]] = []  # (g_x, g_p) at each join
        x = np.asarray(x0, dtype=float)
        for k, (signal, problem) in enumerate(zip(signals, problems)):
            law = TVLQR(signal, problem, weights, x, terminal=k == last)
            self.laws.append(law)
            if k < last:
                end = law.x_ref(law.pieces.segments - 1, law.pieces.tf)
                x_sym, p_sym = cs.SX.sym("x", problem.n), cs.SX.sym("p", problem.l)
                plus = jumps[k](x_sym, p_sym)
                G = cs.Function("G", [x_sym, p_sym],
                                [cs.jacobian(plus, x_sym), cs.jacobian(plus, p_sym)])
                G_x, G_p = G(end, p0)
                self._G.append((np.asarray(G_x), np.asarray(G_p)))
                x = np.asarray(jumps[k](end, p0)).ravel()
        for k in range(last - 1, -1, -1):  # P(t_j) of phase k + 1 mapped back by its jump
            after = self.laws[k + 1]
            P_start = after.P(0, np.array([after.pieces.t0]))[0]
            G_x = self._G[k][0]
            P_end = G_x.T @ P_start @ G_x
            self.laws[k].design((P_end + P_end.T) / 2)

    def replay(self, P: np.ndarray) -> tuple[ClosedLoop, np.ndarray]:
        """(the closed-loop replays through every phase on the parameter columns P (l, S),
        the index of the phase each failed draw stopped in, -1 where it replayed): J,
        effort, track and sat_time summed over the phases, x_final and miss at the end of
        the last."""
        P = np.atleast_2d(np.asarray(P, dtype=float))
        samples = P.shape[1]
        failed = np.zeros(samples, dtype=bool)
        phase_of = np.full(samples, -1)
        totals = {name: np.zeros(samples) for name in ("J", "effort", "track", "sat_time")}
        x = None
        part = None
        for k, law in enumerate(self.laws):
            if x is not None:  # a draw that failed starts the next phase on the reference
                start = law.x0[:, None]
                x = np.where(np.isfinite(x).all(axis=0)[None, :], x, start)
            part = law.replay(P, x_start=x)
            broke = part.failed | ~np.all(np.isfinite(part.x_final), axis=0)
            phase_of[broke & ~failed] = k
            failed |= broke
            for name, total in totals.items():
                total += getattr(part, name)
            x = part.x_final
            if k < len(self.jumps):
                x = np.asarray(self.jumps[k].map(samples)(np.nan_to_num(x), P))
        assert part is not None
        x_final, miss = part.x_final.copy(), part.miss.copy()
        for array in totals.values():
            array[failed] = np.nan
        x_final[:, failed] = np.nan
        miss[:, failed] = np.nan
        return ClosedLoop(J=totals["J"], x_final=x_final, effort=totals["effort"],
                          track=totals["track"], miss=miss, sat_time=totals["sat_time"],
                          failed=failed), phase_of

    def cost_gradient(self) -> np.ndarray:
        """dJ/dp at p0 in closed loop through every phase: S carried across each phase
        (TVLQR.carried) and through each join (S+ = g_x S- + g_p), the running terms of
        every phase and phi's at the end of the last."""
        problem = self.problems[0]
        S = np.zeros((problem.n, problem.l))
        gradient = np.zeros(problem.l)
        for k, law in enumerate(self.laws):
            S, running = law.carried(S)
            gradient = gradient + running
            if k < len(self._G):
                G_x, G_p = self._G[k]
                S = G_x @ S + G_p
        return gradient + self.laws[-1].terminal_gradient(S)

    def gain_tables(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(t, K) of every phase's law (TVLQR.gain_table), K in that phase's controls."""
        return [law.gain_table() for law in self.laws]
