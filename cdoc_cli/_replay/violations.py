"""How far each Monte-Carlo draw breaks the problem's inequality constraints.

A limit that the nominal trajectory rides (a heat rate, a final flight-path angle) is
broken by about half of the perturbed flights; the solve cannot say which, the replays
can. For every path constraint (`constraints.path`) and terminal inequality
(`constraints.terminal` with `<=` or `>=`), each draw gets its largest excess over the
limit: a path constraint on the adaptive replay's dense output (10 points a segment,
the control applied by the alpha's law, past tf with u(tf) held up to a stop), a
terminal one at the draw's own final state and time. An excess below VIOLATION_FLOOR
times the constraint's size along the nominal replay (at least 1) is no violation: the
nominal path rides its limit to IPOPT's tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as cs
import numpy as np

from .._model.problem import PathConstraint, Problem, TerminalConstraint
from .._numerics.control_law import ControlLaw
from .simulate import Replayer

VIOLATION_FLOOR = 1e-6  # relative to max(1, |g|) along the nominal replay
PER_SEGMENT = 10  # dense-output points a segment where path constraints are checked


@dataclass(frozen=True)
class Limit:
    """One inequality lower <= g <= upper; `terminal` where it holds at tf only."""

    name: str
    label: str
    function: cs.Function  # (x, u, p, t) -> g
    lower: float
    upper: float
    terminal: bool
    uses_control: bool
    margin: float = 0.0  # k of the constraint's margin (margins.py)

    @property
    def predicted(self) -> float:
        """1 - Phi(k): the share of normal draws beyond a limit ridden with margin k."""
        return 0.5 * math.erfc(self.margin / math.sqrt(2.0))

    def excess(self, g: np.ndarray) -> np.ndarray:
        """How far g is outside [lower, upper] (0 inside, NaN where g is)."""
        with np.errstate(invalid="ignore"):
            return np.maximum(0.0, np.maximum(g - self.upper, self.lower - g))


def limits(problem: Problem) -> list[Limit]:
    """The problem's inequality constraints, path ones first (equalities are not limits:
    every perturbed flight misses them)."""
    found = []
    pairs: list[tuple[PathConstraint | TerminalConstraint, bool]] = [
        *[(c, False) for c in problem.path_constraints if c.lower != c.upper],
        *[(c, True) for c in problem.terminal_constraints if c.lower != c.upper]]
    for constraint, terminal in pairs:
        function = cs.Function("g", [problem.x, problem.u, problem.p, problem.t],
                               [constraint.expression])
        found.append(Limit(constraint.name, constraint.label, function, constraint.lower,
                           constraint.upper, terminal=terminal,
                           uses_control=_uses(constraint.expression, problem.u),
                           margin=constraint.margin))
    return found


class ViolationCheck:
    """The largest excess of each limit on each draw of one alpha's law."""

    def __init__(self, problem: Problem, replayer: Replayer, law: ControlLaw,
                 x0: np.ndarray):
        self.problem, self.replayer, self.law, self.x0 = problem, replayer, law, x0
        self.limits = limits(problem)
        self.path_limits = [limit for limit in self.limits if not limit.terminal]
        _, sizes = self._path_peaks(problem.p0.reshape(-1, 1))
        self.floors = {name: VIOLATION_FLOOR * max(1.0, float(np.nan_to_num(size[0])))
                       for name, size in sizes.items()}

    def __call__(self, P: np.ndarray, x_final: np.ndarray, t_final: np.ndarray,
                 ok: np.ndarray) -> dict[str, np.ndarray]:
        """name -> (S,) the largest excess of each draw (columns of P), 0 within the
        floor, NaN where the draw did not replay (`ok` False)."""
        result = {limit.name: np.full(P.shape[1], np.nan) for limit in self.limits}
        which = np.flatnonzero(ok)
        if not which.size:
            return result
        peaks, _ = self._path_peaks(P[:, which], t_final[which])
        for limit in self.limits:
            if limit.terminal:
                u_final = self._final_controls(x_final[:, which], t_final[which]) \
                    if limit.uses_control else np.zeros((self.problem.m, which.size))
                g = np.asarray(limit.function(x_final[:, which], u_final, P[:, which],
                                              t_final[which][None, :])).ravel()
                excess = limit.excess(g)
                excess[excess <= VIOLATION_FLOOR * max(1.0, float(abs(limit.upper)
                       if np.isfinite(limit.upper) else abs(limit.lower)))] = 0.0
            else:
                excess = np.maximum(0.0, peaks[limit.name])  # NaN stays NaN
                excess[excess <= self.floors[limit.name]] = 0.0
            result[limit.name][which] = excess
        return result

    def _stops(self, stops: np.ndarray | None) -> np.ndarray | None:
        """The draws' stop times (their t_final) where the problem has a stop."""
        return None if stops is None or self.problem.stop is None else stops

    def path_values(self, t: np.ndarray, x: np.ndarray, P: np.ndarray) -> dict[str, np.ndarray]:
        """name -> (S, T) each path constraint's g along replayed paths x (n, S, T) on the
        grid t of `Replayer.trajectories`, the draws' parameters the columns of P."""
        _, samples, count = x.shape
        values = {limit.name: np.full((samples, count), np.nan) for limit in self.path_limits}
        reference = self.law.reference(t)  # (m, T)
        controls = any(limit.uses_control for limit in self.path_limits)
        for j in range(count):
            u = self._controls(reference[:, j], x[:, :, j], t[j]) if controls else \
                np.zeros((self.problem.m, samples))
            for limit in self.path_limits:
                with np.errstate(invalid="ignore"):
                    values[limit.name][:, j] = np.asarray(limit.function(
                        x[:, :, j], u, P, np.full((1, samples), t[j]))).ravel()
        return values

    def _controls(self, u_ref: np.ndarray, x: np.ndarray, t: float) -> np.ndarray:
        """The law's control (m, S) at t for the states x (n, S): at a breakpoint the
        segment that ends there (the path up to t is that segment's), past tf u(tf)."""
        mesh = self.law.pieces
        if t > mesh.tf + 1e-12 * max(1.0, abs(mesh.tf)):
            k = None
        else:
            k = int(np.clip(np.searchsorted(mesh.boundaries, t, side="left") - 1, 0,
                            mesh.segments - 1))
        return self.law.on_segment(k)(np.repeat(u_ref[:, None], x.shape[1], axis=1), x, t)

    def _final_controls(self, x_final: np.ndarray, t_final: np.ndarray) -> np.ndarray:
        """The law's control (m, S) at each draw's own final time and state."""
        u = np.empty((self.problem.m, x_final.shape[1]))
        for time in np.unique(t_final):
            at = t_final == time
            u[:, at] = self._controls(self.law.reference(np.array([time]))[:, 0],
                                      x_final[:, at], float(time))
        return u

    def in_chunks(self, P: np.ndarray, x_final: np.ndarray, t_final: np.ndarray,
                  ok: np.ndarray, chunk: int) -> dict[str, np.ndarray]:
        """The check over the draws `chunk` at a time (the dense paths of a chunk at once)."""
        parts = [self(P[:, start:start + chunk], x_final[:, start:start + chunk],
                      t_final[start:start + chunk], ok[start:start + chunk])
                 for start in range(0, P.shape[1], chunk)]
        return {limit.name: np.concatenate([part[limit.name] for part in parts])
                for limit in self.limits}

    def _path_peaks(self, P: np.ndarray, stops: np.ndarray | None = None
                    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """For each path constraint, per draw (columns of P): the largest of g - upper and
        lower - g along the dense output (negative inside the limit), and the largest |g|;
        NaN for a draw whose replay fails."""
        if not self.path_limits:
            return {}, {}
        try:
            t, x = self.replayer.trajectories(self.law, P, per_segment=PER_SEGMENT,
                                              x_start=self.x0, stops=self._stops(stops))
        except (FloatingPointError, ValueError, OverflowError):
            if P.shape[1] == 1:  # the draw alone fails: it has no path
                empty = {limit.name: np.full(1, np.nan) for limit in self.path_limits}
                return empty, dict(empty)
            parts = [self._path_peaks(P[:, [j]], None if stops is None else stops[[j]])
                     for j in range(P.shape[1])]
            names = [limit.name for limit in self.path_limits]
            return ({name: np.concatenate([part[0][name] for part in parts]) for name in names},
                    {name: np.concatenate([part[1][name] for part in parts]) for name in names})
        boundaries = self.law.pieces.boundaries
        inside = ~np.isclose(t[:, None], boundaries[None, :], rtol=0.0,
                             atol=1e-12 * max(1.0, abs(boundaries[-1]))).any(axis=1)
        values = self.path_values(t, x, P)
        peaks, sizes = {}, {}
        for limit in self.path_limits:
            g = values[limit.name]
            sides = [g - limit.upper] if np.isfinite(limit.upper) else []
            sides += [limit.lower - g] if np.isfinite(limit.lower) else []
            peaks[limit.name] = np.max([_peak(side, t, inside) for side in sides], axis=0)
            sizes[limit.name] = _peak(np.abs(g), t, np.zeros_like(inside))
        return peaks, sizes


def _uses(expression: cs.SX, u: cs.SX) -> bool:
    return u.numel() > 0 and bool(cs.depends_on(expression, u))


def _peak(values: np.ndarray, t: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """(S,) the largest of each row of values (S, T) on the grid t, sharpened where it
    falls strictly inside a segment (`inside`, where the path is smooth) by the vertex of
    the parabola through it and its two neighbours: the peak between dense points to
    third order in their spacing, not to second."""
    filled = np.where(np.isnan(values), -np.inf, values)
    k = np.argmax(filled, axis=1)
    rows = np.arange(values.shape[0])
    best = filled[rows, k]
    ok = (k > 0) & (k < values.shape[1] - 1) & inside[k] & np.isfinite(best)
    ok[ok] &= np.isfinite(filled[rows[ok], k[ok] - 1]) & np.isfinite(filled[rows[ok], k[ok] + 1])
    r, c = rows[ok], k[ok]
    t0, t1, t2 = t[c - 1], t[c], t[c + 1]
    g0, g1, g2 = values[r, c - 1], values[r, c], values[r, c + 1]
    d01, d12 = (g1 - g0) / (t1 - t0), (g2 - g1) / (t2 - t1)
    curvature = (d12 - d01) / (t2 - t0)  # the parabola's leading coefficient
    slope = d01 + curvature * (t1 - t0)  # its slope at t1
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = t1 - slope / (2 * curvature)  # where the slope vanishes
        peak = g1 - slope ** 2 / (4 * curvature)
    use = (curvature < 0) & (vertex > t0) & (vertex < t2) & np.isfinite(peak)
    best[r[use]] = np.maximum(best[r[use]], peak[use])
    best[~np.isfinite(best)] = np.nan
    return best
