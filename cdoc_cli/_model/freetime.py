"""What a free final time means for the co-states, checked before anything is solved.

With a stopping condition s(x, p, t) = 0 a perturbed replay ends where s reaches zero,
and the co-states end on lambda(tf) = phi_x - c s_x, mu(tf) = phi_p - c s_p with
c = (phi_x f + phi_t + L) / sdot, sdot = s_x f + s_t (desensitize.augment). Three things
can go wrong, and each is said before solving:

- sdot is zero at tf whatever the solution, because the final values the file fixes make
  it so (a stop `x - 1` on a rest-to-rest transfer): c is infinite, the stop time of a
  perturbed replay is not differentiable, and the problem is refused.
- c contains the control (the stop's rate, the running cost or the terminal cost's rate
  depend on u at tf): a desensitized solve could shrink mu by turning the control at the
  last instant only, at no cost to J in the limit, so its J and mu would depend on the
  mesh. alpha > 0 is refused; alpha = 0 solves, with a note.
- no stop: replays end at the solved tf, which then does not move with p, so whatever J
  owes to tf is not in mu. A note says so.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from ..errors import InputError
from .augmented import Desensitized

PROBES = 5  # random points at which a rate is evaluated to see whether it is zero


def _control_terms(problem) -> list[str]:
    """Which parts of c contain the control."""
    u = problem.u
    terms = []
    if cs.depends_on(problem.stop_rate, u):
        terms.append("the stop's rate s_x f + s_t")
    if cs.depends_on(problem.running, u):
        terms.append("the running cost L")
    if cs.depends_on(cs.mtimes(cs.jacobian(problem.terminal, problem.x), problem.f), u):
        terms.append("the terminal cost's rate phi_x f")
    return terms


def _rate_is_zero_at_tf(problem) -> bool:
    """sdot vanishes at tf at every probe once the fixed final values are put in."""
    fixed = ~np.isnan(problem.xf)
    rate = problem.stop_rate_function()
    rng = np.random.default_rng(0)
    for _ in range(PROBES):
        x = np.where(fixed, np.nan_to_num(problem.xf), rng.uniform(0.5, 1.5, problem.n))
        u = rng.uniform(0.2, 0.8, problem.m)
        t = problem.tf * rng.uniform(0.9, 1.1)
        if abs(float(rate(x, u, problem.p0, t))) > 0.0:
            return False
    return True


def check_free_time(augmented: Desensitized, alphas: list[float], source: str) -> list[str]:
    """Refuse (InputError at time.stop) what cannot be desensitized; return the notes
    `show` and `solve` print."""
    problem = augmented.problem
    if not problem.free_time:
        return []
    if problem.stop is None:
        return ["no time.stop: every replay ends at the solved final time, which does not "
                "move with p, so mu does not count any sensitivity of J to p through tf"]
    fixed = [f"{s}(tf) = {v:g}" for s, v in zip(problem.states, problem.xf) if not np.isnan(v)]
    if _rate_is_zero_at_tf(problem):
        raise InputError(source, "time.stop", "the nominal path meets the stop tangentially: "
                         "its rate s_x f + s_t is zero at tf with the fixed final values "
                         f"({', '.join(fixed) or 'none'}), so the stop time of a perturbed "
                         "replay is not differentiable (c = (phi_x f + phi_t + L) / sdot is "
                         "infinite); stop on a quantity still changing at tf, or leave out "
                         "time.stop")
    terms = _control_terms(problem)
    if not terms:
        return []
    where = " and ".join(terms)
    if any(alpha > 0 for alpha in alphas):
        raise InputError(source, "time.stop", f"c = (phi_x f + phi_t + L) / sdot depends on "
                         f"the control at tf (through {where}): a desensitized solve (alpha "
                         "> 0) could lower mu by turning the control at the last instant "
                         "only, so J and mu would depend on the mesh. Make the control a "
                         "state driven by a bounded rate, or stop on a quantity whose rate "
                         "and costs do not contain the control; alpha = 0 solves as it is")
    return [f"c = (phi_x f + phi_t + L) / sdot depends on the control at tf (through {where}): "
            "mu is that of this control, continued as u(tf) past tf; alpha > 0 is refused"]


TANGENTIAL = 1e-6  # |sdot| (tf - t0) below this fraction of |s(t0)|: met tangentially


def tangential_stop(problem, solution) -> str:
    """Why the solved path meets its stop tangentially (then c is not defined and mu is
    not the replay's gradient), or "" when it crosses it. What the static probe of
    check_free_time cannot see: an sdot that merely happens to vanish at the optimum."""
    if problem.stop is None:
        return ""
    n = problem.n
    sdot = float(problem.stop_rate_function()(solution.Z[:n, -1], solution.U[:, -1],
                                              problem.p0, solution.tf))
    s0 = float(problem.stop_function()(solution.Z[:n, 0], problem.p0, solution.mesh.t0))
    duration = solution.tf - solution.mesh.t0
    if abs(sdot) * duration < TANGENTIAL * max(abs(s0), 1e-300):
        return (f"the solution meets the stop tangentially (sdot = {sdot:.3g} at tf): the "
                "stop time of a perturbed replay is not differentiable there, so mu is not "
                "its gradient")
    return ""


def early_stop(problem, solution, per_segment: int = 10) -> str:
    """Where the solved path reaches its stop before tf, or "": a replay ends at the
    first zero of s, so one that the nominal path meets early would end there, not at
    the tf the NLP solved for (the NLP imposes s = 0 at tf only)."""
    if problem.stop is None:
        return ""
    mesh = solution.mesh
    t = mesh.fine_times(per_segment)
    t = t[(t > mesh.t0) & (t < mesh.tf - 1e-9 * (mesh.tf - mesh.t0))]
    if t.size < 2:
        return ""
    x = solution.states_at(t)[:problem.n]
    s = np.asarray(problem.stop_function().map(t.size)(x, np.tile(problem.p0[:, None], (1, t.size)),
                                    t[None, :])).ravel()
    off = np.flatnonzero(s != 0)  # a sign change may pass through an exact zero
    crossed = off[:-1][np.sign(s[off[1:]]) != np.sign(s[off[:-1]])]
    if crossed.size == 0:
        return ""
    return (f"the solved path reaches the stop before tf, near t = {t[crossed[0]]:.4g} "
            f"(tf = {mesh.tf:.6g}): a replay ends at the first zero of time.stop, so it "
            "would not fly this trajectory to its end")
