"""Problem file -> validated specification (docs/problem-format.md: format 1 and extensions).

The schema (pydantic, `extra="forbid"`, strict types) catches misspelt keys and bad
types; `check_semantics` catches what a schema cannot: undeclared names, clashes,
inconsistent bounds, and expressions outside the grammar. Every failure is an
`InputError` naming the file and the YAML path.
"""

from __future__ import annotations

import difflib
import keyword
import math
import re
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import casadi as cs
import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    WithJsonSchema,
    create_model,
    field_validator,
)

from ..errors import InputError
from .expr import (
    RESERVED,
    TERMINAL_RELATIONS,
    ExpressionError,
    parse_with_names,
    split_relation,
)
from .formulations import KEY_DEFAULTS, KEYS, METHODS
from .ipopt_options import check_option as check_ipopt_option
from .laws import LAWS
from .registry import enum_of, known
from .schemes import SCHEMES
from .yamlfile import read_yaml

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # used with fullmatch: no trailing newline
NAME_PATTERN = r"^[a-z0-9][a-z0-9_-]*$"
MAX_IDENTIFIER = 64
MAX_DEFINITIONS = 1000  # the hang glider needs 3; 25,000 took minutes to check and build


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise ValueError("expected a finite number")
    return float(value)


def _expression(value: Any) -> str | float:
    if isinstance(value, str):
        return value
    try:
        return _number(value)
    except ValueError:
        raise ValueError(f"expected an expression or a number, got {type(value).__name__}") \
            from None


def _guess(value: Any) -> float | tuple[float, float]:
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ValueError("expected a number or a pair [start, end]")
        return (_number(value[0]), _number(value[1]))
    try:
        return _number(value)
    except ValueError:
        raise ValueError("expected a number or a pair [start, end]") from None


def _range(value: Any) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError("expected a pair [low, high]")
    return (_number(value[0]), _number(value[1]))


_PAIR = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
Number = Annotated[float, BeforeValidator(_number)]
Range = Annotated[Any, BeforeValidator(_range), WithJsonSchema(_PAIR)]
Expression = Annotated[Any, BeforeValidator(_expression),
                       WithJsonSchema({"type": ["string", "number"]})]
Guess = Annotated[Any, BeforeValidator(_guess),
                  WithJsonSchema({"oneOf": [{"type": "number"}, _PAIR]})]


