"""Multi-phase problem files (`phases:` and `links:`, docs/phases.md): each phase read as
a single-phase problem of its own, validated by the same schema and checks.

A phased file is a problem file whose `phases` list splits the horizon at join times,
fixed or free: each phase gives its `time.final` (free: a free join, whose next phase then
starts at a free time in the same bounds, or the last phase's free tf) and whatever it
changes of the file (its controls, dynamics, running cost, path constraints, the bounds
and guesses of states, its transcription); everything else (states, parameters,
constants, definitions, the terminal cost and constraints, desensitize, montecarlo,
solver) is shared. Phase k is then the file on [t_k-1, t_k], with x(t0) fixed only in the
first phase, x(tf), the terminal cost and the terminal constraints only in the last, and
the guess of a state over the whole horizon cut at the joins. `links` (one per join,
default continuity) may give jumps `x+ = g(x-, p)` of some states.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any, NoReturn

from pydantic import Field, ValidationError

from ..errors import InputError
from .spec import (
    NAME_PATTERN,
    ConstraintsSpec,
    ControlSpec,
    CostSpec,
    DesensitizeSpec,
    Expression,
    FeedbackSpec,
    FinalTime,
    Guess,
    LimitSpec,
    MonteCarloSpec,
    Number,
    ParameterSpec,
    ProblemSpec,
    SolverSpec,
    StateSpec,
    TranscriptionSpec,
    _Strict,
    error_message,
    first_error,
    parse_spec,
    yaml_path,
)

PHASE_KEYS = {"name", "time", "controls", "dynamics", "cost", "constraints", "states",
              "transcription"}
PHASE_STATE_KEYS = {"lower", "upper", "guess", "scale"}
MAX_PHASES = 20


class DurationSpec(_Strict):
    lower: Number = Field(default=0.0, ge=0.0, description="The shortest the phase may be.")
    upper: Number | None = Field(default=None, gt=0.0, description="The longest (default: "
                                 "no bound).")


class PhaseTimeSpec(_Strict):
    final: FinalTime = Field(description="Where the phase ends: a number (fixed), or "
                             "{guess, lower, upper} (free: a free join, or a free tf).")
    duration: DurationSpec | None = Field(default=None, description="Bounds on the "
                                          "phase's length, its end minus its start (with "
                                          "a free start or end).")
    stop: Expression | None = Field(default=None, description="With a free end: the phase "
                                    "ends where this expression of the states, parameters "
                                    "and t reaches zero (an event join, or the stop of a "
                                    "free tf); a perturbed replay stages at its own zero.")


class PhaseStateSpec(_Strict):
    lower: Number | None = Field(default=None, description="Lower bound in this phase.")
    upper: Number | None = Field(default=None, description="Upper bound in this phase.")
    guess: Guess | None = Field(default=None, description="Guess in this phase: a number, "
                                "or [start, end] linear over the phase.")
    scale: Number | None = Field(default=None, description="The state's size in this "
                                 "phase's NLP (default: automatic).")


class PhaseCostSpec(_Strict):
    running: Expression = Field(default=0.0, description="The running cost L in this phase.")


class PhaseConstraintsSpec(_Strict):
    path: list[str | LimitSpec] = Field(default_factory=list, description="Path "
                                        "inequalities in this phase.")


class PhaseSpec(_Strict):
    name: str | None = Field(default=None, pattern=NAME_PATTERN, max_length=64,
                             description="Names the phase (default phase1, phase2, ...).")
    time: PhaseTimeSpec = Field(description="Where the phase ends; it starts where the one "
                                "before ends.")
    controls: dict[str, ControlSpec] | None = Field(default=None, description="The "
                                                    "phase's controls (default: the file's).")
    dynamics: dict[str, Expression] | None = Field(default=None, description="x' = f in "
                                                   "this phase (default: the file's).")
    cost: PhaseCostSpec | None = Field(default=None, description="The running cost in this "
                                       "phase (the terminal cost is the last phase's).")
    constraints: PhaseConstraintsSpec | None = Field(default=None, description="Path "
                                                     "constraints in this phase.")
    states: dict[str, PhaseStateSpec] | None = Field(default=None, description="Bounds, "
                                                     "guesses and scales in this phase.")
    transcription: TranscriptionSpec | None = Field(default=None, description="This "
                                                    "phase's mesh (over the file's).")


class LinkSpec(_Strict):
    jump: dict[str, Expression] = Field(default_factory=dict, description="x+ of the states "
                                        "that jump at the join, from the states before it "
                                        "and the parameters; the others are continuous.")


class PhasedTimeSpec(_Strict):
    initial: Number = Field(default=0.0, description="t0, where the first phase starts.")


class PhasedFileSpec(_Strict):
    """A multi-phase problem file (docs/phases.md): what the JSON Schema shows of it and
    the first check of its shape; each phase is then validated as a ProblemSpec."""

    format: int = Field(default=1, ge=1, le=1, description="The format version: 1.")
    name: str = Field(pattern=NAME_PATTERN, max_length=64, description="Names the results "
                      "folder.")
    title: str | None = Field(default=None, max_length=2000, description="Free text for "
                              "plot titles.")
    time: PhasedTimeSpec = Field(default_factory=PhasedTimeSpec, description="The start; "
                                 "each phase gives its end.")
    states: dict[str, StateSpec] = Field(min_length=1, description="The states, shared by "
                                         "every phase.")
    controls: dict[str, ControlSpec] | None = Field(default=None, description="The "
                                                    "controls of the phases that give none.")
    parameters: dict[str, ParameterSpec] = Field(min_length=1, description="The uncertain "
                                                 "parameters, shared.")
    constants: dict[str, Number] = Field(default_factory=dict, description="Named numbers.")
    definitions: dict[str, Expression] = Field(default_factory=dict, description="Named "
                                               "expressions, in order.")
    dynamics: dict[str, Expression] | None = Field(default=None, description="x' = f of the "
                                                   "phases that give none.")
    cost: CostSpec = Field(default_factory=CostSpec, description="phi at the end of the "
                           "last phase; the running cost of the phases that give none.")
    constraints: ConstraintsSpec = Field(default_factory=ConstraintsSpec, description="Path "
                                         "constraints of the phases that give none; terminal "
                                         "ones at the end of the last phase.")
    desensitize: DesensitizeSpec = Field(default_factory=DesensitizeSpec, description="The "
                                         "penalty and the alpha sweep, over every phase.")
    montecarlo: MonteCarloSpec = Field(default_factory=MonteCarloSpec, description="The "
                                       "draws, replayed through every phase.")
    transcription: TranscriptionSpec = Field(default_factory=TranscriptionSpec,
                                             description="Every phase's mesh and refinement, "
                                             "unless a phase changes it.")
    solver: SolverSpec = Field(default_factory=SolverSpec, description="IPOPT's settings.")
    feedback: FeedbackSpec | None = Field(default=None, description="The tracking law of "
                                          "closed-loop replays, phase by phase.")
    phases: list[PhaseSpec] = Field(min_length=1, max_length=MAX_PHASES, description="The "
                                    "phases in time order (docs/phases.md).")
    links: list[LinkSpec | None] = Field(default_factory=list, description="One per join: "
                                         "its jumps (default: continuity).")


@dataclass(frozen=True)
class Link:
    """The join after a phase: the states that jump, as expressions of the states before
    it and the parameters (the others are continuous)."""

    jump: dict[str, str]


@dataclass(frozen=True)
class PhasedSpec:
    """A multi-phase problem: one single-phase spec per phase and the links between."""

    name: str
    phases: list[ProblemSpec]
    phase_names: list[str]
    links: list[Link]
    source: str
    # per phase, the bounds of its start where it follows a free join (else None)
    starts: list[tuple[float, float] | None]
    # per phase, (lower, upper) of its duration where the file bounds it (else None)
    durations: list[tuple[float, float] | None] = field(default_factory=list)

    @property
    def first(self) -> ProblemSpec:
        return self.phases[0]

    @property
    def alphas(self) -> list[float]:
        return self.first.alphas

    @property
    def display_title(self) -> str:
        return self.first.display_title

    @property
    def parameters(self) -> dict:
        return self.first.parameters

    @property
    def joins(self) -> list[float]:
        return [float(spec.time.final_guess) for spec in self.phases[:-1]]


def is_phased(data: Any) -> bool:
    return isinstance(data, dict) and "phases" in data


def _fail(source: str, path: str, message: str) -> NoReturn:
    raise InputError(source, path, message)


def parse_phased(data: dict, source: str) -> PhasedSpec:
    """Validate a phased file: its shape (PhasedFileSpec), its `phases` and `links`, then
    each phase as a problem."""
    try:
        PhasedFileSpec.model_validate(data)
    except ValidationError as error:
        first = first_error(error)
        raise InputError(source, yaml_path(first["loc"]),
                         error_message(first, PhasedFileSpec)) from None
    phases, links = data.get("phases"), data.get("links", [])
    if not isinstance(phases, list) or not 1 <= len(phases) <= MAX_PHASES:
        _fail(source, "phases", f"expected a list of 1 to {MAX_PHASES} phases")
    if not isinstance(links, list) or len(links) > len(phases) - 1:
        _fail(source, "links", f"expected a list of at most {len(phases) - 1} links, one per "
              "join between consecutive phases")
    names = []
    for k, phase in enumerate(phases):
        where = f"phases[{k}]"
        if not isinstance(phase, dict):
            _fail(source, where, "expected a mapping (name, time, and what the phase changes)")
        unknown = sorted(set(phase) - PHASE_KEYS)
        if unknown:
            _fail(source, f"{where}.{unknown[0]}", "not a phase key; a phase may give "
                  + ", ".join(sorted(PHASE_KEYS)))
        name = phase.get("name", f"phase{k + 1}")
        if not isinstance(name, str) or not name:
            _fail(source, f"{where}.name", "expected a name")
        if name in names:
            _fail(source, f"{where}.name", f"{name!r} names another phase too")
        names.append(name)
        time = phase.get("time")
        if not isinstance(time, dict) or "final" not in time or \
                set(time) - {"final", "stop", "duration"}:
            _fail(source, f"{where}.time", "expected {final: ...}, an optional stop and "
                  "duration: the "
                  "phase ends at a fixed or a free time; a phase starts where the one "
                  "before ends")
    top_time = data.get("time", {"initial": 0.0})
    if not isinstance(top_time, dict) or set(top_time) - {"initial"}:
        _fail(source, "time", "a phased file gives only time.initial here; each phase gives "
              "its time.final")
    states = data.get("states")
    if not isinstance(states, dict) or not states:
        _fail(source, "states", "expected the states, shared by every phase")
    parsed_links = []
    for j in range(len(phases) - 1):
        link = links[j] if j < len(links) else {}
        where = f"links[{j}]"
        if link is None:
            link = {}
        if not isinstance(link, dict) or set(link) - {"jump"}:
            _fail(source, where, "expected {} (continuity) or {jump: {state: expression}}")
        jump = link.get("jump", {}) or {}
        if not isinstance(jump, dict) or any(s not in states for s in jump):
            bad = next((s for s in jump if s not in states), "") if isinstance(jump, dict) \
                else ""
            _fail(source, f"{where}.jump" + (f".{bad}" if bad else ""),
                  "expected {state: expression of the states and parameters} for states of "
                  "the file")
        parsed_links.append(Link({str(s): str(e) for s, e in jump.items()}))
    specs = []
    base = {key: value for key, value in data.items() if key not in ("phases", "links")}
    start = top_time.get("initial", 0.0)
    ends = [phase["time"]["final"] for phase in phases]
    finals = [e if not isinstance(e, dict) else e.get("guess") for e in ends]
    for k, phase in enumerate(phases):
        merged = _phase_dict(base, phase, k, len(phases), start, ends, finals)
        try:
            specs.append(parse_spec(merged, source))
        except InputError as error:
            raise InputError(source, _phase_path(error.path, phase, k), error.message) \
                from None
        start = finals[k]
    for k, spec in enumerate(specs):
        if spec.desensitize.method != "costate":
            _fail(source, "desensitize.method", f"{spec.desensitize.method} does not work "
                  "across phases yet: multi-phase problems take costate (C-DOC)")
        limits = spec.constraints.path_limits() + spec.constraints.terminal_limits()
        if any(limit.margin for limit in limits):
            _fail(source, "constraints", "margins are not supported across phases yet")
        if specs[-1].feedback is not None and k < len(specs) - 1 and \
                spec.time.stop is not None:
            _fail(source, "feedback", f"a closed loop across a join reached by an event "
                  f"(phases[{k}].time.stop) is not supported yet: its gains are indexed by "
                  "the solved join time")
        if specs[-1].feedback is not None and list(spec.controls) != list(specs[-1].controls):
            _fail(source, "feedback", f"one law tracks every phase, so every phase needs the "
                  f"last one's controls ({', '.join(specs[-1].controls)}); phase "
                  f"{names[k]} has {', '.join(spec.controls)}")
        if list(spec.states) != list(specs[0].states) or \
                list(spec.parameters) != list(specs[0].parameters):
            _fail(source, f"phases[{k}]", "every phase has the file's states and parameters")
    starts: list[tuple[float, float] | None] = [None]
    starts += [(spec.time.final_lower, spec.time.final_upper) if spec.time.free else None
               for spec in specs[:-1]]
    durations = [_duration(source, k, phase, specs, starts) for k, phase in enumerate(phases)]
    return PhasedSpec(name=specs[0].name, phases=specs, phase_names=names,
                      links=parsed_links, source=source, starts=starts, durations=durations)


def _duration(source: str, k: int, phase: dict, specs: list, starts: list
              ) -> tuple[float, float] | None:
    """(lower, upper) of phase k's duration bounds, checked against what its times allow."""
    given = phase["time"].get("duration")
    if given is None:
        return None
    path = f"phases[{k}].time.duration"
    if not isinstance(given, dict):
        _fail(source, path, "expected {lower: ..., upper: ...}")
    lower = float(given.get("lower", 0.0))
    upper = float(given["upper"]) if given.get("upper") is not None else float("inf")
    if lower > upper:
        _fail(source, f"{path}.lower", f"lower bound {lower:g} exceeds upper bound {upper:g}")
    spec = specs[k]
    if not spec.time.free and starts[k] is None:
        _fail(source, path, "both ends of this phase are fixed: its duration is "
              f"{spec.time.final_guess - spec.time.initial:g} already; bound a phase with "
              "a free start or end")
    return lower, upper


