"""Monte-Carlo replays at thousands of draws a second: the whole replay as one CasADi SX
function on the collocation polynomial of the control, mapped over the draws.

One call of a CasADi function costs far more than the arithmetic of a small ODE, so the
adaptive replay (`simulate.Replayer`, one call per stage for a stack of draws) spends its
time in call overhead. Here every substep of every segment is inlined into one expression
graph and the draws are its columns; the integrator is the Gragg-Bulirsch-Stoer
extrapolated midpoint rule of order 12. The number of steps per segment is not guessed:
it is doubled until J on probe draws (nominal and extremes) agrees with twice as many
steps and with the adaptive replay to the tolerance.

With a stopping condition (free final time, `time.stop`) the graph returns the state at
every substep boundary, over the mesh and then over pieces of the held control u(tf)
that reach EXTENSION of the duration past tf. The first sign change of s brackets each
draw's stop inside one substep, and Newton's method on the fraction theta of that
substep, with the extrapolated step of length theta h itself (order 12, so as accurate
as the replay), puts the stop to the roundoff of the stop function (about 1e-14 of a
substep). Draws that have not stopped by the end of the extension are handed to the
adaptive replay, which goes on to the limit.
"""

from __future__ import annotations

import threading
import weakref

import casadi as cs
import numpy as np

from .._model.problem import Problem
from .._numerics import deadline
from .._numerics.control_law import Control, ControlLaw, OpenLoop, as_law
from .._numerics.control_signal import Pieces
from .._numerics.lagrange import lagrange_matrix, lagrange_symbolic
from .buffered import BufferedCall, MapsByColumns, dense
from .simulate import Replay, Replayer

GBS_SEQUENCE = (2, 4, 6, 8, 10, 12)
TOLERANCE = 1e-10  # on J, relative to max(1, |J|)
MAX_SUBSTEPS = 64
EXTENSION = 0.2  # with a stop: the fast replay covers tf + EXTENSION (tf - t0)
NEWTON_STEPS = 12
NEWTON_TOLERANCE = 1e-12  # on a Newton step of the substep's fraction theta: after it
# the next would move theta by its square, and the stop function's roundoff already moves
# it by 1e-14 (1e-15 was below that, so a few draws ran all NEWTON_STEPS, the rest waiting)
# A replay of at least this many draws in one call folds the control into its graph
# (FastReplayer._folded): the fold costs 5-50 ms of building, and saves about 40-60 us a
# draw on Zermelo and lqr_a_stable, so it pays from a few hundred draws.
FOLD_FROM = 500
# The folded replay inlines every segment into its C: Zermelo's is about 0.2 MB (0.3 s of
# gcc), the 100-segment quadrotor's 5.4 MB (minutes). A folded C larger than this, even
# with solver.compile: always, gives way to the per-segment C, which compiles at once.
FOLDED_MAX_SOURCE = 500_000


