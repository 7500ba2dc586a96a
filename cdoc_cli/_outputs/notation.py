"""CasADi scalar expressions written back in the problem file's notation, for `show`.

CasADi prints its own syntax (`sq(x)`, `@1` temporaries, `x+-1`). Here each expression is
written with the file's operators and functions (`x^2`, `x - 1`, `abs(x)`), with
parentheses only where precedence needs them, so what `show` prints can be pasted back
into a problem file.

The expression is read as CasADi's instruction list (a DAG in evaluation order), never by
recursion, so a chain of thousands of definitions cannot exhaust Python's stack. Where the
written-out tree would be longer than INLINE_LIMIT characters (a definition used twice in
each of the next, 2^depth leaves), the subexpressions used more than once are written once,
as temporaries `@1, @2, ...` on the lines below; and no expression prints more than
MAX_CHARS characters.
"""

from __future__ import annotations

import casadi as cs

# precedence: sums 1, products 2, unary minus 3, powers 4, atoms 5
_BINARY = {cs.OP_ADD: (" + ", 1), cs.OP_SUB: (" - ", 1), cs.OP_MUL: ("*", 2),
           cs.OP_DIV: ("/", 2)}
_FUNCTIONS = {cs.OP_SIN: "sin", cs.OP_COS: "cos", cs.OP_TAN: "tan", cs.OP_ASIN: "asin",
              cs.OP_ACOS: "acos", cs.OP_ATAN: "atan", cs.OP_SINH: "sinh",
              cs.OP_COSH: "cosh", cs.OP_TANH: "tanh", cs.OP_EXP: "exp", cs.OP_LOG: "log",
              cs.OP_SQRT: "sqrt", cs.OP_FABS: "abs", cs.OP_ASINH: "asinh",
              cs.OP_ACOSH: "acosh", cs.OP_ATANH: "atanh", cs.OP_SIGN: "sign",
              cs.OP_FLOOR: "floor", cs.OP_CEIL: "ceil", cs.OP_ERF: "erf"}
_TWO_ARGUMENTS = {cs.OP_ATAN2: "atan2", cs.OP_FMIN: "min", cs.OP_FMAX: "max",
                  cs.OP_HYPOT: "hypot", cs.OP_FMOD: "fmod", cs.OP_COPYSIGN: "copysign",
                  cs.OP_IF_ELSE_ZERO: "if_else_zero"}
_COMPARISONS = {cs.OP_LE: " <= ", cs.OP_LT: " < ", cs.OP_EQ: " == ", cs.OP_NE: " != "}
INLINE_LIMIT = 20_000  # characters of a written-out tree before shared parts are named
MAX_CHARS = 20_000  # of one printed expression, temporaries included
_SHARED_MIN = 8  # a shared part shorter than this is written out where it is used


def number(value: float) -> str:
    return f"{value:.15g}"


def write(expression) -> str:
    """One scalar expression (or an expression with one entry) in file notation."""
    expression = cs.SX(expression)
    if expression.numel() != 1:
        return ", ".join(write(expression[i]) for i in range(expression.numel()))
    if expression.is_constant():
        value = float(expression)
        return number(value) if value >= 0 else f"-{number(-value)}"
    if expression.is_symbolic():
        return expression.name()
    symbols = cs.symvar(expression)
    function = cs.Function("e", symbols, [expression], {"live_variables": False})
    nodes = _Nodes(function, [s.name() for s in symbols])
    if nodes.inline_length() <= INLINE_LIMIT:
        text, lines = nodes.written(shared=False), []
    else:
        text, lines = nodes.written(shared=True), nodes.temporaries
    return _bounded(text, lines)


def _bounded(text: str, temporaries: list[str]) -> str:
    lines = [text] + [f"    where {line}" for line in temporaries]
    out, size = [], 0
    for index, line in enumerate(lines):
        if size + len(line) > MAX_CHARS:
            rest = sum(len(x) for x in lines[index:])
            out.append(f"{line[:max(0, MAX_CHARS - size)]} ... ({rest:,} more characters "
                       "not shown)")
            break
        out.append(line)
        size += len(line)
    return "\n".join(out)