def _phase_path(path: str, phase: dict, k: int) -> str:
    """The YAML path of an error in phase k's merged problem: under phases[k] where the
    phase gave that key, the file's own otherwise."""
    head = path.split(".")[0].split("[")[0]
    return f"phases[{k}].{path}" if head in phase else path


def _phase_dict(base: dict, phase: dict, k: int, count: int, start, ends, finals) -> dict:
    """Phase k as a single-phase problem file."""
    merged = copy.deepcopy(base)
    merged["time"] = {"initial": start, "final": copy.deepcopy(ends[k])}
    if isinstance(phase.get("time"), dict) and phase["time"].get("stop") is not None:
        merged["time"]["stop"] = phase["time"]["stop"]
    for key in ("controls", "dynamics"):
        if key in phase:
            merged[key] = copy.deepcopy(phase[key])
    cost = dict(merged.get("cost") or {})
    if isinstance(phase.get("cost"), dict) and "running" in phase["cost"]:
        cost["running"] = phase["cost"]["running"]
    constraints = dict(merged.get("constraints") or {})
    if isinstance(phase.get("constraints"), dict) and "path" in phase["constraints"]:
        constraints["path"] = copy.deepcopy(phase["constraints"]["path"])
    if k < count - 1:  # the terminal cost and constraints belong to the last phase
        cost["terminal"] = 0
        constraints.pop("terminal", None)
        # and so does the feedback block (checked there, the same law in every phase): a
        # free join is held where it was solved, so its phase's gains end there
        merged.pop("feedback", None)
        if isinstance(merged.get("montecarlo"), dict):
            merged["montecarlo"] = {**merged["montecarlo"], "loop": "open"}
    merged["cost"] = cost
    if constraints:
        merged["constraints"] = constraints
    if "transcription" in phase:
        transcription = dict(merged.get("transcription") or {})
        transcription.update(phase["transcription"] or {})
        merged["transcription"] = transcription
    horizon = (base.get("time", {}) or {}).get("initial", 0.0), finals[-1]
    states = {}
    for name, state in (base.get("states") or {}).items():
        state = dict(state or {})
        guess = _horizon_guess(state)
        if k > 0:
            state.pop("initial", None)
        if k < count - 1:
            state.pop("final", None)
        override = (phase.get("states") or {}).get(name)
        if isinstance(override, dict):
            state.update({key: value for key, value in override.items()
                          if key in PHASE_STATE_KEYS})
        if "guess" not in (override or {}):
            state["guess"] = _cut(guess, horizon, start, finals[k])
        states[name] = state
    merged["states"] = states
    return merged


