"""Replay an open-loop control on (perturbed) models with an accurate adaptive integrator.

The control is a `ControlSignal`, the scheme's interpolant itself: on each segment the
Lagrange polynomial through its values at the segment's points, with jumps allowed
between segments. The integrator is restarted at every breakpoint of the signal, so it
never steps across a jump.
Many draws are integrated together as one stacked system: one evaluation per stage of the
dynamics mapped over the draws, on arrays set up once a segment (`_ColumnsOde`, a
`buffered.BufferedCall`: about a microsecond where a call with numpy arrays costs 60-80).

With a stopping condition s(x, p, t) (free final time, `time.stop`) a replay ends at the
first zero of s after its start: sign changes of s are looked for at every integrator
step, and each draw's zero is located on the step's dense output (brentq, to about 1e-14
in time; the interpolant is as accurate as the integration). Past the nominal tf the
control holds u(tf); a draw that has not stopped by the problem's replay limit is marked
as such, with NaN for its numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from .._model.problem import Problem
from .._numerics.control_law import Control, ControlLaw, as_law
from .._numerics.lagrange import lagrange_symbolic
from .buffered import BufferedCall, MapsByColumns
from .limits import Meter

RTOL = 1e-11
ATOL = 1e-12


@dataclass
class Replay:
    """Outcome of replaying one control on S models: finals and costs per draw."""

    x_final: np.ndarray  # (n, S)
    running: np.ndarray  # (S,) integral of L from the start time to tf
    J: np.ndarray  # (S,) phi(x(tf), p, tf) + running
    t_final: np.ndarray | None = None  # (S,) where each replay ended (its stop time)
    no_stop: np.ndarray = None  # type: ignore[assignment]  # (S,) bool; set when None

    def __post_init__(self):
        samples = self.J.shape[0]
        if self.no_stop is None:
            self.no_stop = np.zeros(samples, dtype=bool)


class Replayer:
    """Integrates x' = f(x, u(t), p, t) and the running cost under a fixed control."""

    def __init__(self, problem: Problem, rtol: float = RTOL, atol: float = ATOL):
        self.problem = problem
        self.rtol, self.atol = rtol, atol
        self._dense_ode: cs.Function | None = None  # built on first use (`_ode_on`)
        self._mapped = MapsByColumns()
        self.phi = problem.terminal_function_of_time()
        self.stop = problem.stop_function() if problem.stop is not None else None
        self._meter = Meter(0)  # the evaluations the current replay may still take

    def run(self, control: Control, P: np.ndarray, x_start: np.ndarray | None = None,
            t_start: float | None = None) -> Replay:
        """Replay `control` for parameter columns P (l, S) up to the signal's tf.

        Starts from x_start (n,) or (n, S) at t_start (default: x(t0) at t0), so a
        replay from time t gives the cost-to-go from t.
        """
        P = self._columns(P)
        control = as_law(control)
        self._reset_budget(control)
        if self.stop is not None:
            return self._run_to_stop(control, P, x_start, t_start)
        y = self.integrate(control, P, x_start, t_start, control.tf)
        x_final, running = y[:-1], y[-1]
        phi = np.asarray(self.phi(x_final, P, control.tf)).reshape(-1)
        return Replay(x_final=x_final, running=running, J=phi + running,
                      t_final=np.full(P.shape[1], control.tf))

    def run_from(self, control: Control, P: np.ndarray, x_start: np.ndarray,
                 t_start: np.ndarray) -> Replay:
        """`run` from a start time of each column's own, t_start (S,): a phase that a
        draw enters at its own event (the one before it stopped). Every draw is first
        brought to the breakpoint of the control's mesh at or after the latest start,
        one segment at a time on its own time scale (t = a_j + sigma (b - a_j)), holding
        u(t0) before t0, so the integrator never steps across a breakpoint; then all
        are replayed from there together. A draw that would start after the control's tf
        fails (NaN)."""
        P = self._columns(P)
        control = as_law(control)
        mesh = control.pieces
        samples = P.shape[1]
        self._reset_budget(control)  # the pieces before the common start (run: the rest)
        t_start = np.asarray(t_start, dtype=float).reshape(samples)
        y = self._start(x_start, samples)
        late = ~(t_start < mesh.tf) & np.isfinite(t_start)
        t_start = np.where(late | ~np.isfinite(t_start), mesh.t0, t_start)
        boundaries = mesh.boundaries
        target = int(np.searchsorted(boundaries, t_start.max(), side="left"))
        early = t_start < mesh.t0
        if early.any():
            y = self._stretched(y, control, None, t_start, mesh.t0, P, early)
        for k in range(target):
            a = np.maximum(t_start, boundaries[k])
            active = a < boundaries[k + 1]
            if active.any():
                y = self._stretched(y, control, k, a, float(boundaries[k + 1]), P, active)
        replay = self.run(control, P, y[:-1], t_start=float(boundaries[target]))
        replay.running = replay.running + y[-1]
        replay.J = replay.J + y[-1]
        for array in (replay.running, replay.J):
            array[late] = np.nan
        replay.x_final[:, late] = np.nan
        return replay

    def _stretched(self, y, control: ControlLaw, k: int | None, a: np.ndarray, b: float,
                   P, active) -> np.ndarray:
        """[x; running cost] of every draw after [a_j, b] (k None: before t0, u(t0)
        held; else on segment k's polynomial), each draw on its own time scale; the draws
        not `active` are frozen."""
        from scipy.integrate import solve_ivp

        shape, samples = y.shape, y.shape[1]
        n = self.problem.n
        width = np.where(active, b - a, 0.0)
        ode = self._mapped(self._ode_function(), samples)
        tick = self._meter.segment(1.0)  # in sigma: the evaluations, stalls, the deadline
        apply = control.on_segment(0 if k is None else k)
        if k is None:
            held = control.reference(np.array([control.pieces.t0]))[:, :1]
        else:
            values, _, start, span = control.segment(k)

        def rhs(sigma, flat):
            tick(sigma)
            t = a + sigma * width
            state = flat.reshape(shape)[:n]
            if k is None:
                u_ref = np.repeat(held, samples, axis=1)
            else:
                u_ref = values @ control.pieces.basis(k, (t - start) / span).T
            xdot, running = ode(state, apply(u_ref, state, t), P, t[None, :])
            return (np.vstack([np.asarray(xdot), np.asarray(running)]) * width).ravel()

        with np.errstate(over="ignore", invalid="ignore"):
            result = solve_ivp(rhs, (0.0, 1.0), y.ravel(), method="DOP853", rtol=self.rtol,
                               atol=self.atol)
        if not result.success or not np.all(np.isfinite(result.y[:, -1])):
            raise FloatingPointError(f"replay failed entering at its own time: "
                                     f"{result.message}")
        return result.y[:, -1].reshape(shape)

    def _reset_budget(self, control: Control) -> None:
        self._meter = Meter(control.pieces.segments)

    def _start(self, x_start, samples: int) -> np.ndarray:
        """[x; 0] for every draw: x_start (n,) or (n, S), default x(t0)."""
        problem = self.problem
        x = problem.x0 if x_start is None else np.asarray(x_start, dtype=float)
        x = np.broadcast_to(x.reshape(problem.n, -1), (problem.n, samples)).copy()
        return np.vstack([x, np.zeros((1, samples))])

    def _run_to_stop(self, control: ControlLaw, P: np.ndarray, x_start, t_start
                     ) -> Replay:
        """Replay every column until its first zero of the stopping condition after the
        start, holding u(tf) past tf, up to the problem's replay limit."""
        from scipy.optimize import brentq

        problem, mesh = self.problem, control.pieces
        n, samples = problem.n, P.shape[1]
        t_start = mesh.t0 if t_start is None else float(t_start)
        y = self._start(x_start, samples)
        t_stop = np.full(samples, np.nan)
        y_stop = np.full((n + 1, samples), np.nan)
        open_ = np.ones(samples, dtype=bool)
        s_previous = self._stop_values(y, P, t_start)
        pieces: list[tuple[int | None, float, float]] = [
            (k, max(mesh.boundaries[k], t_start), mesh.boundaries[k + 1])
                  for k in range(mesh.segments) if mesh.boundaries[k + 1] > t_start]
        limit = problem.replay_end(mesh.tf)
        if limit > max(mesh.tf, t_start):
            pieces.append((None, max(mesh.tf, t_start), limit))
        for k, a, b in pieces:
            if not np.all(np.isfinite(y[:, open_])):
                raise FloatingPointError("replay diverged before reaching its stop")
            steps, states, interpolants = self._dense(y, control, k, a, b, P, open_)
            for i in range(1, steps.size):
                s_now = self._stop_values(states[:, :, i], P, steps[i])
                started = s_previous != 0
                s_previous = np.where(started, s_previous, s_now)  # a start on s = 0
                crossing = open_ & started & (s_previous * s_now <= 0)
                for j in np.flatnonzero(crossing):
                    t_j = self._locate(brentq, interpolants[i - 1], int(j), P[:, j], steps[i - 1],
                                       steps[i], s_now[j])
                    y_j = np.asarray(interpolants[i - 1](t_j)).reshape(n + 1, samples)[:, j]
                    t_stop[j], y_stop[:, j], open_[j] = t_j, y_j, False
                s_previous = s_now
            y = states[:, :, -1]
            if not open_.any():
                break
        x_final, running = y_stop[:-1], y_stop[-1]
        with np.errstate(invalid="ignore"):
            phi = np.asarray(self.phi(x_final, P, np.where(open_, mesh.tf, t_stop)[None, :])
                             ).reshape(-1)
        J = phi + running
        return Replay(x_final=x_final, running=running, J=J, t_final=t_stop, no_stop=open_)

    def _stop_values(self, y: np.ndarray, P: np.ndarray, t: float) -> np.ndarray:
        assert self.stop is not None
        return np.asarray(self.stop(y[:-1], P, t)).reshape(-1)

    def _locate(self, brentq, interpolant, j: int, p: np.ndarray, a: float, b: float,
                s_b: float) -> float:
        """The zero of s for draw j inside the step [a, b] of the dense output."""
        if s_b == 0:
            return float(b)
        n = self.problem.n

        def s_of(t):
            state = np.asarray(interpolant(t)).reshape(n + 1, -1)[:-1, j]
            return float(np.asarray(self.stop(state, p, t)).ravel()[0])

        s_a = s_of(a)
        if s_a == 0:
            return float(a)
        if s_a * s_b > 0:  # the step's end values disagree with the interpolant: take b
            return float(b)
        return float(brentq(s_of, a, b, xtol=1e-15 * max(1.0, abs(b)), rtol=1e-15,
                            maxiter=200))

    def _dense(self, y, control: ControlLaw, k, a, b, P, active):
        """Integrate segment k (None: the hold of u(tf) past tf) over [a, b] with dense
        output; the draws not `active` are frozen. (step times, states (n + 1, S, T),
        the step interpolants)."""
        shape = y.shape
        rate = self._rate(control, k, P, shape)
        mask = np.where(active, 1.0, 0.0)[None, :]

        def rhs(t, flat):
            return (rate(t, flat).reshape(shape) * mask).ravel()

        from scipy.integrate import solve_ivp

        with np.errstate(over="ignore", invalid="ignore"):
            result = solve_ivp(rhs, (a, b), y.ravel(), method="DOP853", rtol=self.rtol,
                               atol=self.atol, dense_output=True)
        if not result.success or not np.all(np.isfinite(result.y[:, -1])):
            raise FloatingPointError(f"replay failed on [{a:.6g}, {b:.6g}]: {result.message}")
        return result.t, result.y.reshape(*shape, -1), result.sol.interpolants

    def _rate(self, control: ControlLaw, k, P, shape):
        """rhs(t, flat) of the stacked system on segment k, or past tf when k is None:
        the law's control from the reference polynomial at t and the states."""
        ode = self._ode_on(P)
        tick = self._meter.segment(float(control.pieces.h[-1 if k is None else k]))
        apply = control.on_segment(k)
        if k is None:
            held = control.reference(np.array([control.tf]))[:, :1]

            def u_at(t, x):
                return apply(held, x, t)
        else:
            values, _, start, width = control.segment(k)
            pieces = control.pieces

            def u_at(t, x):
                weights = pieces.basis(k, np.array([(t - start) / width]))[0]
                return apply((values @ weights)[:, None], x, t)

        def rate(t, flat):
            tick(t)
            state = flat.reshape(shape)
            xdot, running = ode(state[:-1], u_at(t, state[:-1]), t)
            return np.vstack([xdot, running]).ravel()
        return rate

    def _ode_function(self) -> cs.Function:
        """(x, u, p, t) -> (f, L), dense, built once."""
        problem = self.problem
        if self._dense_ode is None:  # dense: BufferedCall's arrays hold every entry
            self._dense_ode = cs.Function(
                "ode", [problem.x, problem.u, problem.p, problem.t],
                [cs.densify(problem.f), cs.densify(problem.running)])
        return self._dense_ode

    def _ode_on(self, P: np.ndarray) -> _ColumnsOde:
        """The dynamics and running cost on P's columns (`_ColumnsOde`)."""
        problem = self.problem
        return _ColumnsOde(self._mapped(self._ode_function(), P.shape[1]), P, problem.n,
                           problem.m)

    def run_each(self, control: Control, P: np.ndarray, x_start: np.ndarray | None = None,
                 t_start: np.ndarray | None = None) -> tuple[Replay, np.ndarray]:
        """Like `run` (`run_from` with the start times t_start (S,)), but a draw whose
        replay fails does not take the others with it: (replay with NaN for failed
        draws, a boolean mask of the draws that failed)."""
        P = self._columns(P)
        control = as_law(control)

        def one_run(P, x, t):
            if t is None:
                return self.run(control, P, x)
            t = np.asarray(t, dtype=float)
            if np.all(t == t.flat[0]):  # one start for all: from there (a stop included)
                return self.run(control, P, x, t_start=float(t.flat[0]))
            return self.run_from(control, P, x, t)

        try:
            return one_run(P, x_start, t_start), np.zeros(P.shape[1], dtype=bool)
        except (FloatingPointError, ValueError, OverflowError):
            pass
        n, samples = self.problem.n, P.shape[1]
        replay = Replay(x_final=np.full((n, samples), np.nan), running=np.full(samples, np.nan),
                        J=np.full(samples, np.nan), t_final=np.full(samples, np.nan))
        failed = np.zeros(samples, dtype=bool)
        x_columns = None if x_start is None else \
            np.broadcast_to(np.asarray(x_start, dtype=float).reshape(n, -1), (n, samples))
        for j in range(samples):
            try:
                one = one_run(P[:, j:j + 1], None if x_columns is None else x_columns[:, j],
                              None if t_start is None else np.asarray(t_start)[j:j + 1])
            except (FloatingPointError, ValueError, OverflowError):
                failed[j] = True
                continue
            replay.x_final[:, j], replay.running[j], replay.J[j] = \
                one.x_final[:, 0], one.running[0], one.J[0]
            assert replay.t_final is not None and one.t_final is not None
            replay.t_final[j], replay.no_stop[j] = one.t_final[0], one.no_stop[0]
        return replay, failed

    def integrate(self, control: Control, P: np.ndarray, x_start: np.ndarray | None,
                  t_start: float | None, t_end: float) -> np.ndarray:
        """[x; integral of L] at t_end, (n + 1, S), from x_start at t_start."""
        control = as_law(control)
        mesh = control.pieces
        P = self._columns(P)
        self._reset_budget(control)
        samples = P.shape[1]
        t_start = mesh.t0 if t_start is None else float(t_start)
        y = self._start(x_start, samples)
        first = int(mesh.segment_of(np.array([t_start]))[0])
        for k in range(first, mesh.segments):
            a, b = max(mesh.boundaries[k], t_start), min(mesh.boundaries[k + 1], t_end)
            if b - a <= 0:
                continue
            y = self._segment(y, control, k, a, b, P)[:, :, -1]
        return y

    def trajectories(self, control: Control, P: np.ndarray, per_segment: int = 10,
                     x_start: np.ndarray | None = None, stops: np.ndarray | None = None):
        """(t, x) with x (n, S, len(t)): the states of every draw on the fine grid of the
        signal's mesh (`per_segment` points a segment and tf), from x_start (default
        x(t0)). With a stopping condition each draw's path ends at its stop (NaN after
        it), the grid going on past tf, with u(tf) held, as far as the last stop; `stops`
        gives the draws' stop times where a replay already found them (else they are
        found here)."""
        control = as_law(control)
        problem, mesh = self.problem, control.pieces
        P = self._columns(P)
        self._reset_budget(control)
        samples = P.shape[1]
        y = self._start(x_start, samples)
        pieces, times = [y[:-1, :, None]], [np.array([mesh.t0])]
        ends = None
        if self.stop is not None:
            if stops is None:
                stops = self._run_to_stop(control, P, x_start, None).t_final
            assert stops is not None
            ends = np.where(np.isfinite(stops), stops, problem.replay_end(mesh.tf))
            self._reset_budget(control)
        intervals: list[tuple[int | None, float, float]] = [
            (k, mesh.boundaries[k], mesh.boundaries[k + 1]) for k in range(mesh.segments)]
        if ends is not None and ends.max() > mesh.tf:
            width = max(mesh.h[-1], (ends.max() - mesh.tf) / 200)  # at most 200 pieces
            count = int(np.ceil((ends.max() - mesh.tf) / width))
            intervals += [(None, mesh.tf + i * width, mesh.tf + (i + 1) * width)
                          for i in range(count)]
        for k, a, b in intervals:
            grid = _fine(a, b, per_segment)
            path = self._segment(y, control, k, a, b, P, grid)
            pieces.append(path[:-1])
            times.append(grid)
            y = path[:, :, -1]
        t, x = np.concatenate(times), np.concatenate(pieces, axis=2)
        if ends is not None:
            x[:, t[None, :] > ends[:, None]] = np.nan
        return t, x

    @staticmethod
    def grid(control: Control, per_segment: int = 10) -> np.ndarray:
        """The times `trajectories` returns: t0, then `per_segment` a segment up to its end."""
        mesh = control.pieces
        return np.concatenate([[mesh.t0]] + [_fine(a, b, per_segment) for a, b in
                                             zip(mesh.boundaries[:-1], mesh.boundaries[1:])])

    def _columns(self, P) -> np.ndarray:
        P = np.atleast_2d(np.asarray(P, dtype=float))
        return P if P.shape[0] == self.problem.l else P.reshape(self.problem.l, -1)

    def _segment(self, y, control: ControlLaw, k, a, b, P, t_eval=None):
        """[x; running cost] of every draw at t_eval (default: b only), (n + 1, S, T), on
        segment k (None: the hold of u(tf) past tf)."""
        rhs = self._rate(control, k, P, y.shape)
        shape = y.shape

        from scipy.integrate import solve_ivp  # 0.2 s to import: only when replaying

        if not np.all(np.isfinite(y)):
            raise FloatingPointError(f"replay diverged before segment {k}")
        with np.errstate(over="ignore", invalid="ignore"):
            result = solve_ivp(rhs, (a, b), y.ravel(), method="DOP853", rtol=self.rtol,
                               atol=self.atol, t_eval=[b] if t_eval is None else t_eval)
        if not result.success or not np.all(np.isfinite(result.y)):
            where = "past tf" if k is None else f"on segment {k}"
            raise FloatingPointError(f"replay failed {where}: {result.message}")
        return result.y.reshape(*shape, -1)


