"""The desensitized problem as text, to check against the paper by eye."""

from __future__ import annotations

import casadi as cs
import numpy as np

from .._model.augmented import Desensitized
from .._model.formulations import METHODS, ShowText
from .._model.margins import sensitivity_names
from .._model.schemes import SCHEMES
from .._numerics.mesh import Mesh
from ..errors import printable
from .notation import write


def _text(expression) -> str:
    """In the problem file's notation (notation.write), after CasADi's simplification."""
    return write(cs.simplify(cs.densify(cs.SX(expression))))


def _time_line(model) -> str:
    if model.free_start:  # a phase after a free join
        start = f"t0 free (the join before): {model.t0_lower:g} <= t0 <= " \
            f"{model.t0_upper:g}, guess {model.t0:g}"
        end = f"tf free: {model.tf_lower:g} <= tf <= {model.tf_upper:g}, guess " \
            f"{model.tf:g}" if model.free_time else f"tf = {model.tf:g} (fixed)"
        return f"time: {start}; {end}"
    if not model.free_time:
        return f"time: t0 = {model.t0:g}, tf = {model.tf:g} (fixed)"
    upper = "" if not np.isfinite(model.tf_upper) else f" <= {model.tf_upper:g}"
    line = f"time: t0 = {model.t0:g}, tf free: {model.tf_lower:g} <= tf{upper}, guess " \
        f"{model.tf:g}"
    if model.stop is not None:
        line += (f"\nstopping condition: {_text(model.stop)} = 0 (imposed at tf; a replay "
                 f"ends at its first zero after t0, or gives up at t = {model.replay_limit:g})")
    return line


def _stop_lines(problem: Desensitized) -> list[str]:
    """The stopping-condition adjoint, written out."""
    model = problem.problem
    c = problem.stop_factor
    lines = ["terminal co-states with the stop (Bryson and Ho): lambda(tf) = phi_x - c s_x, "
             "mu(tf) = phi_p - c s_p,",
             "  c = (phi_x f + phi_t + L) / sdot, sdot = s_x f + s_t = "
             f"{_text(model.stop_rate)}, at tf with u(tf):",
             f"  c = {_text(c)}"]
    values = problem.stop_values
    assert values is not None, "stop lines are written for a stopping condition only"
    lines += [f"  {name}(tf) = {_text(values[i])}" for i, name in  # the co-states only
              enumerate(problem.extra_names[:values.numel()])]
    return lines


def shared_show(problem: Desensitized) -> ShowText:
    """The lines of `show` for a method that gives none of its own: its penalty, running
    or at tf, and its state count as the method writes it."""
    model = problem.problem
    if not problem.penalty.is_zero() or problem.terminal_penalty.is_zero():
        penalty = f"penalty: alpha * integral of {_text(problem.penalty)} dt"
    else:
        penalty = f"penalty at tf: alpha * {_text(problem.terminal_penalty)}"
    return ShowText(penalty=penalty,
                    count=f"states {METHODS[problem.method].count} = {problem.state_count} "
                          f"(n = {model.n}, l = {model.l}): " + ", ".join(problem.state_names))


def describe(problem: Desensitized, mesh: Mesh, alphas: list[float], scheme: str = "radau") -> str:
    """States, added equations, boundary conditions, penalty, the state count and the
    mesh, for the sweep over `alphas`."""
    model = problem.problem
    method = METHODS[problem.method]
    own = method.show_text(problem, _text) or shared_show(problem)
    n, l = model.n, model.l
    lines = [f"{printable(model.title)}  [{model.name}]",
             f"method: {problem.method}",
             _time_line(model), ""]
    lines.append(f"states x ({n}): {', '.join(model.states)}")
    lines.append(f"parameters p ({l}), elevated to states with p' = 0, p(t0) = p0: "
                 + ", ".join(f"{q} = {p:g}" for q, p in zip(model.parameters, model.p0)))
    lines.append(f"controls u ({model.m}): {', '.join(model.controls)}")
    lines += own.preamble
    lines += ["", "dynamics:"]
    lines += [f"  {name}' = {_text(model.f[i])}" for i, name in enumerate(model.states)]
    lines += [f"  {q}' = 0" for q in model.parameters]
    lines.append(f"{method.title}:")
    margins = set(sensitivity_names(model)) | {problem.extra_names[i] for i in
                                               problem.final_values} \
        if problem.robust_path or problem.robust_terminal else set()
    lines += [f"  {name}' = {_text(problem.extra_dot[i])}"
              for i, name in enumerate(problem.extra_names) if name not in margins]
    if margins:
        lines.append("sensitivities of the margins, closed loop (S = dx/dp, S' = (f_x - f_u K)"
                     " S + f_p, K = R^-1 f_u' P, -P' = f_x'P + P f_x - P f_u R^-1 f_u' P + Q):"
                     if model.margin_loop == "closed" else
                     "sensitivities of the margins (S = dx/dp, S' = f_x S + f_p):")
        lines += [f"  {name}' = {_text(problem.extra_dot[i])}"
                  for i, name in enumerate(problem.extra_names) if name in margins]
    lines += ["", "boundary conditions:"]
    lines += [f"  {name}(t0) = {value:g}" for name, value in zip(model.states, model.x0)
              if not np.isnan(value)]
    lines += [f"  {q}(t0) = {value:g}" for q, value in zip(model.parameters, model.p0)]
    lines += [f"  {problem.extra_names[i]}(t0) = {value:g}"
              for i, value in problem.initial_values.items()]
    lines += [f"  {name}(tf) = {value:g}" for name, value in zip(model.states, model.xf)
              if not np.isnan(value)]
    lines += [f"  {problem.extra_names[i]}(tf) = {value:g}"
              for i, value in problem.final_values.items()]
    lines += [f"  {constraint.label}  at tf  ({constraint.name}{_margin(constraint)})"
              for constraint in model.terminal_constraints]
    lines += [f"  3 sigma of {state}(tf) <= {bound:g}  (dispersion)"
              for state, bound in model.dispersion.items()]
    residual = problem.terminal_residual
    if problem.stop_factor is not None:
        lines += _stop_lines(problem)
    elif residual.numel():
        lines.append(f"{own.terminal_title}:")
        # the residual's rows fix the first added states at tf (all of them for C-DOC)
        for i, name in enumerate(problem.extra_names[:residual.numel()]):
            value = _text(problem.extra[i] - residual[i])
            lines.append(f"  {name}(tf) = {value}")
    if model.path_constraints:
        lines.append("path constraints: " + "; ".join(f"{c.label} ({c.name}{_margin(c)})"
                                                      for c in model.path_constraints))
    if problem.robust_path or problem.robust_terminal:
        closed = " - g_u K S" if model.margin_loop == "closed" else ""
        lines.append("margins: g + k sigma_g within the limit, sigma_g^2 = a Sigma a', "
                     f"a = g_x S{closed} + g_p (docs/robust-constraints.md)")
    lines += ["", f"cost: J = {_text(model.terminal)} + integral of {_text(model.running)} dt"]
    lines.append(own.penalty)
    lines.append(f"alpha: {', '.join(f'{a:g}' for a in alphas)}")
    lines.append("")
    lines.append(own.count)
    lines.append(f"transcription: {SCHEMES[scheme].title} ({scheme}), {mesh.describe()}")
    return "\n".join(lines)


