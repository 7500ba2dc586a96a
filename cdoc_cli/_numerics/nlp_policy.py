"""How cdoc drives IPOPT on any NLP, whatever transcription built it.

An `NlpPolicy` holds one NLP (CasADi's x, p, f, g and the bounds of x and g) and the
IPOPT solvers made of it: the cold one, a warm-started one (a small barrier parameter and
tight bound pushes keep the iterate where a neighbouring alpha's primal-dual solution
starts it), a short one for the polish and a tightening one. It knows vectors, not
meshes: a transcription turns its `Outcome` into a `Solution`.

The policy: solve cold, or warm from a primal-dual point; polish (solve again without the
inequalities a point does not touch, putting back any the result crosses); tighten
(drive the barrier down until the duality gap it leaves is about a target); measure the
gap (`barrier_gap`) and whether a point touches an inequality; map IPOPT's return status
to cdoc's status names.
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import casadi as cs
import numpy as np

from . import deadline, isolated
from .scaling import NlpScaling

# IPOPT options for a solve started from a neighbouring alpha's primal-dual solution: a
# small barrier parameter and tight bound pushes keep the iterate where it starts.
WARM_START = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
}

IPOPT_STATUS = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "acceptable",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "max_iter",
    "Restoration_Failed": "restoration_failed",
    "Invalid_Number_Detected": "nan_or_inf",
    "Error_In_Step_Computation": "step_failed",
    "Search_Direction_Becomes_Too_Small": "search_direction_too_small",
    "Diverging_Iterates": "diverging",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
    "User_Requested_Stop": "interrupted",
    "Not_Enough_Degrees_Of_Freedom": "too_few_degrees_of_freedom",
    "Invalid_Option": "invalid_ipopt_option",
    "Solver_Process_Died": "solver_died",  # a forked solve (isolated.py) that crashed
}

POLISH_GAP = 1e-9  # relative distance beyond which a bound counts as not touched
# Relative distance within which an inequality counts as active for suspecting a corner of
# the control (NlpPolicy.touches): IPOPT ends 1e-9 to 1e-6 off an active bound, and a
# false suspicion costs only the check.
ACTIVE_GAP = 1e-4
# A polish starts at the solution: every one that converged on the problems of problems/,
# problems/published/, tests/problems/ and benchmarks/ took at most 8 iterations, and one
# that does not converge can cost seconds an iteration (the Goddard rocket: 60 iterations
# in 12 s, for a solve of 0.6 s), so 20 iterations is where a polish is given up.
POLISH_ITERATIONS = 20
TIGHTEN_SECONDS = 10.0  # a tightening is a few iterations; past this it is given up
POLISH_RUNAWAY = 1e4  # a polish whose iterate grows this much past its start has run off
# A solve warm-started from a neighbouring alpha takes a few dozen iterations; one that
# needs more than this has left its neighbourhood (issue 23: a warm start ran for 9.5
# minutes where the cold one took 38 s) and is given up, so the study retries it cold.
WARM_MAX_ITER = 500
# A solve started (primal only) from a converged solution on another mesh, as refinement
# and the degree + 2 check start theirs, takes tens of iterations; one past this is lost
# (a control ringing on a singular arc: the bang-bang problem at alpha = 1 took 169 s on
# 1427 points), and ends `max_iter` so that refinement stops with the reason.
STARTED_MAX_ITER = 500
# MUMPS's fill-reducing ordering on a large NLP. Its automatic choice (7) takes AMF on
# cdoc's KKT systems; QAMD (6) factors them faster: on the quadrotor 3.7 against 4.4 ms an
# iteration at 25 x 4, 6.6 against 16 at 50 x 4, 25 against 35 at 100 x 4, 58 against 71
# at 200 x 4, with J equal to 1e-14 (issue 25, benchmarks/run.py). The pivots differ, so
# IPOPT's path differs too: from the hanging chain's guess (20 x 4, 750 variables) QAMD
# ends at a wrong point where the automatic ordering converges. Small NLPs, where the
# factorisation is cheap anyway, keep the automatic ordering; `solver.ipopt:
# {mumps_pivot_order: ...}` overrides both.
QAMD_ORDER, QAMD_VARIABLES = 6, 3000
# From this many variables a solve runs in a forked child the alpha's deadline can kill
# (isolated.py): IPOPT stops at the deadline between iterations only, and one iteration on
# a large NLP can hold a MUMPS factorization for minutes. Below it a fork's few
# milliseconds would be much of a solve.
ISOLATE_VARIABLES = 5000


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT's tolerance and iteration limit, and the numerical pass-through options
    (already checked against the allow-list)."""

    tol: float = 1e-8
    max_iter: int = 3000
    ipopt: dict = field(default_factory=dict)
    max_seconds: float = float("inf")  # IPOPT's max_wall_time, per solve
    scaling: str = "auto"  # transcription.scaling: auto (scaling.py) or none


