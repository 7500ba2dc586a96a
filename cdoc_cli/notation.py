"""CasADi scalar expressions written back in the problem file's notation, for `show`.

CasADi prints its own syntax (`sq(x)`, `@1` temporaries, `x+-1`). Here each expression is
walked as a tree and written with the file's operators and functions (`x^2`, `x - 1`,
`abs(x)`), with parentheses only where precedence needs them, so what `show` prints can
be pasted back into a problem file.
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
                  cs.OP_HYPOT: "hypot", cs.OP_FMOD: "fmod", cs.OP_COPYSIGN: "copysign"}
_COMPARISONS = {cs.OP_LE: " <= ", cs.OP_LT: " < ", cs.OP_EQ: " == ", cs.OP_NE: " != "}
MAX_NODES = 20000  # beyond this, CasADi's own (shared) form is shorter to read


def number(value: float) -> str:
    return f"{value:.15g}"


def write(expression) -> str:
    """One scalar expression (or an expression with one entry) in file notation."""
    expression = cs.SX(expression)
    if expression.numel() != 1:
        return ", ".join(write(expression[i]) for i in range(expression.numel()))
    if cs.n_nodes(expression) > MAX_NODES:
        return str(expression)
    return _write(expression)[0]


def _write(e) -> tuple[str, int]:
    """(text, precedence) of the scalar SX `e`."""
    if e.is_symbolic():
        return e.name(), 5
    if e.is_constant():
        value = float(e)
        return (number(value), 5) if value >= 0 else (f"-{number(-value)}", 3)
    op = e.op()
    if op == cs.OP_NEG:  # -(a*b) = (-a)*b: only a sum needs parentheses
        inner, level = _write(e.dep(0))
        return f"-{_wrap(inner, level, 2)}", 3
    if op in (cs.OP_SQ, cs.OP_TWICE):
        inner, level = _write(e.dep(0))
        if op == cs.OP_SQ:
            return f"{_wrap(inner, level, 5)}^2", 4
        return f"2*{_wrap(inner, level, 3)}", 2
    if op == cs.OP_INV:
        inner, level = _write(e.dep(0))
        return f"1/{_wrap(inner, level, 3)}", 2
    if op in (cs.OP_POW, cs.OP_CONSTPOW):
        base, level = _write(e.dep(0))
        power, power_level = _write(e.dep(1))
        return f"{_wrap(base, level, 5)}^{_wrap(power, power_level, 5)}", 4
    if op in _BINARY:
        return _binary(e, op)
    if op in _FUNCTIONS:
        return f"{_FUNCTIONS[op]}({_write(e.dep(0))[0]})", 5
    if op in _TWO_ARGUMENTS:
        return f"{_TWO_ARGUMENTS[op]}({_write(e.dep(0))[0]}, {_write(e.dep(1))[0]})", 5
    if op == cs.OP_IF_ELSE_ZERO:
        return f"if_else_zero({_write(e.dep(0))[0]}, {_write(e.dep(1))[0]})", 5
    if op in _COMPARISONS:
        return f"({_write(e.dep(0))[0]}{_COMPARISONS[op]}{_write(e.dep(1))[0]})", 5
    return str(e), 5


def _binary(e, op) -> tuple[str, int]:
    symbol, level = _BINARY[op]
    left, left_level = _write(e.dep(0))
    right_node = e.dep(1)
    if op == cs.OP_ADD and right_node.is_constant() and float(right_node) < 0:
        return f"{_wrap(left, left_level, 1)} - {number(-float(right_node))}", 1
    if op == cs.OP_ADD and not (right_node.is_symbolic() or right_node.is_constant()) \
            and right_node.op() == cs.OP_NEG:
        inner, inner_level = _write(right_node.dep(0))
        return f"{_wrap(left, left_level, 1)} - {_wrap(inner, inner_level, 2)}", 1
    right, right_level = _write(right_node)
    if op == cs.OP_MUL and right_node.is_constant() and float(right_node) == -1:
        return f"-{_wrap(left, left_level, 3)}", 3
    if op == cs.OP_MUL and e.dep(0).is_constant() and float(e.dep(0)) == -1:
        return f"-{_wrap(right, right_level, 3)}", 3
    # the right operand of - and / needs parentheses at equal precedence
    right_needs = level + (1 if op in (cs.OP_SUB, cs.OP_DIV) else 0)
    return f"{_wrap(left, left_level, level)}{symbol}{_wrap(right, right_level, right_needs)}", \
        level


def _wrap(text: str, level: int, needed: int) -> str:
    return text if level >= needed else f"({text})"