class _Strict(BaseModel):
    """The docstring under a field is its description in the JSON Schema (schema.json_schema
    reads them from this file's source when asked, so importing costs nothing)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class FreeFinalTimeSpec(_Strict):
    """A free final time (extension): tf is a decision variable within [lower, upper]."""

    guess: Number
    """Where the solve starts; the mesh is laid on [t0, guess] and scaled with tf."""
    lower: Number | None = None
    """The smallest tf allowed (default: just above time.initial)."""
    upper: Number | None = None
    """The largest tf allowed (default: none); also where a replay that has not stopped
    gives up (default: t0 + 3 (guess - t0))."""


def _final_kind(value: Any) -> str:
    """Which form of time.final `value` is (a mapping when validating, the model when
    serialising)."""
    return FREE_TF if isinstance(value, (dict, FreeFinalTimeSpec)) else FIXED_TF


# Tags of the two forms of time.final; yaml_path leaves them out of the paths it shows.
FIXED_TF, FREE_TF = "<fixed tf>", "<free tf>"
FinalTime = Annotated[Annotated[Number, Tag(FIXED_TF)] | Annotated[FreeFinalTimeSpec,
                                                                   Tag(FREE_TF)],
                      Discriminator(_final_kind)]


class TimeSpec(_Strict):
    initial: Number = 0.0
    """t0."""
    final: FinalTime
    """tf > t0: a number fixes it; a mapping {guess, lower, upper} makes it free
    (extension)."""
    stop: Expression | None = None
    """With a free final time (extension): a replay on a perturbed model ends at the
    first t > t0 where this expression in states, parameters, constants and t reaches
    zero; imposed at tf as a terminal equality."""

    @property
    def free(self) -> bool:
        return isinstance(self.final, FreeFinalTimeSpec)

    @property
    def free_final(self) -> FreeFinalTimeSpec | None:
        """time.final as a free final time, or None when tf is fixed."""
        return self.final if isinstance(self.final, FreeFinalTimeSpec) else None

    @property
    def final_guess(self) -> float:
        """tf itself when fixed; the guess when free (the NLP's reference interval)."""
        free = self.free_final
        return free.guess if free is not None else float(self.final)  # type: ignore[arg-type]

    @property
    def final_lower(self) -> float:
        """The lowest tf allowed: the bound, or just above t0."""
        free = self.free_final
        if free is None:
            return self.final_guess
        if free.lower is not None:
            return free.lower
        return self.initial + 1e-9 * max(1.0, abs(free.guess - self.initial))

    @property
    def final_upper(self) -> float:
        free = self.free_final
        if free is None:
            return self.final_guess
        return math.inf if free.upper is None else free.upper

    @property
    def replay_limit(self) -> float:
        """Where an event-stopped replay gives up: time.final.upper, or 3x the guessed
        duration beyond t0 when there is no upper bound."""
        if math.isfinite(self.final_upper):
            return self.final_upper
        return self.initial + 3.0 * (self.final_guess - self.initial)


def _positive_scale(scale: float | None) -> float | None:
    if scale is not None and not 1e-9 <= scale <= 1e9:
        raise ValueError(f"scale must be between 1e-9 and 1e9, got {scale:g}")
    return scale


class StateSpec(_Strict):
    initial: Number | None = None
    """x(t0), fixed when given; free (chosen by the solve) when omitted."""
    final: Number | None = None
    """x(tf), fixed when given (a terminal constraint); free when omitted."""
    lower: Number | None = None
    """Lower bound along the whole path."""
    upper: Number | None = None
    """Upper bound along the whole path."""
    guess: Guess | None = None
    """Initial guess: a number, or [start, end] linear in time (default: from initial
    and final, else 0)."""
    scale: Number | None = None
    """The size the NLP measures this state in, > 0 (extension; default: from its bounds
    and guess, see transcription.scaling)."""

    @field_validator("scale")
    @classmethod
    def _positive_scale(cls, scale: float | None) -> float | None:
        return _positive_scale(scale)


class ControlSpec(_Strict):
    lower: Number | None = None
    """Lower bound."""
    upper: Number | None = None
    """Upper bound."""
    guess: Guess | None = None
    """Initial guess: a number, or [start, end] linear in time (default 0)."""
    scale: Number | None = None
    """The size the NLP measures this control in, > 0 (extension; default: from its
    bounds and guess, see transcription.scaling)."""

    @field_validator("scale")
    @classmethod
    def _positive_scale(cls, scale: float | None) -> float | None:
        return _positive_scale(scale)


class ParameterSpec(_Strict):
    nominal: Number
    """p0, the value the solve assumes."""
    range: Range | None = None
    """[low, high] with low <= nominal <= high: the uniform Monte-Carlo draws."""
    std: Number | None = None
    """Standard deviation of the normal Monte-Carlo draws (>= 0)."""


class CostSpec(_Strict):
    terminal: Expression = 0.0
    """phi(x(tf), p, t): states, parameters, constants and t (= tf)."""
    running: Expression = 0.0
    """L(x, u, p, t)."""


class LimitSpec(_Strict):
    """A constraint with a name or a margin (extension; docs/robust-constraints.md)."""

    constraint: str
    """The relation, as in the plain form ("lhs <= rhs", "lhs >= rhs"; at tf also
    "lhs == rhs")."""
    name: str | None = Field(default=None, max_length=MAX_IDENTIFIER)
    """The constraint's name in the Monte-Carlo's columns (default c1, c2, ...: the path
    constraints in order, then the terminal ones)."""
    margin: float = Field(default=0.0, ge=0.0)
    """k: the limit must hold by k first-order standard deviations of g under the
    parameters' distribution (`montecarlo`): g + k sigma_g <= rhs."""


class ConstraintsSpec(_Strict):
    terminal: list[str | LimitSpec] = Field(default_factory=list)
    """Equalities or inequalities at tf, "lhs == rhs", "lhs <= rhs" or "lhs >= rhs", in
    states, parameters, constants and t (extension), or {constraint, name, margin}."""
    path: list[str | LimitSpec] = Field(default_factory=list)
    """Inequalities along the path, "lhs <= rhs" or "lhs >= rhs", in states, controls,
    parameters, constants and t (extension), or {constraint, name, margin}."""
    dispersion: dict[str, float] = Field(default_factory=dict)
    """state -> d: three first-order standard deviations of the state at tf at most d
    (extension; docs/robust-constraints.md)."""
    margin_loop: Literal["open", "closed"] = "open"
    """Whose spread a margin bounds: the open loop's (the solved control held fixed) or the
    closed loop's, tracked by the `feedback` law (extension)."""
    margin_method: Literal["linear", "sigma-points"] = "linear"
    """linear: g + k sigma_g within the limit, sigma_g to first order; sigma-points: the
    limit holds on the flights at p0 +- k sigma_q of each parameter (extension)."""

    def path_limits(self) -> list[LimitSpec]:
        """Every path constraint as a LimitSpec, named (c1, c2, ... by default)."""
        return _named(self.path, 0)

    def terminal_limits(self) -> list[LimitSpec]:
        """Every terminal constraint as a LimitSpec, named after the path ones."""
        return _named(self.terminal, len(self.path))


def _named(entries: list[str | LimitSpec], offset: int) -> list[LimitSpec]:
    limits = [LimitSpec(constraint=e) if isinstance(e, str) else e for e in entries]
    return [limit if limit.name is not None else
            limit.model_copy(update={"name": f"c{offset + index + 1}"})
            for index, limit in enumerate(limits)]


class _DesensitizeBase(_Strict):
    @field_validator("alpha", check_fields=False)
    @classmethod
    def _non_negative(cls, alpha: list[float]) -> list[float]:
        for value in alpha:
            if value < 0:
                raise ValueError(f"alpha must be >= 0, got {value}")
        return alpha


def _method_key_field(key) -> tuple:
    """The schema of a method's key (desensitize.KEYS), by its kind."""
    kind = {"state weights": dict[str, Number], "flag": bool}[key.kind]
    takers = " or ".join(name for name, method in METHODS.items() if key.name in method.keys)
    described = f"{key.meaning[0].upper()}{key.meaning[1:]} (method {takers}; extension)."
    if key.unused is None:
        return (kind | None, Field(default=None, description=described))
    if isinstance(key.unused, dict):
        return (kind, Field(default_factory=dict, description=described))
    return (kind, Field(default=key.unused, description=described))


class _DesensitizeFields(_DesensitizeBase):
    # The static form of DesensitizeSpec, for type checkers: its fields and their types;
    # the model below, built from the method registry, redefines each with its schema.

    method: str = "costate"
    weights: dict[str, Any] = Field(default_factory=dict)
    state_weights: dict[str, float] | None = None
    perturbation_weights: dict[str, float] = Field(default_factory=dict)
    final_only: bool = False
    alpha: list[float] = Field(default_factory=lambda: [0.0])


# Extensions beyond format 1 (all optional, defaults keep format-1 files unchanged): the
# method and the keys its registry entry takes (desensitize.METHODS, KEYS).
if TYPE_CHECKING:
    DesensitizeSpec = _DesensitizeFields
else:
    DesensitizeSpec = create_model(
        "DesensitizeSpec", __base__=_DesensitizeFields,
        method=(Annotated[str, AfterValidator(lambda name: known(METHODS, name))],
                Field(default="costate", json_schema_extra=enum_of(METHODS),
                      description="The desensitization: costate (the paper's C-DOC), "
                      "sensitivity-matrix or sensitivity-function (extension).")),
        weights=(dict[str, Expression],
                 Field(default_factory=dict, description="w_q(t) per parameter, an expression "
                       "in t and constants, finite and >= 0 over the horizon (0 for a parameter "
                       "not named).")),
        **{key.name: _method_key_field(key) for key in KEYS},
        alpha=(list[Number], Field(default_factory=lambda: [0.0], min_length=1, max_length=1000,
                                   description="The weights alpha >= 0 of the sweep.")),
    )


class MonteCarloSpec(_Strict):
    samples: int = Field(default=100, ge=1, le=10_000_000)
    """Draws of the parameters per alpha."""
    distribution: Literal["uniform", "normal"] = "uniform"
    """uniform over each range, or normal with each std around the nominal."""
    seed: int = Field(default=0, ge=-(2**63), le=2**64 - 1)
    """Seed of the draws (any 64-bit integer): the same draws for every alpha."""
    loop: Literal["open", "closed", "both"] = "open"
    """Replay each solved control open loop (montecarlo.csv), tracked by the feedback law
    (closedloop.csv, needs `feedback`), or both on the same draws (extension)."""
    law: Annotated[str, AfterValidator(lambda name: known(LAWS, name))] = Field(
        default="open", json_schema_extra=enum_of(LAWS))
    """How the open-loop replays apply each solved control (laws.LAWS): open, the control as
    it is, or hold, sampled at hold_samples equal steps and held (extension)."""
    hold_samples: int = Field(default=20, ge=1, le=100_000)
    """Steps of the zero-order hold over [t0, tf] (law: hold; extension)."""


Weights = dict[str, Number] | list[list[Number]]


class FeedbackSpec(_Strict):
    law: Literal["tvlqr"] = "tvlqr"
    """Time-varying LQR tracking of each alpha's own solution (extension)."""
    Q: Weights
    """State weights >= 0: by state name (a diagonal, 0 for a state not named) or a full
    symmetric matrix in the order of `states`."""
    R: Weights
    """Control weights > 0: by control name (every control) or a full symmetric positive
    definite matrix in the order of `controls`."""
    Qf: Weights = Field(default_factory=dict)
    """Terminal state weights >= 0, as Q (default 0)."""
    saturate: bool = True
    """Clip the law's control at the controls' bounds."""


class TranscriptionSpec(_Strict):
    method: Annotated[str, AfterValidator(lambda name: known(SCHEMES, name))] = Field(
        default="radau", json_schema_extra=enum_of(SCHEMES))
    """The transcription scheme (schemes.SCHEMES): radau, hp Legendre-Gauss-Radau
    collocation."""
    segments: int = Field(default=20, ge=1, le=20000)
    """Segments of the starting mesh."""
    degree: int = Field(default=4, ge=1, le=60)
    """Collocation points per segment of the starting mesh."""
    tolerance: Number = 1e-6
    """Relative accuracy the mesh is refined to, 1e-12..0.1 (extension)."""
    refine: bool = True
    """Refine the mesh until the error estimate meets the tolerance (extension)."""
    max_refinements: int = Field(default=25, ge=0, le=100)
    """At most this many refinements per alpha (extension)."""
    max_seconds: Number = 900.0
    """Wall-clock budget of one alpha, in seconds (extension): each IPOPT solve stops at
    it, refinement stops once the alpha has used it, and the row ends with its best
    numbers and the reason."""
    max_nodes: int = Field(default=20_000, ge=1, le=10_000_000)
    """Collocation points a refined mesh of one alpha may reach (extension)."""
    scaling: Literal["auto", "none"] = "auto"
    """auto: the NLP's variables and constraints are scaled to about unit size from the
    bounds, the guess and the Jacobian at the guess (a `scale:` on a state or control
    replaces its own); none: the NLP as written (extension)."""

    @field_validator("max_seconds")
    @classmethod
    def _budget(cls, seconds: float) -> float:
        if not 0 < seconds <= 1e7:
            raise ValueError(f"must be > 0 and at most 1e7, got {seconds:g}")
        return seconds

    @field_validator("tolerance")
    @classmethod
    def _sensible(cls, tolerance: float) -> float:
        if not 1e-12 <= tolerance <= 1e-1:
            raise ValueError(f"tolerance must be between 1e-12 and 0.1, got {tolerance}")
        return tolerance


def _ipopt_value(value: Any) -> str | int | float:
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise ValueError("expected a string or a number")
    return value


IpoptValue = Annotated[Any, BeforeValidator(_ipopt_value),
                       WithJsonSchema({"type": ["string", "number"]})]


class SolverSpec(_Strict):
    tol: Number = 1e-8
    """IPOPT's tolerance (at most 0.1 x transcription.tolerance is used)."""
    max_iter: int = Field(default=3000, ge=1, le=1_000_000)
    """IPOPT's iteration limit."""
    ipopt: dict[str, IpoptValue] = Field(default_factory=dict)
    """Numerical IPOPT options from an allow-list (docs/problem-format.md; extension)."""
    compile: Literal["auto", "always", "never"] = "auto"
    """Compile the Monte-Carlo replay to C with the system's compiler: auto does it when a
    worker's replay is large enough to pay for the compile (draws x collocation points x
    substeps of at least 1,000,000), always whenever a compiler exists, never not at all;
    without a compiler the interpreted replay runs, with a note (extension)."""

    @field_validator("tol")
    @classmethod
    def _positive(cls, tol: float) -> float:
        if tol <= 0:
            raise ValueError("tol must be > 0")
        return tol


class ProblemSpec(_Strict):
    """A cdoc problem file (docs/problem-format.md: format 1 and cdoc's extensions)."""

    format: Literal[1] = 1
    """The format version; only 1 exists."""
    name: str = Field(pattern=NAME_PATTERN, max_length=64)
    """Names the results folder."""
    title: str | None = Field(default=None, max_length=2000)
    """Free text for plot titles (default: the name)."""
    time: TimeSpec
    """The horizon."""
    states: dict[str, StateSpec] = Field(min_length=1)
    """The states x, in order; each may fix its initial and final value."""
    controls: dict[str, ControlSpec] = Field(min_length=1)
    """The controls u."""
    parameters: dict[str, ParameterSpec] = Field(min_length=1)
    """The uncertain parameters p."""
    constants: dict[str, Number] = Field(default_factory=dict)
    """Named numbers the expressions may use."""
    definitions: dict[str, Expression] = Field(default_factory=dict, max_length=MAX_DEFINITIONS)
    """Named expressions, in order (extension): each may use the states, controls,
    parameters, constants, t and the definitions above it, and every expression may use
    it wherever the names it stands for are allowed."""
    dynamics: dict[str, Expression]
    """x_s' = f_s(x, u, p, t) for every state."""
    cost: CostSpec = Field(default_factory=CostSpec)
    """J = phi(x(tf), p, tf) + integral of L dt."""
    constraints: ConstraintsSpec = Field(default_factory=ConstraintsSpec)
    """Terminal equalities and path inequalities (extension)."""
    desensitize: DesensitizeSpec = Field(default_factory=DesensitizeSpec)
    """The penalty alpha * integral of sum_q w_q mu_q^2, and the alpha sweep."""
    montecarlo: MonteCarloSpec = Field(default_factory=MonteCarloSpec)
    """The parameter draws each solved control is replayed on."""
    feedback: FeedbackSpec | None = None
    """The tracking law of closed-loop replays (extension)."""
    transcription: TranscriptionSpec = Field(default_factory=TranscriptionSpec)
    """The collocation mesh and its refinement."""
    solver: SolverSpec = Field(default_factory=SolverSpec)
    """IPOPT's settings."""

    @property
    def display_title(self) -> str:
        return self.title or self.name

    @property
    def alphas(self) -> list[float]:
        return list(self.desensitize.alpha)

    def weight(self, parameter: str):
        return self.desensitize.weights.get(parameter, 0.0)



SCHEMA_URL = "https://json-schema.org/draft/2020-12/schema"


def _field_docstrings() -> dict[tuple[str, str], str]:
    """(class name, field) -> the string literal under the field in this module."""
    import ast

    tree = ast.parse(Path(__file__).read_text(encoding="utf-8"))
    found = {}
    for node in ast.walk(tree):
        if not isinstance(node, ast.ClassDef):
            continue
        body = node.body
        for field, following in zip(body, body[1:]):
            if isinstance(field, ast.AnnAssign) and isinstance(field.target, ast.Name) and \
                    isinstance(following, ast.Expr) and \
                    isinstance(following.value, ast.Constant) and \
                    isinstance(following.value.value, str):
                found[(node.name, field.target.id)] = following.value.value
    return found


def yaml_path(location: tuple) -> str:
    """YAML path as the user writes it: keys joined by dots, list items as [i]."""
    text = ""
    for part in _without_tags(location):
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _without_tags(location: tuple) -> tuple:
    """The location without pydantic's union tags: ours (FIXED_TF, FREE_TF) and those it
    names after a member's type (`dict[str,function-before[_number(), float]]`), which
    no key of a file can be (keys are names: no brackets, commas or spaces)."""
    return tuple(part for part in location if part not in (FIXED_TF, FREE_TF) and
                 not (isinstance(part, str) and _TYPE_TAG.search(part)))


_TYPE_TAG = re.compile(r"[\[\](), ]|^function-")
# errors that only say the input is not of one member's type: another error of the same
# value says more (a NaN in a matrix, not "input should be a valid dictionary")
_KIND = {"dict_type": "a mapping", "model_type": "a mapping",
         "model_attributes_type": "a mapping", "list_type": "a list", "float_type": "a number",
         "int_type": "an integer", "string_type": "a string", "bool_type": "true or false"}
_YAML_KIND = {"dict": "a mapping", "list": "a list", "str": "a string", "float": "a number",
              "int": "an integer", "bool": "true or false", "NoneType": "nothing (null)"}
_TYPE_ONLY = {"dict_type", "list_type", "model_type", "model_attributes_type", "float_type",
              "int_type", "string_type", "bool_type"}


def _unwrap(model: Any) -> Any:
    """The schema type under Annotated and Optional; of a union, its model member."""
    while True:
        if typing.get_origin(model) is Annotated:
            model = typing.get_args(model)[0]
        elif typing.get_origin(model) in (typing.Union, types.UnionType):
            members = [a for a in typing.get_args(model) if a is not type(None)]
            models = [a for a in members if isinstance(_unwrap(a), type) and
                      issubclass(_unwrap(a), BaseModel)]
            model = (models or members)[0]
        else:
            return model


def first_error(error: ValidationError) -> dict:
    """The error to show: a misspelt key before the 'missing' that it causes."""
    errors: list[dict] = [dict(e) for e in error.errors()]
    forbidden = next((e for e in errors if e["type"] == "extra_forbidden"), None)
    if forbidden is not None:
        return forbidden
    telling = [e for e in errors if e["type"] not in _TYPE_ONLY]
    if telling:
        return telling[0]
    # only "not of this type" errors, one per member of a union: the one that went
    # deepest into the value, or, where all stop at the value itself, every type at once
    depth = max(len(_without_tags(tuple(e["loc"]))) for e in errors)
    deepest = [e for e in errors if len(_without_tags(tuple(e["loc"]))) == depth]
    if len(deepest) == 1:
        return deepest[0]
    kinds = list(dict.fromkeys(_KIND.get(e["type"], e["type"]) for e in deepest))
    got = type(deepest[0].get("input")).__name__
    return {**deepest[0], "type": "value_error",
            "msg": f"expected {' or '.join(kinds)}, got {_YAML_KIND.get(got, got)}"}


def _allowed_keys(location: tuple, root: type[BaseModel]) -> list[str]:
    """The keys the schema `root` allows beside the last part of `location`."""
    model: Any = root
    location = _without_tags(location)
    for part in location[:-1]:
        model = _unwrap(model)
        if typing.get_origin(model) is dict:  # `part` is the user's own key
            model = typing.get_args(model)[1]
        elif typing.get_origin(model) is list:  # `part` is an index
            model = typing.get_args(model)[0]
        elif isinstance(model, type) and issubclass(model, BaseModel) and \
                part in model.model_fields:
            model = model.model_fields[part].annotation
        else:
            return []
    model = _unwrap(model)
    if isinstance(model, type) and issubclass(model, BaseModel):
        return list(model.model_fields)
    return []


def _unknown_key(location: tuple, root: type[BaseModel]) -> str:
    allowed = _allowed_keys(location, root)
    close = difflib.get_close_matches(str(location[-1]), allowed, n=1)
    if close:
        return f"unknown key; did you mean '{close[0]}'?"
    if allowed:
        return f"unknown key (allowed here: {', '.join(allowed)})"
    return "unknown key"


def error_message(error: dict, root: type[BaseModel] | None = None) -> str:
    """One line for a pydantic error; `root` is the schema (default: the problem file)."""
    message = error["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        if message.startswith(prefix):
            message = message[len(prefix):]
    if error["type"] == "extra_forbidden":
        return _unknown_key(tuple(error["loc"]), root or ProblemSpec)
    if error["type"] == "missing":
        return "required key is missing"
    if error["type"] == "string_pattern_mismatch":
        return f"must match {NAME_PATTERN}"
    return message[0].lower() + message[1:] if message else message


def parse_spec(data: dict, source: str) -> ProblemSpec:
    """Validate raw YAML data into a ProblemSpec, raising InputError on the first problem."""
    try:
        spec = ProblemSpec.model_validate(data)
    except ValidationError as error:
        first = first_error(error)
        raise InputError(source, yaml_path(first["loc"]), error_message(first)) from None
    check_semantics(spec, source)
    return spec


def load_spec(path: str | Path) -> ProblemSpec:
    """Read and validate a single-phase problem file (a multi-phase one is refused: the
    callers that take one read it with phases.parse_phased)."""
    data = read_yaml(path)
    if isinstance(data, dict) and "phases" in data:
        raise InputError(str(path), "phases", "a multi-phase problem: cdoc show, solve, "
                         "sweep, montecarlo and batch take it (check, compare and frontier "
                         "take single-phase problems yet)")
    return parse_spec(data, str(path))


def check_semantics(spec: ProblemSpec, source: str) -> None:
    """Everything the schema cannot see. Raises InputError with the YAML path."""

    def fail(path: str, message: str):
        raise InputError(source, path, message)

    _check_time(spec.time, fail)

    seen: dict[str, str] = {}
    for group in ("states", "controls", "parameters", "constants", "definitions"):
        for name in getattr(spec, group):
            path = f"{group}.{name}"
            if not IDENTIFIER.fullmatch(name) or len(name) > MAX_IDENTIFIER:
                fail(path, "a name must be an identifier (letters, digits, _; at most "
                     f"{MAX_IDENTIFIER} characters)")
            if keyword.iskeyword(name):
                fail(path, f"'{name}' is a Python keyword and cannot be a name")
            if name in RESERVED:
                fail(path, f"'{name}' is reserved (t, pi and function names)")
            if name in seen:
                fail(path, f"'{name}' is already declared under {seen[name]}")
            seen[name] = group

    for name, state in spec.states.items():
        _check_bounds(fail, f"states.{name}", state.lower, state.upper)
        for key in ("initial", "final"):
            value = getattr(state, key)
            if value is not None and not _within(value, state.lower, state.upper):
                fail(f"states.{name}.{key}", f"{value} lies outside the bounds "
                     f"[{state.lower}, {state.upper}]")
    for name, control in spec.controls.items():
        _check_bounds(fail, f"controls.{name}", control.lower, control.upper)

    for name, parameter in spec.parameters.items():
        path = f"parameters.{name}"
        if parameter.range is not None:
            low, high = parameter.range
            if not low <= parameter.nominal <= high:
                fail(f"{path}.range", f"must satisfy low <= nominal <= high, got [{low}, "
                     f"{high}] with nominal {parameter.nominal}")
            if not math.isfinite(high - low):
                fail(f"{path}.range", f"the width of [{low}, {high}] overflows a double")
        if parameter.std is not None and parameter.std < 0:
            fail(f"{path}.std", "must be >= 0")
        if parameter.std is not None and not math.isfinite(parameter.std * parameter.std):
            fail(f"{path}.std", f"its square, the variance, overflows a double: "
                 f"{parameter.std:g}")
        width = parameter.range[1] - parameter.range[0] if parameter.range else 0.0
        if math.isfinite(width) and not math.isfinite(width * width / 12):
            fail(f"{path}.range", "the variance of a uniform draw on it overflows a double")
        if spec.montecarlo.distribution == "uniform" and parameter.range is None:
            fail(f"{path}.range", "required key is missing (montecarlo.distribution is "
                 "uniform)")
        if spec.montecarlo.distribution == "normal" and parameter.std is None:
            fail(f"{path}.std", "required key is missing (montecarlo.distribution is normal)")

    for name in spec.dynamics:
        if name not in spec.states:
            fail(f"dynamics.{name}", f"'{name}' is not a declared state")
    for name in spec.states:
        if name not in spec.dynamics:
            fail(f"dynamics.{name}", "required key is missing (every state needs dynamics)")
    desensitize = spec.desensitize
    for name in desensitize.weights:
        if name not in spec.parameters:
            fail(f"desensitize.weights.{name}", f"'{name}' is not a declared parameter")
    for key in (key.name for key in KEYS if key.kind == "state weights"):
        for name, value in (getattr(desensitize, key) or {}).items():
            if name not in spec.states:
                fail(f"desensitize.{key}.{name}", f"'{name}' is not a declared state")
            if value < 0:
                fail(f"desensitize.{key}.{name}", "weights must be >= 0")
    for key, unused in KEY_DEFAULTS.items():
        if getattr(desensitize, key) != unused and key not in METHODS[desensitize.method].keys:
            takers = [name for name, method in METHODS.items() if key in method.keys]
            fail(f"desensitize.{key}", f"only used with method {' or '.join(takers)}")

    if spec.time.free and not METHODS[desensitize.method].free_time:
        takers = [name for name, method in METHODS.items() if method.free_time]
        fail("desensitize.method", f"{desensitize.method} does not take a free final time "
             f"(time.final is a mapping); use {' or '.join(takers)}")

    for name, value in spec.solver.ipopt.items():
        refused = check_ipopt_option(name, value)
        if refused:
            fail(f"solver.ipopt.{name}", refused)

    _check_feedback(spec, fail)
    _check_expressions(spec, fail)
    _check_columns(spec, fail)
    _check_sizes(spec, fail)


def weight_matrix(weights, names: list[str]) -> np.ndarray:
    """A feedback weight as a matrix in the order of `names`: a mapping by name is a
    diagonal (0 for a name not given), a list of lists is the matrix itself."""
    if isinstance(weights, dict):
        return np.diag([float(weights.get(name, 0.0)) for name in names])
    return np.array(weights, dtype=float).reshape(len(names), len(names))


def _check_feedback(spec: ProblemSpec, fail) -> None:
    """The feedback block: names declared, Q and Qf >= 0, R > 0, shapes, and a fixed tf."""
    feedback = spec.feedback
    if feedback is None and spec.desensitize.method == "feedback":
        fail("feedback", "required key is missing (desensitize.method is feedback: its "
             "penalty is the expected tracking cost of this law)")
    if feedback is None:
        if spec.montecarlo.loop != "open":
            fail("feedback", f"required key is missing (montecarlo.loop is "
                 f"{spec.montecarlo.loop}, or --closed-loop): a closed loop needs its law, "
                 "feedback: {law: tvlqr, Q: ..., R: ...}")
        return
    if spec.time.free:
        fail("feedback", "a closed loop needs a fixed final time: a time-indexed gain past "
             "the nominal tf is undefined")
    groups = {"Q": ("states", list(spec.states)), "Qf": ("states", list(spec.states)),
              "R": ("controls", list(spec.controls))}
    for key, (group, names) in groups.items():
        weights = getattr(feedback, key)
        path = f"feedback.{key}"
        if isinstance(weights, dict):
            for name, value in weights.items():
                if name not in names:
                    fail(f"{path}.{name}", f"'{name}' is not a declared {group[:-1]}")
                if key == "R" and not value > 0:
                    fail(f"{path}.{name}", "control weights must be > 0")
                if key != "R" and not value >= 0:
                    fail(f"{path}.{name}", "weights must be >= 0")
            if key == "R":
                missing = [name for name in names if name not in weights]
                if missing:
                    fail(path, f"needs a weight > 0 for every control (missing: "
                         f"{', '.join(missing)})")
            continue
        size = len(names)
        if len(weights) != size or any(len(row) != size for row in weights):
            fail(path, f"a full matrix must be {size} x {size} (one row and column per "
                 f"entry of {group}, in order)")
        matrix = np.array(weights, dtype=float)
        scale = max(1.0, float(np.max(np.abs(matrix))))
        if np.max(np.abs(matrix - matrix.T)) > 1e-12 * scale:
            fail(path, "must be symmetric")
        lowest = float(np.min(np.linalg.eigvalsh(matrix)))
        if key == "R" and lowest <= 1e-12 * scale:
            fail(path, f"must be positive definite (its smallest eigenvalue is {lowest:.3g})")
        if key != "R" and lowest < -1e-12 * scale:
            fail(path, f"must be positive semidefinite (its smallest eigenvalue is "
                 f"{lowest:.3g})")


MAX_ALPHA = 1e12
MAX_NLP_SIZE = 1_000_000  # variables + constraints: about 10 GB and minutes to build
MAX_TABLE_CELLS = 50_000_000  # montecarlo.csv: about 1 GB of text


def nlp_size(spec: ProblemSpec) -> tuple[int, int]:
    """(states of the NLP per node, variables + constraints), estimated from the file alone,
    before anything is allocated."""
    n, m, l = len(spec.states), len(spec.controls), len(spec.parameters)
    extra = METHODS[spec.desensitize.method].extra_states(n, l)
    limits = [*spec.constraints.path_limits(), *spec.constraints.terminal_limits()]
    if spec.constraints.dispersion or any(limit.margin > 0 for limit in limits):
        extra += n * l  # S = dx/dp of the margins
        if spec.constraints.margin_loop == "closed":
            extra += n * (n + 1) // 2  # and the feedback's Riccati matrix
        if spec.constraints.margin_method == "sigma-points":  # n per parameter, side, k
            extra += n * 2 * l * len({limit.margin for limit in limits if limit.margin > 0})
    nz = n + extra
    t = spec.transcription
    points = t.segments * t.degree
    variables = nz * (points + 1) + m * points
    constraints = nz * points + extra + len(spec.constraints.terminal) + \
        len(spec.constraints.path) * points
    return nz, variables + constraints


def _check_sizes(spec: ProblemSpec, fail) -> None:
    """Refuse, with the estimate, what would exhaust memory before it is allocated."""
    for index, alpha in enumerate(spec.desensitize.alpha):
        if alpha > MAX_ALPHA:
            fail(f"desensitize.alpha[{index}]", f"{alpha:g} is above {MAX_ALPHA:g}: there "
                 "alpha * J_c outweighs J beyond what IPOPT's tolerance resolves, and the "
                 "solution no longer depends on J (scale the weights instead)")
    nz, size = nlp_size(spec)
    if size > MAX_NLP_SIZE:
        t = spec.transcription
        paths = len(spec.constraints.path)
        fail("transcription", f"the NLP would have about {size:,} variables and constraints "
             f"({nz:,} states per node, {t.segments} segments x degree {t.degree}"
             f"{f', {paths} path constraints' if paths else ''}), more than the "
             f"{MAX_NLP_SIZE:,} cdoc builds; use fewer segments, a lower degree or fewer "
             "constraints")
    cells = spec.montecarlo.samples * len(set(spec.desensitize.alpha)) * \
        (4 + len(spec.parameters) + len(spec.states))
    if cells > MAX_TABLE_CELLS:
        fail("montecarlo.samples", f"{spec.montecarlo.samples:,} draws x "
             f"{len(set(spec.desensitize.alpha))} alpha make a montecarlo.csv of about "
             f"{cells:,} cells, more than {MAX_TABLE_CELLS:,}; use fewer draws or alphas")


def _check_span(fail, path: str, t0: float, t1: float) -> None:
    """t1 - t0 finite and resolvable: a mesh of it has distinct breakpoints."""
    span = t1 - t0
    if not math.isfinite(span):
        fail(path, f"the horizon {t1:g} - ({t0:g}) overflows to {span}; shift time.initial "
             "and the final time towards 0")
    if span < 1e-9 * max(abs(t0), abs(t1)):
        fail(path, f"the horizon {t1:g} - ({t0:g}) = {span:g} is below the resolution of "
             "times of that size (1e-9 of them); shift time.initial towards 0")


def _check_time(time: TimeSpec, fail) -> None:
    t0 = time.initial
    final = time.free_final
    if final is None:
        if time.final_guess <= t0:
            fail("time.final", f"must be greater than time.initial ({t0})")
        _check_span(fail, "time.final", t0, time.final_guess)
        if time.stop is not None:
            fail("time.stop", "a stopping condition needs a free final time (time.final: "
                 "{guess: ..., lower: ..., upper: ...})")
        return
    for key in ("guess", "lower", "upper"):
        value = getattr(final, key)
        if value is not None and value <= t0:
            fail(f"time.final.{key}", f"must be greater than time.initial ({t0})")
        if value is not None and math.isfinite(value):
            _check_span(fail, f"time.final.{key}", t0, value)
    _check_bounds(fail, "time.final", final.lower, final.upper)
    if not _within(final.guess, final.lower, final.upper):
        fail("time.final.guess", f"{final.guess} lies outside [{final.lower}, {final.upper}]")
    if isinstance(time.stop, float):
        fail("time.stop", "must be an expression in the states, parameters, constants and "
             "t, not a number")


def _within(value, lower, upper) -> bool:
    return (lower is None or value >= lower) and (upper is None or value <= upper)


def _check_bounds(fail, path, lower, upper):
    if lower is not None and upper is not None and lower > upper:
        fail(f"{path}.lower", f"lower bound {lower} exceeds upper bound {upper}")


def _symbols(names) -> dict[str, cs.SX]:
    return {name: cs.SX.sym(name) for name in names}


def _check_expressions(spec: ProblemSpec, fail) -> None:
    """Parse every expression against the names its position allows (a definition
    counts as the names it stands for)."""
    constants = list(spec.constants)
    everything = _symbols([*spec.states, *spec.controls, *spec.parameters, *constants, "t"])
    stands_for: dict[str, set[str]] = {}  # definition -> the declared names it uses
    for name, text in spec.definitions.items():
        try:
            value, used = parse_with_names(text, everything)
        except ExpressionError as error:
            message = str(error)
            if error.undeclared:
                message += " (a definition may use the declared names and the " \
                    "definitions above it)"
            fail(f"definitions.{name}", message)
        everything[name] = cs.SX(value)
        stands_for[name] = set().union(*(stands_for.get(n, {n}) for n in used))

    def scope(names) -> dict:
        """The symbols of `names` and of the definitions that use only them."""
        names = set(names)
        return {name: value for name, value in everything.items()
                if (stands_for[name] <= names if name in stands_for else name in names)}

    terminal = scope([*spec.states, *spec.parameters, *constants, "t"])
    weights = scope([*constants, "t"])

    def parse(path, text, symbols, where=""):
        try:
            return parse_with_names(text, symbols)
        except ExpressionError as error:
            message, name = str(error), error.undeclared
            if name in stands_for:  # defined, with names this position may not use
                message = (f"{name} is defined with "
                           f"{', '.join(sorted(stands_for[name] - set(symbols)))}")
            if name and where:
                message += f" ({where})"
            fail(path, message)

    for name, text in spec.dynamics.items():
        parse(f"dynamics.{name}", text, everything)
    parse("cost.running", spec.cost.running, everything)
    parse("cost.terminal", spec.cost.terminal, terminal,
          "the terminal cost may use states, parameters, constants and t")
    if spec.time.stop is not None:
        parse("time.stop", spec.time.stop, terminal,
              "the stopping condition may use states, parameters, constants and t")
    for name, text in spec.desensitize.weights.items():
        weight, _ = parse(f"desensitize.weights.{name}", text, weights,
                          "a weight may use t and constants only")
        _check_weight(spec, f"desensitize.weights.{name}", cs.SX(weight), weights, fail)
    for index, limit in enumerate(spec.constraints.terminal_limits()):
        path = f"constraints.terminal[{index}]"
        try:
            left, op, right = split_relation(limit.constraint, TERMINAL_RELATIONS)
        except ExpressionError as error:
            fail(path, str(error))
        if op == "==" and limit.margin > 0:
            fail(f"{path}.margin", "a margin needs an inequality (<= or >=): every perturbed "
                 "flight misses an equality")
        parse(path, left, terminal, "terminal constraints may use states, parameters, "
              "constants and t")
        parse(path, right, terminal, "terminal constraints may use states, parameters, "
              "constants and t")
    for index, limit in enumerate(spec.constraints.path_limits()):
        path = f"constraints.path[{index}]"
        try:
            left, op, right = split_relation(limit.constraint, ("<=", ">=", "=="))
        except ExpressionError as error:
            fail(path, str(error))
        if op == "==" and limit.margin > 0:
            fail(f"{path}.margin", "a margin needs an inequality (<= or >=): every perturbed "
                 "flight misses an equality")
        parse(path, left, everything)
        parse(path, right, everything)
    _check_limit_names(spec, fail)
    for state, bound in spec.constraints.dispersion.items():
        if state not in spec.states:
            fail(f"constraints.dispersion.{state}", f"'{state}' is not a state "
                 f"({', '.join(spec.states)})")
        if not bound > 0:
            fail(f"constraints.dispersion.{state}", f"must be > 0, got {bound:g}")


def _check_limit_names(spec: ProblemSpec, fail) -> None:
    """Constraint names: identifiers, each once; a margin or dispersion needs spreads."""
    seen: dict[str, str] = {}
    entries = [(f"constraints.path[{i}]", limit)
               for i, limit in enumerate(spec.constraints.path_limits())]
    entries += [(f"constraints.terminal[{i}]", limit)
                for i, limit in enumerate(spec.constraints.terminal_limits())]
    for path, limit in entries:
        name = str(limit.name)
        if not IDENTIFIER.fullmatch(name):
            fail(f"{path}.name", "a name must be an identifier (letters, digits, _)")
        if name in seen:
            fail(f"{path}.name", f"'{name}' already names {seen[name]}")
        seen[name] = path
        if limit.margin > 0 and not spec.parameters:
            fail(f"{path}.margin", "a margin needs uncertain parameters (none are declared)")
        if limit.margin > 0 and path.startswith("constraints.terminal") and \
                spec.time.stop is not None and spec.constraints.margin_method != "linear":
            fail(f"{path}.margin", "a terminal margin with time.stop needs margin_method "
                 "linear: the sigma points' flights end at the nominal tf, not at their stops")
    if spec.constraints.margin_method == "sigma-points":
        free = [name for name, state in spec.states.items() if state.initial is None]
        if free:
            fail("constraints.margin_method", "sigma-points fly copies of the states from "
                 f"x(t0), which must be fixed: {', '.join(free)} has no initial value")
    if spec.constraints.margin_loop == "closed" and spec.feedback is None:
        fail("constraints.margin_loop", "a closed-loop margin needs the feedback block "
             "(feedback: {law: tvlqr, Q: ..., R: ...})")
    if spec.constraints.dispersion and not spec.parameters:
        fail("constraints.dispersion", "a dispersion needs uncertain parameters (none are "
             "declared)")


def _check_weight(spec: ProblemSpec, path: str, weight: cs.SX, symbols, fail) -> None:
    """w_q(t) finite and >= 0 at 1001 times over the horizon (to the replay limit when tf
    is free; once for a constant): a negative weight rewards sensitivity, and J_s is then
    unbounded below."""
    t = symbols["t"]
    constants = [symbols[name] for name in spec.constants]
    weight = cs.substitute([weight], constants, list(spec.constants.values()))[0]
    varies = cs.depends_on(weight, t)
    time = spec.time
    times = np.linspace(time.initial, time.replay_limit if time.free else time.final_guess,
                        1001 if varies else 1)
    w = np.asarray(cs.Function("w", [t], [weight]).map(times.size)(times)).ravel()
    good = np.isfinite(w) & (w >= 0)
    if good.all():
        return
    worst = int(np.argmin(good))
    at = f" at t = {times[worst]:.6g}" if varies else ""
    fail(path, f"a weight must be a finite number >= 0 (alpha * w * mu^2 is a penalty), "
         f"got {w[worst]:.6g}{at}")


# Fixed columns of the tables that also hold the declared names (sweep, trajectory,
# montecarlo): a declared name must differ from them.
TAKEN_COLUMNS = frozenset({
    "alpha", "t", "sample", "status", "J", "J_s", "sensitivity", "solve_s", "iterations",
    "samples", "message", "penalty", "J_mesh_error", "mu0_mesh_error",
})


def _check_columns(spec: ProblemSpec, fail) -> None:
    """Output columns must be unique: a state called `J` would shadow the cost column, a
    control called `lambda_x` the co-state of x. Linear in the number of names: generated
    names are recognised by their pattern, never listed."""
    states, parameters = set(spec.states), set(spec.parameters)
    augmented = states | parameters

    def split_pair(rest: str, first: set, second: set, separator: str) -> bool:
        return any(rest[:i] in first and rest[i + len(separator):] in second
                   for i in range(len(rest)) if rest.startswith(separator, i))

    def generated(name: str) -> bool:
        return ((name.startswith("lambda_") and name[7:] in states)
                or (name.startswith("mu_") and name[3:] in parameters)
                or (name.startswith("mu0_") and name[4:] in parameters)
                or (name.startswith("mu0_error_") and name[10:] in parameters)
                or (name.endswith("_final") and name[:-6] in states)
                or (name.endswith("_final_std") and name[:-10] in states)
                or (name.startswith("Phi_") and split_pair(name[4:], augmented, augmented, "_"))
                or (name.startswith("d") and split_pair(name[1:], states, parameters, "_d")))

    for group in ("states", "controls", "parameters"):
        for name in getattr(spec, group):
            if name in TAKEN_COLUMNS or generated(name):
                fail(f"{group}.{name}", f"'{name}' clashes with an output column of the same "
                     "name; choose another name")


# -- the command line's changes to a file ---------------------------------------------------

@dataclass
class Overrides:
    """Command-line (or run-configuration) changes to the problem file; None keeps the
    file's value."""

    alpha: list[float] | None = None
    segments: int | None = None
    degree: int | None = None
    samples: int | None = None
    seed: int | None = None
    tolerance: float | None = None
    refine: bool | None = None
    loop: str | None = None  # montecarlo.loop: open, closed or both
    max_seconds: float | None = None
    max_nodes: int | None = None
    scaling: str | None = None  # transcription.scaling: auto or none

    def changes(self) -> dict:
        return {key: value for key, value in self.__dict__.items() if value is not None}


OVERRIDE_PATHS = {
    "alpha": ("desensitize", "alpha"), "segments": ("transcription", "segments"),
    "degree": ("transcription", "degree"), "samples": ("montecarlo", "samples"),
    "seed": ("montecarlo", "seed"), "tolerance": ("transcription", "tolerance"),
    "refine": ("transcription", "refine"), "loop": ("montecarlo", "loop"),
    "max_seconds": ("transcription", "max_seconds"),
    "max_nodes": ("transcription", "max_nodes"),
    "scaling": ("transcription", "scaling"),
}


def resolve(spec: ProblemSpec, overrides: Overrides, source: str,
            blame: Callable[[str], tuple[str, str]] | None = None) -> ProblemSpec:
    """The problem with the overrides applied and validated again. An override that is
    refused is reported where `blame(key)` says it came from: (file, YAML path), by
    default the command line's --<key>."""
    blame = blame or (lambda key: ("command line", f"--{key.replace('_', '-')}"))
    data = spec.model_dump(mode="python")
    changes = overrides.changes()
    for key, value in changes.items():
        section, name = OVERRIDE_PATHS[key]
        data[section][name] = value
    try:
        resolved = ProblemSpec.model_validate(data)
    except ValidationError as error:
        first = first_error(error)
        location = tuple(first["loc"])
        key = next((key for key, path in OVERRIDE_PATHS.items()
                    if location[:2] == path and key in changes), None)
        where = blame(key) if key else (source, ".".join(map(str, location)))
        raise InputError(*where, error_message(first)) from None
    check_semantics(resolved, source)
    return resolved


def method_variant(spec: ProblemSpec, method: str) -> ProblemSpec:
    """The problem with another desensitization method; keys the method does not take are
    dropped (set to their unused defaults)."""
    data = spec.model_dump(mode="python")
    desensitize = data["desensitize"]
    desensitize["method"] = method
    for key, unused in KEY_DEFAULTS.items():
        if key not in METHODS[method].keys:
            desensitize[key] = dict(unused) if isinstance(unused, dict) else unused
    return ProblemSpec.model_validate(data)