@dataclass(frozen=True)
class Outcome:
    """One IPOPT run: the point it ended at and what it said."""

    w: np.ndarray  # the variables
    status: str  # cdoc's name of IPOPT's return status (IPOPT_STATUS)
    return_status: str  # IPOPT's own
    iterations: int
    solve_s: float
    functions_s: float  # of solve_s, the time spent in the NLP's functions
    warm: dict = field(repr=False)  # x, lam_x, lam_g as CasADi DMs, to restart from


def check_ipopt_options(options: dict) -> str | None:
    """Why IPOPT refuses the pass-through options (solver.ipopt), or None if it takes them.

    Tried on a one-variable problem, with IPOPT's own complaints (printed on the C
    stdout) silenced: an unknown name or a bad value fails when the solver is built."""
    x = cs.SX.sym("x")
    settings = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                "error_on_fail": False, "ipopt.max_iter": 1,
                **{f"ipopt.{key}": value for key, value in options.items()}}
    try:
        with _quiet_stdout():
            solver = cs.nlpsol("probe", "ipopt", {"x": x, "f": (x - 1) ** 2}, settings)
            solver(x0=0)
    except RuntimeError as error:
        unknown = [line for line in str(error).splitlines() if "No such IPOPT option" in line]
        if unknown:
            return unknown[-1].split(": ", 1)[-1]
        return "IPOPT refused a value among " + ", ".join(f"{k}: {v}" for k, v in options.items())
    if solver.stats().get("return_status") == "Invalid_Option":
        return "IPOPT refused a value among " + ", ".join(f"{k}: {v}" for k, v in options.items())
    return None


@contextmanager
def _quiet_stdout():
    """Send file descriptor 1 (where IPOPT prints) to /dev/null for a moment."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def ipopt_settings(options: SolverOptions, variables: int = 0) -> tuple[dict, dict]:
    """CasADi/IPOPT options for the cold solver of an NLP of `variables` unknowns, and the
    user's pass-through part."""
    settings = {
        "ipopt.tol": options.tol,
        "ipopt.max_iter": options.max_iter,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "error_on_fail": False,
        "show_eval_warnings": False,
    }
    if np.isfinite(options.max_seconds):
        settings["ipopt.max_wall_time"] = float(options.max_seconds)
    if variables >= QAMD_VARIABLES:
        settings["ipopt.mumps_pivot_order"] = QAMD_ORDER
    user = {f"ipopt.{key}": value for key, value in options.ipopt.items()}
    settings.update(user)
    return settings, user


class _DeadlineCallback(cs.Callback):
    """IPOPT's iteration callback: asks the alpha's deadline (`deadline`) at every
    iteration, and stops the solve once it has passed. (IPOPT's own max_wall_time counts
    from the start of each solve; an alpha's refinement makes many.)"""

    def __init__(self, sizes: dict[str, int]):
        cs.Callback.__init__(self)
        self._sizes = sizes
        self.stopped = False
        self.construct("cdoc_deadline", {})

    def get_n_in(self):
        return cs.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return cs.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        return cs.Sparsity.dense(self._sizes.get(cs.nlpsol_out(i), 0), 1)

    def eval(self, arg):
        self.stopped = deadline.expired()
        return [1 if self.stopped else 0]