class FastReplayer:
    """Fixed-step extrapolated replay of controls on one signal's pieces, for many
    parameter columns."""

    def __init__(self, problem: Problem, mesh: Pieces, substeps: int,
                 law: type[ControlLaw] | ControlLaw = OpenLoop):
        """`law`: the control law whose apply the graph holds (default: open loop)."""
        self.problem, self.mesh, self.substeps = problem, mesh, substeps
        self.law = law
        self.compiled = False
        # the two graphs, each built on first use
        self._inlined: cs.Function | None = None
        self._calls: cs.Function | None = None
        # (control key, P -> its replay, whether compiled): `_folded`
        self._folded_for: tuple[tuple, cs.Function, bool] | None = None
        self._mapped = MapsByColumns()  # the maps over the draws of a chunk
        # the adaptive (J, stop time) of the probes it was chosen on, by their parameters'
        # bytes (choose_fast_replayer), for checks that would replay them again
        self.references: dict[bytes, tuple[float, float]] = {}
        if problem.stop is not None:
            self.stepped = _SteppedReplay(problem, mesh, substeps, law)

    @property
    def function(self) -> cs.Function:
        """The replay for many draws: the SX graph with every segment inlined (the
        fastest interpreted), or its compiled C."""
        if self._inlined is None:
            self._inlined = _graph(self.problem, self.mesh, self.substeps, self.law)
        return self._inlined

    def _folded(self, control: ControlLaw, x0: np.ndarray) -> cs.Function:
        """P -> the inlined replay of this control from this start: the graph evaluated on
        the control's values and x0 as constants, which CasADi folds as it builds, so what
        no draw changes (the control polynomial, cos u and the like, states the parameters
        do not reach) is computed once here, not once per draw. The same operations on
        the same numbers, so the same bits (1e5 draws 4.8x faster on Zermelo, 3.7x on
        lqr_a_stable, for a build of 5-11 ms). Kept for the last control and start."""
        key = _control_key(control, x0)
        if self._folded_for is None or self._folded_for[0] != key:
            P = cs.SX.sym("P", self.problem.l)
            J, x_final, running = self.function(cs.DM(control.values.ravel(order="F")), P,
                                                cs.DM(np.asarray(x0, dtype=float)))
            self._folded_for = (key, cs.Function("folded_replay", [P],
                                                 [J, x_final, running]), False)
        return self._folded_for[1]

    @property
    def calls(self) -> cs.Function:
        """The same replay as an MX graph of calls of the segment functions: a third of
        the inlined graph's build time, about 10 % slower to evaluate; for the probes of
        the step choice, and what is compiled."""
        if self._calls is None:
            self._calls = _graph(self.problem, self.mesh, self.substeps, self.law, cs.MX)
        return self._calls

    @property
    def work(self) -> int:
        """Evaluations of the extrapolated step a draw costs, in control points x
        substeps (what `solver.compile: auto` weighs)."""
        return self.mesh.count * self.substeps

    @property
    def label(self) -> str:
        """How it replays, for montecarlo_summary.csv's `replay` column."""
        compiled = self.compiled or (self._folded_for is not None and self._folded_for[2])
        return f"gbs12x{self.substeps}" + (" compiled" if compiled else "")

    def compile(self, folder, max_source: int | None = None, control: Control | None = None,
                x_start: np.ndarray | None = None) -> str:
        """Replace the replay's function by its compiled C (compiled.compiled), which
        gives the same numbers; "" on success, else why it stays interpreted.

        With `control` (and its start), what is compiled is that control's folded replay
        (`_folded`): only what the draws change is left in the C, which on Zermelo runs
        1e5 draws in 0.12 s against 1.0 s interpreted, for a compile of about 0.3 s (one
        library per control, cached like the others). Where that C is larger than
        FOLDED_MAX_SOURCE (or `max_source`), or without a control: the same replay as an
        MX graph of calls of the segment functions, not the inlined SX graph: the C then
        holds each distinct segment once (100 kB for the 100-segment quadrotor, against
        20 MB inlined), compiles in a fraction of a second and stays in the instruction
        cache (4x the interpreted replay there, against 1.8x inlined). The operations,
        and so the bits, are the same."""
        from .compiled import compiled

        if self.problem.stop is not None:
            function, why = compiled(self.stepped.graph(cs.MX), folder, max_source)
            if function is not None:
                self.stepped.function = function
                why = self.stepped.compile_partials(folder, max_source)
            self.compiled = function is not None
            return why
        if control is not None:
            law = as_law(control)
            x0 = self.problem.x0 if x_start is None else np.asarray(x_start, dtype=float)
            limit = FOLDED_MAX_SOURCE if max_source is None else \
                min(max_source, FOLDED_MAX_SOURCE)
            function, why = compiled(self._folded(law, x0), folder, limit)
            if function is not None:
                assert self._folded_for is not None
                self._folded_for = (self._folded_for[0], function, True)
                return ""
        function, why = compiled(self.calls, folder, max_source)
        if function is not None:
            self._inlined = function
        self.compiled = function is not None
        return why

    def run(self, control: Control, P: np.ndarray, x_start: np.ndarray | None = None,
            probe: bool = False) -> Replay:
        """The replay of `control` (on this replayer's mesh) for parameter columns P (l, S)
        from x_start (default x(t0)), as the adaptive Replayer returns it; a draw that
        blows up gives NaN or inf. `probe`: a few columns, on the graph that is cheaper to
        build (the same numbers)."""
        control = as_law(control)
        if control.pieces != self.mesh:
            raise ValueError("this fast replay was built for another mesh")
        if control.key != self.law.key:
            raise ValueError(f"this fast replay was built for another control law "
                             f"({self.law.key}, not {control.key})")
        P = np.atleast_2d(np.asarray(P, dtype=float))
        x0 = self.problem.x0 if x_start is None else np.asarray(x_start, dtype=float)
        if self.problem.stop is not None:
            return self.stepped.run(control, P, x0)
        folded = self._folded_for
        if not probe and folded is not None and folded[2] and \
                folded[0] == _control_key(control, x0):
            J, x_final, running = _on_columns(self._mapped(folded[1], P.shape[1]), P)
        elif probe or self.compiled or P.shape[1] < FOLD_FROM:
            function = self.calls if probe and not self.compiled else self.function
            J, x_final, running = (np.asarray(value) for value in self._mapped(
                function, P.shape[1])(cs.DM(control.values.ravel(order="F")), cs.DM(P),
                                      cs.DM(x0)))
        else:
            J, x_final, running = _on_columns(
                self._mapped(self._folded(control, x0), P.shape[1]), P)
        return Replay(x_final=x_final, running=running.reshape(-1), J=J.reshape(-1))