class _Nodes:
    """The instructions of a one-output Function, written node by node in order."""

    def __init__(self, function: cs.Function, names: list[str]):
        self.f, self.names = function, names
        count = function.n_instructions()
        self.ops = [function.instruction_id(k) for k in range(count)]
        self.inputs = [function.instruction_input(k) for k in range(count)]
        self.outputs = [function.instruction_output(k) for k in range(count)]
        self.uses = [0] * function.sz_w()
        for k, op in enumerate(self.ops):
            if op not in (cs.OP_INPUT, cs.OP_CONST):
                for slot in self.inputs[k]:
                    self.uses[slot] += 1
        self.temporaries: list[str] = []

    def inline_length(self) -> int:
        """The length of the written-out tree, within a few characters a node (capped)."""
        length = [0] * self.f.sz_w()
        result = 0
        for k, op in enumerate(self.ops):
            if op == cs.OP_OUTPUT:
                result = length[self.inputs[k][0]]
                continue
            if op == cs.OP_INPUT:
                size = len(self.names[self.inputs[k][0]])
            elif op == cs.OP_CONST:
                size = 17
            else:
                size = 8 + sum(length[slot] for slot in self.inputs[k])
            length[self.outputs[k][0]] = min(size, 10 * INLINE_LIMIT)
        return result

    def written(self, shared: bool) -> str:
        """The expression's text; with `shared`, every part used more than once (and not
        trivially short) becomes a temporary."""
        width = self.f.sz_w()
        text: list[str] = [""] * width
        level = [5] * width
        op_of = [cs.OP_CONST] * width
        value: list[float | None] = [None] * width
        first = [0] * width  # the operand of a negation, to write a - b
        result = ""
        for k, op in enumerate(self.ops):
            inputs = self.inputs[k]
            if op == cs.OP_OUTPUT:
                result = text[inputs[0]]
                continue
            out = self.outputs[k][0]
            op_of[out] = op
            if op == cs.OP_INPUT:
                text[out], level[out] = self.names[inputs[0]], 5
            elif op == cs.OP_CONST:
                c = float(self.f.instruction_constant(k))
                value[out] = c
                text[out], level[out] = (number(c), 5) if c >= 0 else (f"-{number(-c)}", 3)
            else:
                if op == cs.OP_NEG:
                    first[out] = inputs[0]
                text[out], level[out] = self._node(op, inputs, text, level, op_of, value,
                                                   first)
                if shared and self.uses[out] > 1 and len(text[out]) >= _SHARED_MIN:
                    self.temporaries.append(f"@{len(self.temporaries) + 1} = {text[out]}")
                    text[out], level[out] = f"@{len(self.temporaries)}", 5
                    if len(self.temporaries) * _SHARED_MIN > 10 * MAX_CHARS:
                        break  # more than can be shown: the rest would be cut anyway
        return result or "..."

    @staticmethod
    def _node(op, inputs, text, level, op_of, value, first) -> tuple[str, int]:
        a = inputs[0]
        if op == cs.OP_NEG:  # -(a*b) = (-a)*b: only a sum needs parentheses
            return f"-{_wrap(text[a], level[a], 2)}", 3
        if op == cs.OP_SQ:
            return f"{_wrap(text[a], level[a], 5)}^2", 4
        if op == cs.OP_TWICE:
            return f"2*{_wrap(text[a], level[a], 3)}", 2
        if op == cs.OP_INV:
            return f"1/{_wrap(text[a], level[a], 3)}", 2
        if op in _FUNCTIONS:
            return f"{_FUNCTIONS[op]}({text[a]})", 5
        b = inputs[1] if len(inputs) > 1 else a
        if op in (cs.OP_POW, cs.OP_CONSTPOW):
            return f"{_wrap(text[a], level[a], 5)}^{_wrap(text[b], level[b], 5)}", 4
        if op in _TWO_ARGUMENTS:
            return f"{_TWO_ARGUMENTS[op]}({text[a]}, {text[b]})", 5
        if op in _COMPARISONS:
            return f"({text[a]}{_COMPARISONS[op]}{text[b]})", 5
        if op not in _BINARY:
            return f"<operation {op}>", 5
        symbol, own = _BINARY[op]
        if op == cs.OP_ADD and value[b] is not None and value[b] < 0:
            return f"{_wrap(text[a], level[a], 1)} - {number(-value[b])}", 1
        if op == cs.OP_ADD and op_of[b] == cs.OP_NEG and not text[b].startswith("@"):
            inner = first[b]
            return f"{_wrap(text[a], level[a], 1)} - {_wrap(text[inner], level[inner], 2)}", 1
        if op == cs.OP_MUL and value[b] == -1:
            return f"-{_wrap(text[a], level[a], 3)}", 3
        if op == cs.OP_MUL and value[a] == -1:
            return f"-{_wrap(text[b], level[b], 3)}", 3
        # the right operand of - and / needs parentheses at equal precedence
        right_needs = own + (1 if op in (cs.OP_SUB, cs.OP_DIV) else 0)
        return f"{_wrap(text[a], level[a], own)}{symbol}{_wrap(text[b], level[b], right_needs)}", \
            own


def _wrap(text: str, level: int, needed: int) -> str:
    return text if level >= needed else f"({text})"
