"""Notes on expressions IPOPT cannot differentiate: abs, min, max and step of a state or
a control. IPOPT follows derivatives, and at a corner or a jump it may stop with
`step_failed` or crawl; a file with one still loads (a switch in t alone, such as a
weight's step(t - 1), is fine), and the note says where and what to write instead."""

from __future__ import annotations

import ast

from .expr import ExpressionError, parse_tree
from .spec import ProblemSpec

NONSMOOTH = {
    "abs": "has a corner where its argument is 0",
    "min": "has a corner where its arguments are equal",
    "max": "has a corner where its arguments are equal",
    "step": "jumps where its argument is 0",
}
ADVICE = ("IPOPT needs derivatives and may stop with step_failed; for |u| in a cost, use "
          "two controls up, un in [0, b] with u = up - un and the cost up + un")


def nonsmooth_notes(spec: ProblemSpec) -> list[str]:
    """One note per expression that applies abs, min, max or step to a state or control."""
    decided = set(spec.states) | set(spec.controls)
    expressions = []
    for name, text in spec.definitions.items():  # a definition of them counts as them
        expressions.append((f"definitions.{name}", text))
        if isinstance(text, str) and _names(parse_tree(text)) & decided:
            decided.add(name)
    expressions += [(f"dynamics.{name}", text) for name, text in spec.dynamics.items()]
    expressions += [("cost.running", spec.cost.running), ("cost.terminal", spec.cost.terminal)]
    expressions += [(f"constraints.path[{i}]", limit.constraint)
                    for i, limit in enumerate(spec.constraints.path_limits())]
    expressions += [(f"constraints.terminal[{i}]", limit.constraint)
                    for i, limit in enumerate(spec.constraints.terminal_limits())]
    notes = []
    for path, text in expressions:
        if not isinstance(text, str):
            continue
        found = _nonsmooth_calls(text, decided)
        if found:
            function, names = found
            notes.append(f"{path}: {function}() of {', '.join(sorted(names))} "
                         f"{NONSMOOTH[function]}; {ADVICE}")
    return notes


def _nonsmooth_calls(text: str, decided: set[str]) -> tuple[str, set[str]] | None:
    """The first call of a NONSMOOTH function whose arguments use a state or control."""
    try:
        tree = parse_tree(text)
    except ExpressionError:  # refused with its path by spec.validate before this runs
        return None
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                node.func.id in NONSMOOTH:
            names = set().union(*map(_names, node.args)) & decided
            if names:
                return node.func.id, names
    return None


def _names(tree: ast.AST) -> set[str]:
    return {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