class NlpPolicy:
    """IPOPT on one NLP: `nlp` is CasADi's dict (x, p, f, g), the bounds are arrays.

    With a `scaling`, IPOPT solves the scaled NLP (scaling.py); every point, bound and
    multiplier the policy takes or gives is in the NLP's own (unscaled) form."""

    def __init__(self, nlp: dict, lbw: np.ndarray, ubw: np.ndarray, lbg: np.ndarray,
                 ubg: np.ndarray, options: SolverOptions, scaling: NlpScaling | None = None):
        self.scaling = scaling
        self.nlp = scaling.nlp(nlp) if scaling is not None else nlp  # what IPOPT solves
        self.lbw, self.ubw, self.lbg, self.ubg = lbw, ubw, lbg, ubg
        self.options = options
        self.constraints = cs.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])  # unscaled
        self.variable_count = int(nlp["x"].numel())
        x, g, p = (int(nlp[key].numel()) for key in ("x", "g", "p"))
        self._deadline = _DeadlineCallback({"x": x, "f": 1, "g": g, "lam_x": x,
                                            "lam_g": g, "lam_p": p})
        cold, user = ipopt_settings(options, self.variable_count)
        cold["iteration_callback"] = self._deadline
        self._warm_options = {**cold, **WARM_START,
                              "ipopt.max_iter": min(options.max_iter, WARM_MAX_ITER), **user}
        self._warm_solver: Any = None  # built on the first warm-started solve
        self._started_solver: Any = None  # and on the first solve started from a solution
        self._polish_solver: Any = None
        self.solver = cs.nlpsol("cdoc", "ipopt", self.nlp, cold)

    # -- solvers ------------------------------------------------------------------------

    @property
    def started_solver(self):
        """The cold solver with at most STARTED_MAX_ITER iterations, for a start from a
        solution on another mesh (built once, when first needed)."""
        if self._started_solver is None:
            cold, user = ipopt_settings(self.options, self.variable_count)
            cold["iteration_callback"] = self._deadline
            self._started_solver = self.another_solver(
                "cdoc_started", {**cold, "ipopt.max_iter": min(self.options.max_iter,
                                                               STARTED_MAX_ITER), **user})
        return self._started_solver

    @property
    def warm_solver(self):
        """The same NLP with IPOPT's warm-start options (built once, when first needed)."""
        if self._warm_solver is None:
            self._warm_solver = self.another_solver("cdoc_warm", self._warm_options)
        return self._warm_solver

    def polish_solver(self, start) -> cs.Function:
        """The warm-start solver with few iterations: a polish that does not converge at
        once is given up, not pursued. An iterate that grows past POLISH_RUNAWAY times
        the first polished start ends it too (IPOPT's diverging_iterates_tol): without
        the removed bounds a direction may have no curvature, and IPOPT's steps then run
        off, each dearer than the last. Built when first needed."""
        if self._polish_solver is None:
            if self.scaling is not None:
                start = self.scaling.to_scaled(start)
            scale = 1.0 + float(np.max(np.abs(np.asarray(start)), initial=0.0))
            options = {**self._warm_options, "ipopt.max_iter": POLISH_ITERATIONS,
                       "ipopt.diverging_iterates_tol": POLISH_RUNAWAY * scale}
            self._polish_solver = self.another_solver("cdoc_polish", options)
        return self._polish_solver

    def another_solver(self, name: str, options: dict):
        """An IPOPT solver of this NLP with other options, given the first solver's
        derivative functions instead of generating them again (a third of the build on
        Zermelo; the same iterates to the bit). Where the first has none to give (a
        quasi-Newton Hessian, say), they are generated."""
        try:
            shared = {option: self.solver.get_function(function) for option, function in
                      (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"),
                       ("grad_f", "nlp_grad_f"))}
        except RuntimeError:
            shared = {}
        return cs.nlpsol(name, "ipopt", self.nlp, {**options, **shared})

    # -- solving ------------------------------------------------------------------------

    def solve(self, par: np.ndarray, start: np.ndarray | None = None,
              warm: dict | None = None, bounds: dict | None = None, polish: bool = False,
              using: cs.Function | None = None) -> Outcome:
        """One IPOPT run at the parameters `par`: from the primal point `start`, or from
        the primal-dual point `warm` (x, lam_x, lam_g) with the warm-start solver (the
        short polish solver with `polish`, or the solver `using`, which a start from
        `start` takes too). `bounds` (lbx, ubx, lbg, ubg) replaces the NLP's. Ctrl-C
        inside IPOPT raises KeyboardInterrupt."""
        arguments: dict[str, Any] = dict(lbx=self.lbw, ubx=self.ubw, lbg=self.lbg,
                                         ubg=self.ubg, p=par)
        arguments.update(bounds or {})
        solver = using or self.solver
        if warm is not None:
            arguments.update(x0=warm["x"], lam_x0=warm["lam_x"], lam_g0=warm["lam_g"])
            solver = using or (self.polish_solver(warm["x"]) if polish else self.warm_solver)
        else:
            arguments["x0"] = start
        clock = time.perf_counter()
        left = deadline.remaining()
        if self.variable_count >= ISOLATE_VARIABLES and np.isfinite(left) and \
                isolated.available():
            try:
                finished, ran = isolated.run_isolated(lambda: self._run(solver, arguments),
                                                      max(left, 0.0))
            except RuntimeError:  # the child died (out of memory, a crash): this solve
                finished, ran = True, self._unfinished(arguments, "Solver_Process_Died")
            if not finished:  # killed at the deadline: the start is all there is
                ran = self._unfinished(arguments)
        else:
            ran = self._run(solver, arguments)
        elapsed = time.perf_counter() - clock
        x, lam_x, lam_g, return_status, iterations, functions_s = ran
        w = np.asarray(x).ravel()
        status = IPOPT_STATUS.get(return_status, return_status.lower())
        if status == "solved" and not np.all(np.isfinite(w)):
            status = "nan_or_inf"
        return Outcome(w=w, status=status, return_status=return_status,
                       iterations=iterations, solve_s=elapsed, functions_s=functions_s,
                       # CasADi DMs, handed back to IPOPT as they are by the next solve
                       warm={"x": cs.DM(x), "lam_x": cs.DM(lam_x), "lam_g": cs.DM(lam_g)})

    def _run(self, solver, arguments: dict) -> tuple:
        """One IPOPT run: (x, lam_x, lam_g as arrays, IPOPT's return status, iterations,
        seconds in the NLP's functions)."""
        self._deadline.stopped = False
        scaling = self.scaling
        result = solver(**(scaling.arguments(arguments) if scaling is not None else arguments))
        if scaling is not None:
            result = {"x": scaling.from_scaled(result["x"]),
                      "lam_x": scaling.lam_x_from_scaled(result["lam_x"]),
                      "lam_g": scaling.lam_g_from_scaled(result["lam_g"])}
        stats = solver.stats()
        return_status = str(stats.get("return_status", "unknown"))
        if return_status == "User_Requested_Stop" and self._deadline.stopped:
            return_status = "Maximum_WallTime_Exceeded"  # the alpha's budget, not Ctrl-C
        elif return_status == "User_Requested_Stop":
            raise KeyboardInterrupt  # Ctrl-C inside IPOPT: not a result to record
        return (np.asarray(result["x"]).ravel(), np.asarray(result["lam_x"]).ravel(),
                np.asarray(result["lam_g"]).ravel(), return_status,
                int(stats.get("iter_count", 0)),
                sum(value for key, value in stats.items() if key.startswith("t_wall_nlp_")))

    def _unfinished(self, arguments: dict,
                    return_status: str = "Maximum_WallTime_Exceeded") -> tuple:
        """What a run that did not finish leaves: its start, and `return_status` (IPOPT's
        wall-time status for one killed at the deadline)."""
        def start(key, size):
            value = arguments.get(key)
            return np.zeros(size) if value is None else \
                np.broadcast_to(np.asarray(value, dtype=float).ravel(), (size,)).copy()

        x = start("x0", self.variable_count)
        return (x, start("lam_x0", x.size), start("lam_g0", self.lbg.size), return_status,
                0, 0.0)

    def polish(self, warm: dict, par: np.ndarray, accept,
               rounds: int = 6) -> tuple[Any, dict] | None:
        """The point `warm` solved again with the inequalities it does not touch removed:
        IPOPT's barrier keeps an iterate off inactive bounds by about
        sqrt(barrier / weight), which J hardly notices but the co-states do
        (NOTES-numerics). A bound or path inequality counts as inactive where the point is
        farther from it than POLISH_GAP (relative to 1 + |bound|); if the polished point
        crosses one, that one is put back and the polish repeated.

        `accept(outcome)` turns a polished run into the caller's result, or None where it
        is no result (not solved); returns (that result, the bounds it was solved with),
        or None when nothing is inactive or the polish does not converge."""
        w = np.asarray(warm["x"]).ravel()
        g = self.constraint_values(w, par)
        keep_x = _touching(w, self.lbw, self.ubw) | self.flat(w, par, warm["lam_g"])
        keep_g = _touching(g, self.lbg, self.ubg)
        if keep_x.all() and keep_g.all():
            return None
        for _ in range(rounds):
            bounds = {"lbx": np.where(keep_x, self.lbw, -np.inf),
                      "ubx": np.where(keep_x, self.ubw, np.inf),
                      "lbg": np.where(keep_g, self.lbg, -np.inf),
                      "ubg": np.where(keep_g, self.ubg, np.inf)}
            start = {"x": warm["x"],
                     "lam_x": np.where(keep_x, np.asarray(warm["lam_x"]).ravel(), 0.0),
                     "lam_g": np.where(keep_g, np.asarray(warm["lam_g"]).ravel(), 0.0)}
            polished = accept(self.solve(par, warm=start, bounds=bounds, polish=True))
            if polished is None:
                return None
            pw = np.asarray(polished.warm["x"]).ravel()
            pg = self.constraint_values(pw, par)
            crossed_x = _crossed(pw, self.lbw, self.ubw) & ~keep_x
            crossed_g = _crossed(pg, self.lbg, self.ubg) & ~keep_g
            if not (crossed_x.any() or crossed_g.any()):
                return polished, bounds
            keep_x |= crossed_x
            keep_g |= crossed_g
        return None

    def tighten(self, warm: dict, par: np.ndarray, bounds: dict | None,
                gap: float) -> Outcome:
        """The point `warm` again, warm-started, with IPOPT's barrier driven on down until
        the duality gap it leaves (barrier_gap) is about `gap`: each inequality's
        complementarity at most `gap` over their number. IPOPT's tol bounds each
        complementarity, not their sum, and a bang-bang control on a fine mesh has
        hundreds of active bounds (minimum fuel on 401 points: J 1.9e-6 above the NLP's
        optimum at tol 1e-8; tightened in 3 iterations, 5e-8). At most POLISH_ITERATIONS
        iterations: where the barrier held a control off a bound it then meets (Goddard's
        boundary arc), the tightened path is another one, dearer to find than the gap is
        worth; and at most TIGHTEN_SECONDS of IPOPT's iterations. (A factorization is
        not interrupted: on the bang-bang problem at alpha = 1, whose control rings on a
        singular arc, MUMPS reallocated its memory over and over in the first one of a
        tightening on 1427 points for 160 s; without pivoting that fails at once, but
        Bryson-Denham's tightening then fails too.) `bounds` are the
        polish's, where it removed some."""
        limits = bounds or {"lbx": self.lbw, "ubx": self.ubw, "lbg": self.lbg,
                            "ubg": self.ubg}
        count = max(1, _inequality_count(limits))
        each = gap / count
        options = {**self._warm_options, "ipopt.compl_inf_tol": each,
                   "ipopt.bound_relax_factor": 0.0, "ipopt.max_iter": POLISH_ITERATIONS,
                   "ipopt.mu_min": min(1e-11, each / 10),
                   "ipopt.mu_init": max(self.barrier_gap(warm, par) / count, each),
                   "ipopt.max_wall_time": min(TIGHTEN_SECONDS, self.options.max_seconds)}
        return self.solve(par, warm=warm, bounds=bounds,
                          using=self.another_solver("cdoc_tight", options))

    # -- what a point is ----------------------------------------------------------------

    def constraint_values(self, w: np.ndarray, par: np.ndarray) -> np.ndarray:
        return np.asarray(self.constraints(w, par)).ravel()

    def touches(self, warm: dict, par: np.ndarray, variables: int) -> bool:
        """Whether the point sits within ACTIVE_GAP of a finite inequality bound of one of
        its first `variables` variables, or of an inequality constraint."""
        w = np.asarray(warm["x"]).ravel()
        g = self.constraint_values(w, par)
        return _touches(w[:variables], self.lbw[:variables], self.ubw[:variables]) or \
            _touches(g, self.lbg, self.ubg)

    def barrier_gap(self, warm: dict, par: np.ndarray) -> float:
        """|The sum of the products multiplier x distance to its bound| over every finite
        bound and inequality: how far IPOPT's interior point leaves the objective from the
        optimum of the NLP, above it by its barrier (the duality gap), below it where its
        bound relaxation lets a value cross a bound by 1e-8. It grows with the number of
        active bounds (a bang-bang control on a fine mesh)."""
        w = np.asarray(warm["x"]).ravel()
        g = self.constraint_values(w, par)
        total = 0.0
        for values, lam, lower, upper in (
                (w, warm["lam_x"], self.lbw, self.ubw),
                (g, warm["lam_g"], self.lbg, self.ubg)):
            lam = np.asarray(lam).ravel()
            inequality = lower < upper
            above = inequality & (lam > 0) & np.isfinite(upper)
            below = inequality & (lam < 0) & np.isfinite(lower)
            total += float(np.sum(lam[above] * (upper[above] - values[above])))
            total += float(np.sum(-lam[below] * (values[below] - lower[below])))
        return abs(total)

    def worst_violation(self, w: np.ndarray, par: np.ndarray) -> tuple[int, float] | None:
        """(index, size) of the constraint the point violates most, where that exceeds ten
        times IPOPT's tolerance; None otherwise."""
        g = self.constraint_values(w, par)
        violation = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        violation[~np.isfinite(g)] = np.inf
        if violation.size and violation.max() > 10 * self.options.tol:
            index = int(np.argmax(violation))
            return index, float(violation[index])
        return None

    def flat(self, w: np.ndarray, par: np.ndarray, lam_g) -> np.ndarray:
        """Variables along which the Lagrangian has no curvature at w (a zero diagonal of
        its Hessian): the polish keeps their bounds, because without one IPOPT's step
        along a linear direction runs off (minimum fuel's cost up + un went to -4e9, at
        seconds an iteration). All of them where the Hessian is not exact."""
        try:
            hessian = self.solver.get_function("nlp_hess_l")
        except RuntimeError:
            return np.ones(w.size, dtype=bool)
        if self.scaling is not None:  # the solver's Hessian is the scaled NLP's
            w, lam_g = self.scaling.to_scaled(w), self.scaling.lam_g_to_scaled(lam_g)
        diagonal = np.abs(np.asarray(cs.diag(hessian(w, par, 1.0, lam_g))).ravel())
        return diagonal <= 1e-14 * max(1.0, float(np.max(diagonal, initial=0.0)))