class _ColumnsOde:
    """(x (n, S), u (m, S) or (m, 1), t) -> (xdot (n, S), L (S,)) for fixed parameter
    columns P (l, S): the problem's dynamics, densified and mapped over the S columns, on
    a BufferedCall. The results are overwritten by the next call: copy what is kept. One
    instance serves one integration (one thread)."""

    def __init__(self, mapped: cs.Function, P: np.ndarray, n: int, m: int):
        samples = P.shape[1]
        self._call = BufferedCall(mapped)
        x, u, parameters, self._t = self._call.inputs
        parameters[:] = np.asarray(P, dtype=float).ravel(order="F")
        self.x, self.u = x.reshape((n, samples), order="F"), u.reshape((m, samples), order="F")
        xdot, self._running = self._call.outputs
        self.xdot = xdot.reshape((n, samples), order="F")

    def __call__(self, x, u, t) -> tuple[np.ndarray, np.ndarray]:
        self.x[...] = x
        self.u[...] = u
        self._t[:] = t
        self._call()
        return self.xdot, self._running


def _fine(a: float, b: float, count: int) -> np.ndarray:
    """`count` equal steps from a to b, after a, ending on b exactly (a + (b - a) * k / k may
    round past b, which solve_ivp refuses as outside its span)."""
    grid = a + (b - a) * np.arange(1, count + 1) / count
    grid[-1] = b
    return grid