def _on_columns(mapped: cs.Function, P: np.ndarray) -> list[np.ndarray]:
    """`mapped`(P), a function of the parameter columns alone (the folded replay mapped
    over them), on a BufferedCall: the numbers of the call without converting P to a DM
    and each output back (about 1 ms of a 2000-draw chunk). A sparse input or output is
    called as usual."""
    if not dense(mapped):
        return [np.asarray(value) for value in mapped.call([cs.DM(P)])]
    call = BufferedCall(mapped)  # its own arrays: the outputs are the caller's to keep
    call.inputs[0][:] = np.asarray(P, dtype=float).ravel(order="F")
    call()
    return [output.reshape(mapped.size_out(i), order="F")
            for i, output in enumerate(call.outputs)]


def _control_key(control: ControlLaw, x0: np.ndarray) -> tuple:
    """What a folded replay is specific to: the control's values and the start."""
    return (control.values.tobytes(), np.asarray(x0, dtype=float).tobytes())


# Replay graphs by problem (its id, dropped with it), then by mesh, step count, law and
# symbol kind. The graph takes the control's values as an input, so every alpha solved
# on one mesh replays with the same graph: built once, not once per alpha. At most
# GRAPHS_KEPT a problem, the least recently used dropped first: alphas refined to meshes
# of their own would otherwise keep every mesh's graphs (megabytes each on a large
# problem) for as long as the problem lives.
_GRAPHS: dict[int, dict[tuple, cs.Function]] = {}
_GRAPHS_LOCK = threading.Lock()
GRAPHS_KEPT = 8


def _graph(problem: Problem, mesh: Pieces, substeps: int, law, symbolic=cs.SX) -> cs.Function:
    """`_build`, remembered for the problem's lifetime (the same function, so the same
    numbers, for every control on that mesh under that law)."""
    return _remembered(problem, (mesh, substeps, law.key, symbolic.__name__),
                       lambda: _build(problem, mesh, substeps, law, symbolic))


