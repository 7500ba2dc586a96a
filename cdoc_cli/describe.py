"""The desensitized problem as text, to check against the paper by eye."""

from __future__ import annotations

import casadi as cs

from .desensitize import Desensitized

COUNTS = {"costate": "2(n + l)", "sensitivity-matrix": "(n + l)^2 + n + l",
          "sensitivity-function": "n + n l"}
TITLES = {"costate": "co-state equations (lambda' = -dH/dx, mu' = -dH/dp)",
          "sensitivity-matrix": "transition matrix Phi(tf, t), backwards: "
                                "d/dt Phi = -Phi df~/dx~",
          "sensitivity-function": "trajectory sensitivities S = dx/dp: S' = f_x S + f_p"}


def _text(expression) -> str:
    expression = cs.simplify(cs.densify(cs.SX(expression)))
    text = str(expression)
    return text[1:-1] if text.startswith("(") and text.endswith(")") else text


def describe(problem: Desensitized) -> str:
    """States, added equations, boundary conditions, penalty and the state count."""
    model = problem.model
    spec = model.spec
    n, l = model.n, model.l
    lines = [f"{spec.display_title}  [{spec.name}]",
             f"method: {problem.method}",
             f"time: t0 = {model.t0:g}, tf = {model.tf:g} (fixed)", ""]
    lines.append(f"states x ({n}): {', '.join(model.states)}")
    lines.append(f"parameters p ({l}), elevated to states with p' = 0, p(t0) = p0: "
                 + ", ".join(f"{q} = {p:g}" for q, p in zip(model.parameters, model.p0)))
    lines.append(f"controls u ({model.m}): {', '.join(model.controls)}")
    if problem.has_costates:
        lam = problem.extra[:n]
        lines += ["", f"H = L + lambda^T f = {_text(model.running + cs.dot(lam, model.f))}"]
    lines += ["", "dynamics:"]
    lines += [f"  {name}' = {_text(model.f[i])}" for i, name in enumerate(model.states)]
    lines += [f"  {q}' = 0" for q in model.parameters]
    lines.append(f"{TITLES[problem.method]}:")
    lines += [f"  {name}' = {_text(problem.extra_dot[i])}"
              for i, name in enumerate(problem.extra_names)]
    lines += ["", "boundary conditions:"]
    for name in model.states:
        state = spec.states[name]
        if state.initial is not None:
            lines.append(f"  {name}(t0) = {state.initial:g}")
    lines += [f"  {q}(t0) = {value:g}" for q, value in zip(model.parameters, model.p0)]
    lines += [f"  {problem.extra_names[i]}(t0) = {value:g}"
              for i, value in problem.initial_values.items()]
    for name in model.states:
        state = spec.states[name]
        if state.final is not None:
            lines.append(f"  {name}(tf) = {state.final:g}")
    lines += [f"  {text}  at tf" for text in spec.constraints.terminal]
    residual = problem.terminal_residual
    if residual.numel():
        title = ("transversality conditions (lambda(tf) = dphi/dx, mu(tf) = dphi/dp)"
                 if problem.has_costates else "terminal conditions")
        lines.append(f"{title}:")
        for i, name in enumerate(problem.extra_names):
            value = _text(problem.extra[i] - residual[i])
            lines.append(f"  {name}(tf) = {value}")
    if spec.constraints.path:
        lines.append("path constraints: " + "; ".join(spec.constraints.path))
    lines += ["", f"cost: J = {_text(model.terminal)} + integral of {_text(model.running)} dt"]
    if problem.has_costates:
        lines.append("penalty: alpha * integral of sum_q w_q(t) mu_q^2 dt, w * mu^2 = "
                     f"{_text(problem.penalty)}")
    elif spec.desensitize.final_only:
        lines.append(f"penalty at tf: alpha * {_text(problem.terminal_penalty)}")
    else:
        lines.append(f"penalty: alpha * integral of {_text(problem.penalty)} dt")
    lines.append(f"alpha: {', '.join(f'{a:g}' for a in spec.alphas)}")
    lines.append("")
    lines.append(f"states {COUNTS[problem.method]} = {problem.state_count} (n = {n}, "
                 f"l = {l}): " + ", ".join(problem.state_names))
    if problem.method == "costate":
        lines[-1] = (f"augmented states 2(n + l) = 2({n} + {l}) = {problem.state_count}: "
                     + ", ".join(problem.state_names))
    t = spec.transcription
    lines.append(f"transcription: hp Legendre-Gauss-Radau, {t.segments} segments x degree "
                 f"{t.degree} = {t.segments * t.degree} collocation points")
    return "\n".join(lines)
