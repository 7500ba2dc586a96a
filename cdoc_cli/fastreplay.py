"""Monte-Carlo replays at thousands of draws a second: the whole replay as one CasADi SX
function on the collocation polynomial of the control, mapped over the draws.

One call of a CasADi function costs far more than the arithmetic of a small ODE, so the
adaptive replay (`simulate.Replayer`, one call per stage for a stack of draws) spends its
time in call overhead. Here every substep of every segment is inlined into one expression
graph and the draws are its columns; the integrator is the Gragg-Bulirsch-Stoer
extrapolated midpoint rule of order 12. The number of steps per segment is not guessed:
it is doubled until J on probe draws (nominal and extremes) agrees with twice as many
steps and with the adaptive replay to the tolerance.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from .collocation import Mesh
from .control_signal import ControlSignal
from .problem import Problem
from .simulate import Replay, Replayer

GBS_SEQUENCE = (2, 4, 6, 8, 10, 12)
TOLERANCE = 1e-10  # on J, relative to max(1, |J|)
MAX_SUBSTEPS = 64


class FastReplayer:
    """Fixed-step extrapolated replay of controls on one mesh, for many parameter columns."""

    def __init__(self, problem: Problem, mesh: Mesh, substeps: int):
        self.problem, self.mesh, self.substeps = problem, mesh, substeps
        self.function = _build(problem, mesh, substeps)

    def run(self, control: ControlSignal, P: np.ndarray, x_start: np.ndarray | None = None
            ) -> Replay:
        """The replay of `control` (on this replayer's mesh) for parameter columns P (l, S)
        from x_start (default x(t0)), as the adaptive Replayer returns it; a draw that
        blows up gives NaN or inf."""
        if control.mesh != self.mesh:
            raise ValueError("this fast replay was built for another mesh")
        P = np.atleast_2d(np.asarray(P, dtype=float))
        x0 = self.problem.x0 if x_start is None else np.asarray(x_start, dtype=float)
        mapped = self.function.map(P.shape[1])
        J, x_final, running = mapped(cs.DM(control.values.ravel(order="F")), cs.DM(P),
                                     cs.DM(x0))
        return Replay(x_final=np.asarray(x_final), running=np.asarray(running).reshape(-1),
                      J=np.asarray(J).reshape(-1))


def _build(problem: Problem, mesh: Mesh, substeps: int) -> cs.Function:
    n, m, l = problem.n, problem.m, problem.l
    rhs = cs.Function("rhs", [problem.x, problem.u, problem.p, problem.t],
                      [cs.vertcat(problem.f, problem.running)])
    segments: dict[int, list] = {}  # degree -> [(width, segment function)]

    def segment_function(k: int) -> cs.Function:
        """One segment function per degree and width; widths that differ by rounding only
        (a linspace's intervals) share the first one's, which moves J by ~1e-16."""
        d, width = int(mesh.degrees[k]), float(mesh.h[k])
        for known, function in segments.setdefault(d, []):
            if abs(known - width) <= 1e-12 * known:
                return function
        function = _segment_function(rhs, n, m, l, mesh.basis(k), width, substeps)
        segments[d].append((width, function))
        return function

    U = cs.SX.sym("U", m * mesh.collocation_count)
    Pall = cs.SX.sym("P", l)
    x0 = cs.SX.sym("x0", n)
    y = cs.vertcat(x0, 0.0)
    for k in range(mesh.segments):
        points = mesh.points(k)
        values = cs.reshape(U[m * points.start:m * points.stop], m, points.stop - points.start)
        y = segment_function(k)(y, values, Pall, mesh.boundaries[k])
    x_final = y[:n]
    J = problem.terminal_function()(x_final, Pall) + y[n]
    return cs.Function("fast_replay", [U, Pall, x0], [J, x_final, y[n]])


def _segment_function(rhs: cs.Function, n: int, m: int, l: int, basis, width: float,
                      substeps: int) -> cs.Function:
    """One segment of `width` with the control basis `basis`, `substeps` GBS steps."""
    y0 = cs.SX.sym("y0", n + 1)
    Uk = cs.SX.sym("Uk", m, basis.degree)
    P = cs.SX.sym("P", l)
    start = cs.SX.sym("start")

    def f(state, s):
        """The ODE and running cost at segment fraction s (a number)."""
        control = cs.mtimes(Uk, cs.DM(basis.control_at(np.array([s]))[0]))
        return rhs(state[:n], control, P, start + width * s)

    y = y0
    for j in range(substeps):
        y = _extrapolated_step(f, y, j / substeps, 1.0 / substeps, width)
    return cs.Function("segment", [y0, Uk, P, start], [y])


def _extrapolated_step(f, y0, s0: float, ds: float, width: float):
    """One Gragg-Bulirsch-Stoer step over [s0, s0 + ds] of the segment (order 12).

    Modified midpoint rule with n = 2, 4, ..., 12 substeps, extrapolated to zero step by
    Aitken-Neville in h^2 (Hairer, Norsett & Wanner, Solving ODEs I, II.9)."""
    table = []
    for count in GBS_SEQUENCE:
        h = ds / count
        previous, current = y0, y0 + h * width * f(y0, s0)
        for i in range(1, count):
            previous, current = current, previous + 2 * h * width * f(current, s0 + i * h)
        smoothed = 0.5 * (current + previous + h * width * f(current, s0 + ds))
        row = [smoothed]
        for level in range(1, len(table) + 1):
            ratio = (count / GBS_SEQUENCE[len(table) - level]) ** 2
            row.append(row[level - 1] + (row[level - 1] - table[-1][level - 1]) / (ratio - 1))
        table.append(row)
    return table[-1][-1]


def choose_fast_replayer(problem: Problem, control: ControlSignal, probes: np.ndarray,
                         tolerance: float = TOLERANCE, x_start: np.ndarray | None = None
                         ) -> FastReplayer | None:
    """The fast replay with the smallest power-of-two step count K per segment whose J on
    the probe columns is within `tolerance`: it must agree with 2 K steps (whose error is
    2^12 times smaller) and with the adaptive replay. None when MAX_SUBSTEPS does not get
    there (a stiff or rough problem: the caller falls back to the adaptive replay)."""
    mesh = control.mesh
    replay, failed = Replayer(problem).run_each(control, probes, x_start)
    reference = replay.J
    finite = ~failed & np.isfinite(reference)
    if not finite.any():
        return None  # no probe replays at all: leave every draw to the adaptive replay
    probes, reference = probes[:, finite], reference[finite]
    allowed = tolerance * np.maximum(1.0, np.abs(reference))
    change = np.inf
    coarse = FastReplayer(problem, mesh, 1)
    coarse_J = coarse.run(control, probes, x_start).J
    while coarse.substeps <= MAX_SUBSTEPS:
        fine = FastReplayer(problem, mesh, 2 * coarse.substeps)
        fine_J = fine.run(control, probes, x_start).J
        difference = np.max(np.abs(coarse_J - fine_J) / allowed) \
            if np.all(np.isfinite(fine_J)) else np.inf
        if difference <= 1.0 and np.all(np.abs(coarse_J - reference) <= 10 * allowed):
            return coarse
        if coarse.substeps >= 4 and not difference < change / 8:
            return None  # not converging at order 12: stability-limited (stiff)
        coarse, coarse_J, change = fine, fine_J, difference
    return None


def probe_columns(nominal: np.ndarray, draws: np.ndarray) -> np.ndarray:
    """The nominal parameters and, per parameter, the smallest and largest draw."""
    columns = [nominal]
    for q in range(draws.shape[0]):
        for index in (np.argmin(draws[q]), np.argmax(draws[q])):
            columns.append(draws[:, index])
    return np.column_stack(columns)