def _remembered(problem: Problem, key: tuple, build) -> cs.Function:
    """The problem's graph under `key`, built by `build()` the first time. Thread-safe (a
    Dask worker runs tasks in threads); two threads may both build a missing graph."""
    with _GRAPHS_LOCK:
        graphs = _GRAPHS.get(id(problem))
        if graphs is None:
            graphs = _GRAPHS[id(problem)] = {}
            weakref.finalize(problem, _GRAPHS.pop, id(problem), None)
        graph = graphs.pop(key, None)
    if graph is None:
        graph = build()
    with _GRAPHS_LOCK:
        while len(graphs) >= GRAPHS_KEPT:
            graphs.pop(next(iter(graphs)))
        graphs[key] = graph  # the most recently used last
    return graph


def _build(problem: Problem, mesh: Pieces, substeps: int, law, symbolic=cs.SX) -> cs.Function:
    """The replay of a control on `mesh`: (U, P, x0) -> (J, x(tf), the running cost). On
    SX symbols the segment functions are inlined (fastest interpreted); on MX they stay
    calls (compact C)."""
    n, m, l = problem.n, problem.m, problem.l
    rhs = cs.Function("rhs", [problem.x, problem.u, problem.p, problem.t],
                      [cs.vertcat(problem.f, problem.running)])
    segments: dict[bytes, list] = {}  # the points' bytes -> [(width, segment function)]

    def segment_function(k: int) -> cs.Function:
        """One segment function per set of points and width; widths that differ by
        rounding only (a linspace's intervals) share the first one's, which moves J by
        ~1e-16."""
        nodes, width = mesh.nodes[k], float(mesh.h[k])
        for known, function in segments.setdefault(nodes.tobytes(), []):
            if abs(known - width) <= 1e-12 * known:
                return function
        function = _segment_function(rhs, n, m, l, nodes, width, substeps, law)
        segments[nodes.tobytes()].append((width, function))
        return function

    U = symbolic.sym("U", m * mesh.count)
    Pall = symbolic.sym("P", l)
    x0 = symbolic.sym("x0", n)
    y = cs.vertcat(x0, 0.0)
    for k in range(mesh.segments):
        points = mesh.points(k)
        values = cs.reshape(U[m * points.start:m * points.stop], m, points.stop - points.start)
        y = segment_function(k)(y, values, Pall, mesh.boundaries[k])
    x_final = y[:n]
    J = problem.terminal_function(mesh.tf)(x_final, Pall) + y[n]
    return cs.Function("fast_replay", [U, Pall, x0], [J, x_final, y[n]])


