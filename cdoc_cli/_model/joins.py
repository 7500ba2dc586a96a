"""What a join reached by an event brings to the co-states (docs/phases.md).

Phase a ends where its stop s(x, p, t) = 0; a perturbed replay stages there, at its own
time, the state jumping by x+ = g(x-, p) and phase b's control following (held at its
value at the solved join where a draw stages early, as phase a's is held past it where a
draw stages late). With V_b the cost-to-go of phase b, lambda_b = V_b,x, mu_b = V_b,p and
V_b,t = -(L_b + lambda_b' f_b) at the join, the cost-to-go just before it is

    lambda_a = g_x' lambda_b - c s_x',   mu_a = mu_b + g_p' lambda_b - c s_p'

    c = (L_a + lambda_b' g_x f_a - L_b - lambda_b' f_b) / (s_x f_a + s_t)

f_a, L_a at (x-, u-) at the end of phase a and f_b, L_b at (x+, u+) at the start of phase
b: the stopping-condition adjoint of a free final time (freetime.py) with V_b(g(x, p))
in the place of phi.
"""

from __future__ import annotations

import casadi as cs

from ..errors import InputError
from .problem import Problem


def stop_factor_function(before: Problem, after: Problem, jump: cs.Function) -> cs.Function:
    """(x-, u-, x+, u+, lambda+, p, t) -> c of the join after `before`, which ends at its
    stop (before.stop)."""
    assert before.stop is not None, "an event join needs its phase's stop"
    n, l = before.n, before.l
    x_minus, x_plus = cs.SX.sym("x_minus", n), cs.SX.sym("x_plus", n)
    u_minus, u_plus = cs.SX.sym("u_minus", before.m), cs.SX.sym("u_plus", after.m)
    lam, p, t = cs.SX.sym("lambda_plus", n), cs.SX.sym("p", l), cs.SX.sym("t")
    ode_a = cs.Function("a", [before.x, before.u, before.p, before.t],
                        [before.f, before.running])
    ode_b = cs.Function("b", [after.x, after.u, after.p, after.t], [after.f, after.running])
    f_a, L_a = ode_a(x_minus, u_minus, p, t)
    f_b, L_b = ode_b(x_plus, u_plus, p, t)
    G_x = cs.jacobian(jump(x_minus, p), x_minus)
    stop = cs.Function("s", [before.x, before.p, before.t], [before.stop])(x_minus, p, t)
    rate = cs.mtimes(cs.jacobian(stop, x_minus), f_a) + cs.jacobian(stop, t)
    change = L_a + cs.mtimes(lam.T, cs.mtimes(G_x, f_a)) - L_b - cs.mtimes(lam.T, f_b)
    return cs.Function("stop_factor", [x_minus, u_minus, x_plus, u_plus, lam, p, t],
                       [change / rate])


def stop_factor_reads_controls(before: Problem, after: Problem, jump: cs.Function) -> bool:
    """Whether c reads the control on either side of the join: then a desensitized solve
    could shrink mu by turning a control at the join's last instant, at no cost to J in
    the limit, as at a free final time (freetime.check_free_time)."""
    factor = stop_factor_function(before, after, jump)
    inputs = factor.sx_in()
    c = factor(*inputs)
    return bool(cs.depends_on(c, inputs[1]) or cs.depends_on(c, inputs[3]))


def stop_gradients(problem: Problem) -> cs.Function:
    """(x, p, t) -> (s_x, s_p) of the phase's stop, as rows."""
    assert problem.stop is not None
    return cs.Function("stop_gradients", [problem.x, problem.p, problem.t],
                       [cs.jacobian(problem.stop, problem.x),
                        cs.jacobian(problem.stop, problem.p)])


def check_event_join(before: Problem, after: Problem, jump: cs.Function, alphas: list[float],
                     source: str, phase: int) -> list[str]:
    """Refuse (InputError at phases[phase].time.stop) alpha > 0 where c reads a control,
    as freetime.check_free_time refuses it at a free final time; the notes otherwise."""
    if not stop_factor_reads_controls(before, after, jump):
        return []
    if any(alpha > 0 for alpha in alphas):
        raise InputError(source, f"phases[{phase}].time.stop", "the join's c = (L- + lambda+' "
                         "g_x f- - L+ - lambda+' f+) / sdot depends on the controls at the "
                         "join: a desensitized solve (alpha > 0) could lower mu by turning a "
                         "control at the join's last instant only, so J and mu would depend "
                         "on the mesh. Make the control a state driven by a bounded rate, or "
                         "end the phase at a fixed or free time without a stop; alpha = 0 "
                         "solves as it is")
    return [f"the event join after phase {phase + 1}: c depends on the controls at the join; "
            f"mu is that of these controls, phase {phase + 1}'s held past its end where a "
            f"replay stages late and phase {phase + 2}'s before its start where one stages "
            "early; alpha > 0 is refused"]
