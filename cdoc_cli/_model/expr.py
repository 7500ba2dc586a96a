"""Expression strings of the problem file -> CasADi symbols, by an allow-list walk of `ast`.

Nothing is evaluated as Python: the string is parsed, every node is checked against the
grammar of the format document, and mapped straight to CasADi operations.
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable, Mapping

import casadi as cs

MAX_LENGTH = 2000
MAX_DEPTH = 40


class ExpressionError(ValueError):
    """An expression outside the grammar; the message names the offending part, and
    `undeclared` the name, when it is a name the expression may not use."""

    undeclared: str = ""


def _step(z):
    return cs.if_else(z >= 0, 1.0, 0.0)


def _fold(op: Callable) -> Callable:
    def folded(*args):
        result = args[0]
        for arg in args[1:]:
            result = op(result, arg)
        return result

    return folded


# name -> (CasADi function, allowed argument counts: (min, max), max None = unbounded)
FUNCTIONS: dict[str, tuple[Callable, tuple[int, int | None]]] = {
    "sin": (cs.sin, (1, 1)),
    "cos": (cs.cos, (1, 1)),
    "tan": (cs.tan, (1, 1)),
    "asin": (cs.asin, (1, 1)),
    "acos": (cs.acos, (1, 1)),
    "atan": (cs.atan, (1, 1)),
    "atan2": (cs.atan2, (2, 2)),
    "sinh": (cs.sinh, (1, 1)),
    "cosh": (cs.cosh, (1, 1)),
    "tanh": (cs.tanh, (1, 1)),
    "exp": (cs.exp, (1, 1)),
    "log": (cs.log, (1, 1)),
    "sqrt": (cs.sqrt, (1, 1)),
    "abs": (cs.fabs, (1, 1)),
    "min": (_fold(cs.fmin), (2, None)),
    "max": (_fold(cs.fmax), (2, None)),
    "step": (_step, (1, 1)),
}

RESERVED = frozenset({"t", "pi"}) | frozenset(FUNCTIONS)

_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}

DECIMAL = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")

_COMPARISONS = {ast.LtE: "<=", ast.GtE: ">=", ast.Eq: "=="}


def _parse(text: str) -> ast.expr:
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression is {len(text)} characters long, at most "
                              f"{MAX_LENGTH} are allowed")
    if not text.strip():
        raise ExpressionError("expression is empty")
    if not text.isascii() or not text.isprintable():
        # Python folds fullwidth and other compatibility letters onto ASCII names (NFKC),
        # so `ｘ1` would silently mean x1: the grammar is printable ASCII only.
        bad = next(c for c in text if not (c.isascii() and c.isprintable()))
        raise ExpressionError(f"character {bad!r} is not allowed in an expression "
                              "(printable ASCII only)")
    try:
        # `^` is a synonym of `**` with its precedence; strings are not in the grammar,
        # so a textual replacement cannot change the meaning of anything else.
        tree = ast.parse(_source(text), mode="eval")
    except SyntaxError as error:
        raise ExpressionError(f"not a valid expression: {text!r} ({error.msg})") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"expression nested too deeply (at most {MAX_DEPTH})") from None
    return tree.body


def parse_tree(text: str) -> ast.expr:
    """The syntax tree of an expression in the grammar's spelling (`^` for `**`), checked
    as `to_casadi` checks it (ExpressionError), for tools that inspect an expression."""
    return _parse(text)


def _source(text: str) -> str:
    return text.strip().replace("^", "**")


def _describe(node: ast.AST) -> str:
    try:
        return ast.unparse(node)
    except Exception:  # pragma: no cover - unparse of a parsed node does not fail
        return type(node).__name__


class _Converter:
    def __init__(self, symbols: Mapping[str, object], text: str, source: str):
        self.symbols = symbols
        self.text = text
        self.source = source  # what ast parsed, for the spelling of number literals
        self.names: set[str] = set()

    def fail(self, node: ast.AST, what: str) -> ExpressionError:
        return ExpressionError(f"{what} in {self.text!r}: `{_describe(node)}`")

    def convert(self, node: ast.AST, depth: int = 0):
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return self.binary_chain(node, depth)
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression nested too deeply (at most {MAX_DEPTH}) "
                                  f"in {self.text[:60]!r}")
        if isinstance(node, ast.Constant):
            value = node.value
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(node, "only numbers are allowed as constants")
            literal = ast.get_source_segment(self.source, node)
            if literal is not None and not DECIMAL.fullmatch(literal):
                raise ExpressionError("numbers are written in decimal (no 0x, 0o, 0b or _) in "
                                      f"{self.text!r}: `{literal}`")
            try:
                number = float(value)
            except OverflowError:
                number = math.inf
            if not math.isfinite(number):
                raise self.fail(node, "numbers must be finite")
            return number
        if isinstance(node, ast.Name):
            if node.id == "pi":
                return math.pi
            if node.id not in self.symbols:
                error = self.fail(node, f"undeclared name '{node.id}'")
                error.undeclared = node.id
                raise error
            self.names.add(node.id)
            return self.symbols[node.id]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.convert(node.operand, depth + 1)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        if isinstance(node, ast.Attribute):
            raise self.fail(node, "attribute access is not allowed")
        if isinstance(node, ast.Subscript):
            raise self.fail(node, "indexing is not allowed")
        if isinstance(node, ast.Lambda):
            raise self.fail(node, "lambdas are not allowed")
        if isinstance(node, ast.Compare):
            raise self.fail(node, "comparisons are only allowed in constraints")
        raise self.fail(node, f"{type(node).__name__} is not allowed")

    def binary_chain(self, node: ast.BinOp, depth: int):
        """A left-leaning chain `a + b - c * ...` converted without recursing down its
        left spine, so a flat sum of many terms counts as one level of nesting."""
        chain = []
        left: ast.expr = node
        while isinstance(left, ast.BinOp) and type(left.op) in _BINARY:
            chain.append(left)
            left = left.left
        result = self.convert(left, depth + 1)
        for link in reversed(chain):
            right = self.convert(link.right, depth + 1)
            result = self.apply(link, result, right)
        return result

    def apply(self, node: ast.BinOp, left, right):
        if isinstance(node.op, ast.Div) and isinstance(right, float) and right == 0.0:
            raise self.fail(node, "division by zero")
        try:
            result = _BINARY[type(node.op)](left, right)
        except (OverflowError, ZeroDivisionError, ValueError):
            raise self.fail(node, "constant arithmetic is undefined or overflows") from None
        if isinstance(result, complex) or (isinstance(result, float)
                                           and not math.isfinite(result)):
            raise self.fail(node, "constant arithmetic is undefined or overflows")
        return result

    def call(self, node: ast.Call, depth: int):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            raise self.fail(node, f"call of `{_describe(node.func)}` is not allowed "
                            f"(allowed: {' '.join(FUNCTIONS)})")
        if node.keywords:
            raise self.fail(node, "keyword arguments are not allowed")
        if any(isinstance(arg, ast.Starred) for arg in node.args):
            raise self.fail(node, "starred arguments are not allowed")
        function, (low, high) = FUNCTIONS[node.func.id]
        count = len(node.args)
        if count < low or (high is not None and count > high):
            expected = str(low) if low == high else f"at least {low}"
            raise self.fail(node, f"{node.func.id} takes {expected} argument(s), got {count}")
        return function(*(self.convert(arg, depth + 1) for arg in node.args))


def to_casadi(text: str | int | float, symbols: Mapping[str, object]):
    """Convert an expression (or a plain number) to a CasADi expression over `symbols`.

    `symbols` maps every name the expression may use to its CasADi symbol; `t` must be
    among them where time is allowed. Returns a float for constant expressions.
    """
    return parse_with_names(text, symbols)[0]


def parse_with_names(text: str | int | float, symbols: Mapping[str, object]):
    """Like `to_casadi`, also returning the set of names the expression uses."""
    if isinstance(text, bool):
        raise ExpressionError("expected an expression or a number, got a boolean")
    if isinstance(text, (int, float)):
        if not math.isfinite(text):
            raise ExpressionError("numbers must be finite")
        return float(text), set()
    converter = _Converter(symbols, text, _source(text))
    return converter.convert(_parse(text)), converter.names


TERMINAL_RELATIONS = ("==", "<=", ">=")  # what constraints.terminal accepts


def relation_bounds(op: str) -> tuple[float, float]:
    """(lower, upper) of lhs - rhs that the relation `lhs op rhs` asks for."""
    return {"==": (0.0, 0.0), "<=": (-math.inf, 0.0), ">=": (0.0, math.inf)}[op]


def split_relation(text: str, allowed: tuple[str, ...]) -> tuple[str, str, str]:
    """Split `lhs OP rhs` into its two sides and the operator, checking OP is allowed."""
    if not isinstance(text, str):
        raise ExpressionError(f"expected a relation `lhs {' or '.join(allowed)} rhs`")
    node = _parse(text)
    if (not isinstance(node, ast.Compare) or len(node.ops) != 1
            or type(node.ops[0]) not in _COMPARISONS
            or _COMPARISONS[type(node.ops[0])] not in allowed):
        raise ExpressionError(f"expected a relation `lhs {' or '.join(allowed)} rhs`, "
                              f"got {text!r}")
    source = _source(text)
    return (ast.get_source_segment(source, node.left) or "", _COMPARISONS[type(node.ops[0])],
            ast.get_source_segment(source, node.comparators[0]) or "")