class _SteppedReplay:
    """The fixed-step replay with a stopping condition (see the module's docstring)."""

    def __init__(self, problem: Problem, mesh: Pieces, substeps: int, law):
        self.problem, self.mesh, self.substeps, self.law = problem, mesh, substeps, law
        if mesh.nodes[-1].size > 1 and mesh.nodes[-1][-1] != 1.0:
            raise ValueError("a stopped replay holds u(tf), the signal's last value: its "
                             "last point must be at tf")
        self.rhs = cs.Function("rhs", [problem.x, problem.u, problem.p, problem.t],
                               [cs.vertcat(problem.f, problem.running)])
        width = float(mesh.h[-1])
        extension = int(np.ceil(EXTENSION * (mesh.tf - mesh.t0) / width))
        # pieces: (the control's points on [0, 1], start, width, first control column);
        # past tf the last value u(tf), held (one point: a constant)
        self.pieces = [(tuple(mesh.nodes[k]), float(mesh.boundaries[k]), float(mesh.h[k]),
                        int(mesh.offsets[k])) for k in range(mesh.segments)]
        self.pieces += [((1.0,), mesh.tf + i * width, width, mesh.count - 1)
                        for i in range(extension)]
        fractions = np.arange(substeps) / substeps
        self.times = np.concatenate([[mesh.t0]] + [start + w * (fractions + 1 / substeps)
                                                    for _, start, w, _ in self.pieces])
        self.function = _remembered(problem, ("stepped", mesh, substeps, law.key),
                                    lambda: self.graph(cs.SX))
        self.stop = problem.stop_function()
        self.phi = problem.terminal_function_of_time()
        self._partials: dict[tuple, cs.Function] = {}

    def graph(self, symbolic) -> cs.Function:
        """(U, P, x0) -> the state at every substep boundary. On SX symbols the pieces'
        step functions are inlined (fastest interpreted); on MX they stay calls (compact
        C, what FastReplayer.compile compiles)."""
        n, m, l = self.problem.n, self.problem.m, self.problem.l
        U = symbolic.sym("U", m, self.mesh.count)
        P, x0 = symbolic.sym("P", l), symbolic.sym("x0", n)
        y, boundaries = cs.vertcat(x0, 0.0), [cs.vertcat(x0, 0.0)]
        steps: dict[tuple, cs.Function] = {}
        for nodes, start, w, first in self.pieces:
            key = (nodes, round(w, 12))
            if key not in steps:
                steps[key] = self._steps_function(nodes, w)
            values = U[:, first:first + len(nodes)]
            states = steps[key](y, values, P, start)
            boundaries += [states[:, j] for j in range(self.substeps)]
            y = states[:, -1]
        return cs.Function("stepped_replay", [cs.vec(U), P, x0], [cs.horzcat(*boundaries)])

    def _f(self, nodes: tuple, Uk, P, start, width):
        radau = np.array(nodes)  # one point (the hold of u(tf)): a constant
        n = self.problem.n

        def f(state, s):
            t = start + width * s
            # at a numeric fraction the basis is numbers (building it from SX constants
            # took most of the shuttle entry's 30 s of graph building)
            basis = lagrange_symbolic(radau, s) if isinstance(s, (cs.SX, cs.MX)) else \
                cs.DM(lagrange_matrix(radau, np.array([float(s)]))[0])
            u = self.law.apply(cs.mtimes(Uk, basis), state[:n], t)
            return self.rhs(state[:n], u, P, t)
        return f

    def _steps_function(self, nodes: tuple, width: float) -> cs.Function:
        """A piece of `width`: the state after each of its substeps, (n + 1, substeps)."""
        n, m, l = self.problem.n, self.problem.m, self.problem.l
        y0, Uk = cs.SX.sym("y0", n + 1), cs.SX.sym("Uk", m, len(nodes))
        P, start = cs.SX.sym("P", l), cs.SX.sym("start")
        f = self._f(nodes, Uk, P, start, width)
        y, states = y0, []
        for j in range(self.substeps):
            y = _extrapolated_step(f, y, j / self.substeps, 1.0 / self.substeps, width)
            states.append(y)
        return cs.Function("steps", [y0, Uk, P, start], [cs.horzcat(*states)])

    def compile_partials(self, folder, max_source: int | None) -> str:
        """Compile the stop's Newton steps too (one function per set of piece points):
        located interpreted they were 60 % of the shuttle entry's draws. "" or why one is
        not."""
        from .compiled import compiled

        for nodes in sorted({piece[0] for piece in self.pieces}):
            function, why = compiled(self._partial(nodes), folder, max_source)
            if function is None:
                return why
            self._partials[nodes] = function
        return ""

    def _partial(self, nodes: tuple) -> cs.Function:
        """(y0, Uk, P, start, width, s0, theta) -> (s, ds/dtheta, y, t): the step of
        theta / substeps of the piece from fraction s0, and the stop function there."""
        if nodes not in self._partials:
            n, m, l = self.problem.n, self.problem.m, self.problem.l
            y0, Uk = cs.SX.sym("y0", n + 1), cs.SX.sym("Uk", m, len(nodes))
            P, start, width = cs.SX.sym("P", l), cs.SX.sym("start"), cs.SX.sym("width")
            s0, theta = cs.SX.sym("s0"), cs.SX.sym("theta")
            f = self._f(nodes, Uk, P, start, width)
            ds = theta / self.substeps
            y = _extrapolated_step(f, y0, s0, ds, width)
            t = start + width * (s0 + ds)
            g = self.stop(y[:n], P, t)
            self._partials[nodes] = cs.Function(
                "partial", [y0, cs.vec(Uk), P, start, width, s0, theta],
                [g, cs.jacobian(g, theta), y, t])
        return self._partials[nodes]

    def run(self, control: ControlLaw, P: np.ndarray, x0: np.ndarray) -> Replay:
        problem, n = self.problem, self.problem.n
        samples, count = P.shape[1], self.times.size
        Y = np.asarray(self.function.map(samples)(
            cs.DM(control.values.ravel(order="F")), cs.DM(P), cs.DM(x0)))
        Y = Y.reshape(n + 1, samples, count)
        X = Y[:n].reshape(n, -1)
        S = np.asarray(self.stop(X, np.repeat(P, count, axis=1),
                                 np.tile(self.times, samples)[None, :])).reshape(samples, count)
        first = np.where(S[:, :1] == 0, S[:, 1:2], S[:, :1])  # a start on s = 0
        before = np.concatenate([first, S[:, 1:-1]], axis=1)
        crossing = (before != 0) & (before * S[:, 1:] <= 0)
        crossing &= np.isfinite(S[:, 1:]) & np.isfinite(before)
        stopped = crossing.any(axis=1)
        index = np.argmax(crossing, axis=1)  # the substep ending at boundary index + 1
        x_final = np.full((n, samples), np.nan)
        running, t_final = np.full(samples, np.nan), np.full(samples, np.nan)
        blown = ~np.all(np.isfinite(Y), axis=(0, 2)) & ~stopped
        if stopped.any():
            self._locate(control, P, Y, S, index, stopped, x_final, running, t_final)
        J = np.asarray(self.phi(x_final, P, t_final[None, :])).reshape(-1) + running
        replay = Replay(x_final=x_final, running=running, J=J, t_final=t_final)
        later = ~stopped & ~blown  # not stopped within the extension: the adaptive replay
        if later.any():
            rest, failed = Replayer(problem).run_each(control, P[:, later], x0)
            replay.x_final[:, later], replay.running[later] = rest.x_final, rest.running
            replay.J[later], t_final[later] = rest.J, rest.t_final
            replay.no_stop[later] = rest.no_stop & ~failed
        return replay

    def _locate(self, control, P, Y, S, index, stopped, x_final, running, t_final):
        """Newton on the fraction of the bracketing substep, per set of piece points."""
        K = self.substeps
        draws = np.flatnonzero(stopped)
        piece = index[draws] // K
        for nodes in sorted({self.pieces[k][0] for k in piece}):
            group = draws[np.array([self.pieces[k][0] == nodes for k in piece])]
            degree = len(nodes)
            pieces = [self.pieces[k] for k in index[group] // K]
            s0 = (index[group] % K) / K
            Uk = np.column_stack([control.values[:, first:first + degree].ravel(order="F")
                                  for _, _, _, first in pieces])
            start = np.array([p[1] for p in pieces])[None, :]
            width = np.array([p[2] for p in pieces])[None, :]
            y0 = Y[:, group, index[group]]
            s_low, s_high = S[group, index[group]], S[group, index[group] + 1]
            low, high = np.zeros(group.size), np.ones(group.size)
            theta = np.clip(s_low / np.where(s_low != s_high, s_low - s_high, 1.0), 0, 1)
            partial = self._partial(nodes).map(group.size)
            arguments = (y0, Uk, P[:, group], start, width, s0[None, :])
            for _ in range(NEWTON_STEPS):
                g, dg, _, _ = (np.asarray(v) for v in partial(*arguments, theta[None, :]))
                g, dg = g.ravel(), dg.ravel()
                same = np.sign(g) == np.sign(s_low)
                low, high = np.where(same, theta, low), np.where(same, high, theta)
                with np.errstate(divide="ignore", invalid="ignore"):
                    step = theta - g / dg
                inside = np.isfinite(step) & (step >= low) & (step <= high)
                new = np.where(g == 0, theta, np.where(inside, step, 0.5 * (low + high)))
                done = np.abs(new - theta) <= NEWTON_TOLERANCE
                theta = new
                if done.all():
                    break
            _, _, y, t = (np.asarray(v) for v in partial(*arguments, theta[None, :]))
            x_final[:, group], running[group] = y[:-1], y[-1]
            t_final[group] = t.ravel()


def _segment_function(rhs: cs.Function, n: int, m: int, l: int, nodes: np.ndarray,
                      width: float, substeps: int, law) -> cs.Function:
    """One segment of `width` with the control through `nodes`, `substeps` GBS steps, the
    control applied by `law`."""
    y0 = cs.SX.sym("y0", n + 1)
    Uk = cs.SX.sym("Uk", m, nodes.size)
    P = cs.SX.sym("P", l)
    start = cs.SX.sym("start")

    def f(state, s):
        """The ODE and running cost at segment fraction s (a number)."""
        control = cs.mtimes(Uk, cs.DM(lagrange_matrix(nodes, np.array([s]))[0]))
        t = start + width * s
        return rhs(state[:n], law.apply(control, state[:n], t), P, t)

    y = y0
    for j in range(substeps):
        y = _extrapolated_step(f, y, j / substeps, 1.0 / substeps, width)
    return cs.Function("segment", [y0, Uk, P, start], [y])


def _extrapolated_step(f, y0, s0, ds, width):
    """One Gragg-Bulirsch-Stoer step over [s0, s0 + ds] of the segment (order 12); s0, ds
    and width are numbers or CasADi symbols.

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


def choose_fast_replayer(problem: Problem, control: Control, probes: np.ndarray,
                         tolerance: float = TOLERANCE, x_start: np.ndarray | None = None
                         ) -> FastReplayer | None:
    """The fast replay with the smallest power-of-two step count K per segment whose J on
    the probe columns is within `tolerance`: it must agree with 2 K steps (whose error is
    2^12 times smaller) and with the adaptive replay. None when MAX_SUBSTEPS does not get
    there (a stiff or rough problem: the caller falls back to the adaptive replay), and
    when the adaptive replay fails on a probe: the fast one could not be checked where the
    draws are hardest (a fixed step goes unstable there and may still end finite)."""
    control = as_law(control)
    mesh = control.pieces
    replay, failed = Replayer(problem).run_each(control, probes, x_start)
    reference = replay.J
    finite = ~failed & np.isfinite(reference)
    if (failed | ~(finite | replay.no_stop)).any() or not finite.any():
        return None  # leave every draw to the adaptive replay, which says which fail
    probes, reference = probes[:, finite], reference[finite]
    if problem.stop is not None:  # J and the stop time must both agree
        assert replay.t_final is not None
        reference = np.concatenate([reference, replay.t_final[finite]])
    allowed = tolerance * np.maximum(1.0, np.abs(reference))
    change = np.inf

    def outcome(replayer):
        result = replayer.run(control, probes, x_start, probe=True)
        return result.J if problem.stop is None else np.concatenate([result.J,
                                                                     result.t_final])

    coarse = FastReplayer(problem, mesh, 1, control)
    coarse_J = outcome(coarse)
    while coarse.substeps <= MAX_SUBSTEPS:
        if deadline.expired():
            return None  # the alpha's budget is spent: no finer graph is built
        fine = FastReplayer(problem, mesh, 2 * coarse.substeps, control)
        fine_J = outcome(fine)
        difference = np.max(np.abs(coarse_J - fine_J) / allowed) \
            if np.all(np.isfinite(fine_J)) else np.inf
        if difference <= 1.0 and np.all(np.abs(coarse_J - reference) <= 10 * allowed):
            stops = replay.t_final[finite] if replay.t_final is not None else \
                np.full(probes.shape[1], control.tf)
            coarse.references = {probes[:, j].tobytes(): (float(J), float(stop)) for j, (J, stop)
                                 in enumerate(zip(replay.J[finite], stops))}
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