def _near(values: np.ndarray, lower: np.ndarray, upper: np.ndarray, gap: float) -> np.ndarray:
    """Entries within `gap` (relative to 1 + |bound|) of a finite bound."""
    near_lower = np.isfinite(lower) & (values - lower <= gap * (1 + np.abs(lower)))
    near_upper = np.isfinite(upper) & (upper - values <= gap * (1 + np.abs(upper)))
    return near_lower | near_upper


def _inequality_count(bounds: dict) -> int:
    """The finite bounds and inequality sides among NLP bounds (equalities aside)."""
    count = 0
    for lower, upper in ((bounds["lbx"], bounds["ubx"]), (bounds["lbg"], bounds["ubg"])):
        inequality = lower < upper
        count += int(np.sum(inequality & np.isfinite(lower)))
        count += int(np.sum(inequality & np.isfinite(upper)))
    return count


def _touching(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Entries whose value is within POLISH_GAP of a finite bound (or that are fixed)."""
    unbounded = ~np.isfinite(lower) & ~np.isfinite(upper)
    return _near(values, lower, upper, POLISH_GAP) | unbounded | (lower == upper)


def _touches(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Any inequality (lower < upper) with `values` within ACTIVE_GAP of a finite bound."""
    return bool(np.any(_near(values, lower, upper, ACTIVE_GAP) & (lower < upper)))


def _crossed(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Entries beyond a finite bound (by more than IPOPT's feasibility slack)."""
    slack = 1e-9 * (1 + np.abs(values))
    return (np.isfinite(lower) & (values < lower - slack)) | \
        (np.isfinite(upper) & (values > upper + slack))