def _margin(constraint) -> str:
    return f", margin {constraint.margin:g} sigma" if constraint.margin > 0 else ""


def describe_phases(study) -> str:
    """`cdoc show` of a multi-phase problem: each phase as a problem of its own on its
    interval, then each join's conditions on the states and the co-states."""
    spec = study.spec
    lines = [f"{printable(spec.first.display_title)}  [{spec.name}]",
             f"multi-phase: {len(spec.phases)} phases ({', '.join(spec.phase_names)}), "
             "C-DOC across the joins (docs/phases.md)", ""]
    for k, (name, phase) in enumerate(zip(spec.phase_names, study.studies)):
        lines.append(f"== phase {k + 1}: {name} ==")
        text = describe(phase.augmented, phase.mesh, spec.alphas,
                        phase.spec.transcription.method).splitlines()[1:]
        if k < len(spec.phases) - 1:  # its end conditions are the join's
            start = next((i for i, line in enumerate(text)
                          if line.startswith(("transversality conditions",
                                              "terminal co-states"))), None)
            if start is not None:
                end = next((i for i in range(start, len(text)) if not text[i].strip()),
                           len(text))
                text[start:end] = [f"at its end: the conditions of join {k + 1} below"]
        lines += text
        lines.append("")
    first = study.problems[0]
    augmented = study.studies[0].augmented
    names = augmented.costate_names
    lam = [names[row - first.n] for row in augmented.lambda_rows]
    mu = [names[row - first.n] for row in augmented.mu_rows]
    for j, (jump, link) in enumerate(zip(study.jumps, spec.links)):
        a, b = spec.phase_names[j], spec.phase_names[j + 1]
        after = jump(first.x, first.p)
        stop = study.problems[j].stop
        when = f"a free time (guess {spec.joins[j]:g}; {b} starts when {a} ends)" \
            if spec.phases[j].time.free else f"t = {spec.joins[j]:g}"
        if stop is not None:
            when = f"the event {_text(stop)} = 0 (guess t = {spec.joins[j]:g}; a perturbed " \
                   "replay stages at its own)"
        lines.append(f"join {j + 1} at {when} ({a} -> {b}):")
        lines += [f"  {s}+ = " + (_text(after[i]) + " (jump)" if s in link.jump else
                                  f"{s}- (continuous)")
                  for i, s in enumerate(first.states)]
        plus_lam = cs.vertcat(*[cs.SX.sym(f"{name}+") for name in lam])
        plus_mu = cs.vertcat(*[cs.SX.sym(f"{name}+") for name in mu])
        G_x, G_p = cs.jacobian(after, first.x), cs.jacobian(after, first.p)
        minus_lam = cs.mtimes(G_x.T, plus_lam)
        minus_mu = plus_mu + cs.mtimes(G_p.T, plus_lam)
        if stop is not None:  # the stopping-condition terms (_model/joins.py)
            c = cs.SX.sym("c")
            minus_lam = minus_lam - c * cs.jacobian(stop, first.x).T
            minus_mu = minus_mu - c * cs.jacobian(stop, first.p).T
        lines += [f"  {name}- = {_text(minus_lam[i])}" for i, name in enumerate(lam)]
        lines += [f"  {name}- = {_text(minus_mu[i])}" for i, name in enumerate(mu)]
        if stop is not None:
            lines.append("  c = (L- + lambda+' g_x f- - L+ - lambda+' f+) / (s_x f- + s_t), "
                         f"s = {_text(stop)}, at the join")
        lines.append(f"  (replacing the terminal conditions of {a}: the cost-to-go's "
                     "gradients carried back through the join)")
        lines.append("")
    return "\n".join(lines).rstrip()