def _horizon_guess(state: dict):
    """The state's guess over the whole horizon (as StateSpec reads it)."""
    if state.get("guess") is not None:
        return state["guess"]
    initial, final = state.get("initial"), state.get("final")
    if initial is not None and final is not None:
        return [initial, final]
    return initial if initial is not None else (final if final is not None else 0.0)


def _cut(guess, horizon, start, end):
    """A whole-horizon guess ([a, b] linear in time, or a number) on [start, end]."""
    if not isinstance(guess, (list, tuple)) or len(guess) != 2:
        return guess
    try:
        a, b = float(guess[0]), float(guess[1])
        t0, tf, s, e = (float(v) for v in (*horizon, start, end))
    except (TypeError, ValueError):
        return guess
    at = (lambda t: a + (b - a) * (t - t0) / (tf - t0)) if tf != t0 else (lambda t: a)
    return [at(s), at(e)]


def with_overrides(data: dict, changes: dict) -> dict:
    """The phased file with the command line's changes (Overrides.changes()): the
    transcription's apply to every phase, the rest to the shared keys."""
    data = copy.deepcopy(data)
    sections = {"alpha": ("desensitize", "alpha"), "samples": ("montecarlo", "samples"),
                "seed": ("montecarlo", "seed"), "loop": ("montecarlo", "loop")}
    transcription = {"segments": "segments", "degree": "degree", "tolerance": "tolerance",
                     "refine": "refine", "max_seconds": "max_seconds",
                     "max_nodes": "max_nodes", "scaling": "scaling"}
    for key, value in changes.items():
        if key in sections:
            section, name = sections[key]
            block = data.get(section)
            data[section] = {**(block if isinstance(block, dict) else {}), name: value}
        elif key in transcription:
            for holder in [data, *[p for p in data.get("phases") or []
                                   if isinstance(p, dict)]]:
                if holder is data or "transcription" in holder:
                    block = holder.get("transcription")
                    holder["transcription"] = {**(block if isinstance(block, dict) else {}),
                                               transcription[key]: value}
        else:
            flag = f"--{key.replace('_', '-')}"
            raise InputError("command line", flag, "not available for a multi-phase "
                             "problem yet")
    return data
