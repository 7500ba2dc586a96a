"""The desensitized problem as text, to check against the paper by eye."""

from __future__ import annotations

import casadi as cs
import numpy as np

from .collocation import Mesh
from .desensitize import METHODS, Desensitized


def _text(expression) -> str:
    expression = cs.simplify(cs.densify(cs.SX(expression)))
    text = str(expression)
    return text[1:-1] if text.startswith("(") and text.endswith(")") else text


def describe(problem: Desensitized, mesh: Mesh, alphas: list[float]) -> str:
    """States, added equations, boundary conditions, penalty, the state count and the
    mesh, for the sweep over `alphas`."""
    model = problem.problem
    method = METHODS[problem.method]
    n, l = model.n, model.l
    lines = [f"{model.title}  [{model.name}]",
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
    lines.append(f"{method.title}:")
    lines += [f"  {name}' = {_text(problem.extra_dot[i])}"
              for i, name in enumerate(problem.extra_names)]
    lines += ["", "boundary conditions:"]
    lines += [f"  {name}(t0) = {value:g}" for name, value in zip(model.states, model.x0)
              if not np.isnan(value)]
    lines += [f"  {q}(t0) = {value:g}" for q, value in zip(model.parameters, model.p0)]
    lines += [f"  {problem.extra_names[i]}(t0) = {value:g}"
              for i, value in problem.initial_values.items()]
    lines += [f"  {name}(tf) = {value:g}" for name, value in zip(model.states, model.xf)
              if not np.isnan(value)]
    lines += [f"  {constraint.label}  at tf" for constraint in model.terminal_constraints]
    residual = problem.terminal_residual
    if residual.numel():
        title = ("transversality conditions (lambda(tf) = dphi/dx, mu(tf) = dphi/dp)"
                 if problem.has_costates else "terminal conditions")
        lines.append(f"{title}:")
        for i, name in enumerate(problem.extra_names):
            value = _text(problem.extra[i] - residual[i])
            lines.append(f"  {name}(tf) = {value}")
    if model.path_constraints:
        lines.append("path constraints: " + "; ".join(c.label for c in model.path_constraints))
    lines += ["", f"cost: J = {_text(model.terminal)} + integral of {_text(model.running)} dt"]
    if problem.has_costates:
        lines.append("penalty: alpha * integral of sum_q w_q(t) mu_q^2 dt, w * mu^2 = "
                     f"{_text(problem.penalty)}")
    elif not problem.penalty.is_zero() or problem.terminal_penalty.is_zero():
        lines.append(f"penalty: alpha * integral of {_text(problem.penalty)} dt")
    else:
        lines.append(f"penalty at tf: alpha * {_text(problem.terminal_penalty)}")
    lines.append(f"alpha: {', '.join(f'{a:g}' for a in alphas)}")
    lines.append("")
    lines.append(f"states {method.count} = {problem.state_count} (n = {n}, "
                 f"l = {l}): " + ", ".join(problem.state_names))
    if problem.method == "costate":
        lines[-1] = (f"augmented states 2(n + l) = 2({n} + {l}) = {problem.state_count}: "
                     + ", ".join(problem.state_names))
    lines.append(f"transcription: hp Legendre-Gauss-Radau, {mesh.describe()}")
    return "\n".join(lines)
