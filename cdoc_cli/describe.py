"""The augmented problem as text, to check against the paper by eye."""

from __future__ import annotations

import casadi as cs

from .desensitize import Augmented


def _text(expression) -> str:
    expression = cs.simplify(cs.densify(cs.SX(expression)))
    text = str(expression)
    return text[1:-1] if text.startswith("(") and text.endswith(")") else text


def describe(augmented: Augmented) -> str:
    """States, co-state equations, boundary conditions, penalty and the state count."""
    model = augmented.model
    spec = model.spec
    n, l = model.n, model.l
    lines = [f"{spec.display_title}  [{spec.name}]",
             f"time: t0 = {model.t0:g}, tf = {model.tf:g} (fixed)", ""]
    lines.append(f"states x ({n}): {', '.join(model.states)}")
    lines.append(f"parameters p ({l}), elevated to states with p' = 0, p(t0) = p0: "
                 + ", ".join(f"{q} = {p:g}" for q, p in zip(model.parameters, model.p0)))
    lines.append(f"controls u ({model.m}): {', '.join(model.controls)}")
    lines.append("")
    lines.append(f"H = L + lambda^T f = {_text(model.running + cs.dot(augmented.lam, model.f))}")
    lines.append("")
    lines.append("dynamics:")
    for i, name in enumerate(model.states):
        lines.append(f"  {name}' = {_text(model.f[i])}")
    for q in model.parameters:
        lines.append(f"  {q}' = 0")
    lines.append("co-state equations (lambda' = -dH/dx, mu' = -dH/dp):")
    for i, name in enumerate(augmented.costate_names[:n]):
        lines.append(f"  {name}' = {_text(augmented.lam_dot[i])}")
    for i, name in enumerate(augmented.costate_names[n:]):
        lines.append(f"  {name}' = {_text(augmented.mu_dot[i])}")
    lines.append("")
    lines.append("boundary conditions:")
    for name in model.states:
        state = spec.states[name]
        if state.initial is not None:
            lines.append(f"  {name}(t0) = {state.initial:g}")
    for q, value in zip(model.parameters, model.p0):
        lines.append(f"  {q}(t0) = {value:g}")
    for name in model.states:
        state = spec.states[name]
        if state.final is not None:
            lines.append(f"  {name}(tf) = {state.final:g}")
    for text in spec.constraints.terminal:
        lines.append(f"  {text}  at tf")
    lines.append("transversality conditions (lambda(tf) = dphi/dx, mu(tf) = dphi/dp):")
    for i, name in enumerate(augmented.costate_names[:n]):
        lines.append(f"  {name}(tf) = {_text(augmented.lam_final[i])}")
    for i, name in enumerate(augmented.costate_names[n:]):
        lines.append(f"  {name}(tf) = {_text(augmented.mu_final[i])}")
    if spec.constraints.path:
        lines.append("path constraints: " + "; ".join(spec.constraints.path))
    lines.append("")
    lines.append(f"cost: J = {_text(model.terminal)} + integral of {_text(model.running)} dt")
    lines.append("penalty: alpha * integral of sum_q w_q(t) mu_q^2 dt, w * mu^2 = "
                 f"{_text(augmented.penalty)}")
    lines.append(f"alpha: {', '.join(f'{a:g}' for a in spec.alphas)}")
    lines.append("")
    lines.append(f"augmented states 2(n + l) = 2({n} + {l}) = {augmented.state_count}: "
                 + ", ".join(augmented.state_names))
    t = spec.transcription
    lines.append(f"transcription: hp Legendre-Gauss-Radau, {t.segments} segments x degree "
                 f"{t.degree} = {t.segments * t.degree} collocation points")
    return "\n".join(lines)