class CompiledReplay:
    """One parameter column replayed segment by segment with CVODES (Adams, in C): the
    cheap check that a solved control reproduces its J (`Refinement.judge`). The control
    polynomial of each set of segment points is a CasADi expression in the segment
    fraction s; the integrator of each is built once."""

    def __init__(self, problem: Problem, rtol: float = 1e-10, atol: float = 1e-14):
        self.problem, self.rtol, self.atol = problem, rtol, atol
        self.phi = problem.terminal_function_of_time()
        self._integrators: dict[tuple, object] = {}  # (points, law key) -> CVODES

    def _integrator(self, radau: np.ndarray, law: ControlLaw):
        """CVODES on one segment whose control goes through the points `radau`."""
        key = (radau.tobytes(), law.key)
        if key not in self._integrators:
            degree = radau.size
            import casadi as cs

            problem = self.problem
            n, m, l = problem.n, problem.m, problem.l
            y, s = cs.SX.sym("y", n + 1), cs.SX.sym("s")
            start, width = cs.SX.sym("start"), cs.SX.sym("width")
            values, p = cs.SX.sym("U", m, degree), cs.SX.sym("p", l)
            u = law.apply(cs.mtimes(values, lagrange_symbolic(radau, s)), y[:n],
                          start + width * s)
            rate = cs.substitute(cs.vertcat(problem.f, problem.running),
                                 cs.vertcat(problem.x, problem.u, problem.p, problem.t),
                                 cs.vertcat(y[:n], u, p, start + width * s))
            dae = {"x": y, "t": s, "p": cs.vertcat(cs.vec(values), p, start, width),
                   "ode": width * rate}
            self._integrators[key] = cs.integrator(
                "segment", "cvodes", dae, 0.0, 1.0,
                {"abstol": self.atol, "reltol": self.rtol, "linear_multistep_method": "adams",
                 "max_num_steps": 100000})
        return self._integrators[key]

    def cost(self, control: Control, p: np.ndarray,
             x_start: np.ndarray) -> float:
        """J of the control (a law, or a signal replayed open loop) from x_start with
        parameters p; NaN when the replay fails."""
        control = as_law(control)
        mesh = control.pieces
        p = np.asarray(p, dtype=float).ravel()
        y = np.concatenate([np.asarray(x_start, dtype=float).ravel(), [0.0]])
        # points -> their integrator on this call's buffers: (call, x0, p, xf), about 90 us a
        # segment less than a call with numpy arrays
        calls: dict[int, tuple[BufferedCall, np.ndarray, np.ndarray, np.ndarray]] = {}
        try:
            for k in range(mesh.segments):
                values, radau, start, width = control.segment(k)
                degree = radau.tobytes()
                if degree not in calls:
                    integrator = self._integrator(radau, control)
                    call = BufferedCall(integrator)
                    calls[degree] = (call, call.inputs[integrator.index_in("x0")],
                                     call.inputs[integrator.index_in("p")],
                                     call.outputs[integrator.index_out("xf")])
                call, x0, parameters, xf = calls[degree]
                x0[:] = y
                parameters[:] = np.concatenate([values.ravel(order="F"), p, [start, width]])
                call()
                y = xf.copy()
        except RuntimeError:  # CVODES gave up (a blow-up, too many steps)
            return float("nan")
        return float(np.asarray(self.phi(y[:-1], p, mesh.tf)).ravel()[0]) + float(y[-1])
