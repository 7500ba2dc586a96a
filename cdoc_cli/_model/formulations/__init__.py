"""The desensitization methods (formulations): a registry that needs no CasADi (the schema
reads it).

One `Method` entry per formulation holds its name, its builder (a module of this package
with `build(problem, settings) -> Desensitized`, imported when first used, or any callable),
the keys it accepts under `desensitize` (the schema refuses them under another method), its
state count, how `show` describes it and how dJ/dp is obtained. A builder module may also
define `show(problem, text) -> ShowText`: its lines of `cdoc show` (`text` writes an
expression in the file's notation); without one, `show` prints the lines every method
shares. A new method is one module (its builder) and one `register(Method(...))`, and
its tests.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..registry import add


@dataclass(frozen=True)
class ShowText:
    """A method's own lines of `cdoc show`, beside those every method shares."""

    penalty: str  # the penalty line
    count: str  # the state-count line
    preamble: tuple[str, ...] = ()  # after the controls (C-DOC's Hamiltonian)
    terminal_title: str = "terminal conditions"  # heading of the conditions at tf


@dataclass(frozen=True)
class Method:
    """One desensitization formulation, as the rest of cdoc sees it."""

    name: str
    builder: str | Callable[..., Any]  # a module of this package (by name), or a callable
    keys: tuple[str, ...]  # keys under `desensitize` it takes besides weights and alpha
    extra_states: Callable[[int, int], int]  # (n, l) -> states the NLP adds to x
    count: str  # its state count as the paper writes it
    title: str  # what its added equations are, for `show`
    dJ_dp: str  # "costates": mu(t0); "replay": central difference of the replayed cost
    free_time: bool = False  # takes a free final time (time.final as a mapping)
    show: Callable[..., ShowText] | None = None  # for a callable builder: its show text

    def build(self, problem, settings: dict | None = None):
        """The desensitized problem (augmented.Desensitized) of `problem`."""
        builder = self.builder
        if isinstance(builder, str):
            builder = importlib.import_module(f"{__name__}.{builder}").build
        return builder(problem, settings or {})

    def show_text(self, problem, text: Callable[[Any], str]) -> ShowText | None:
        """The method's own lines of `cdoc show` for the desensitized `problem`, or None
        where it has none (its builder module defines no `show`)."""
        show = self.show
        if show is None and isinstance(self.builder, str):
            show = getattr(importlib.import_module(f"{__name__}.{self.builder}"), "show", None)
        return None if show is None else show(problem, text)

    @property
    def has_costates(self) -> bool:
        """mu(t0) is dJ/dp (C-DOC), and `cdoc check` applies."""
        return self.dJ_dp == "costates"


@dataclass(frozen=True)
class Key:
    """A key under `desensitize` that some methods take; the schema is made from these."""

    name: str
    kind: str  # "state weights": a number >= 0 per declared state; "flag": true or false
    unused: object  # the value that means "not given" (its default)
    meaning: str


KEYS = (
    Key("state_weights", "state weights", None, "row weights r of the final states (all 1 "
        "when omitted, 0 for a state not named)"),
    Key("perturbation_weights", "state weights", {}, "column weights c for perturbations "
        "of x_s(t) (0 for a state not named)"),
    Key("final_only", "flag", False, "penalise the sensitivities at tf only"),
)
KEY_DEFAULTS = {key.name: key.unused for key in KEYS}

METHODS: dict[str, Method] = {method.name: method for method in (
    Method("costate", "costate", (), lambda n, l: n + l, "2(n + l)",
           "co-state equations (lambda' = -dH/dx, mu' = -dH/dp)", "costates", True),
    Method("sensitivity-matrix", "sensitivity_matrix",
           ("state_weights", "perturbation_weights"), lambda n, l: (n + l) ** 2,
           "(n + l)^2 + n + l",
           "transition matrix Phi(tf, t), backwards: d/dt Phi = -Phi df~/dx~", "replay"),
    Method("sensitivity-function", "sensitivity_function", ("state_weights", "final_only"),
           lambda n, l: n * l, "n + n l",
           "trajectory sensitivities S = dx/dp: S' = f_x S + f_p", "replay"),
    Method("feedback", "feedback", (), lambda n, l: n * (n + 1) // 2 + n * l,
           "n + l + n(n + 1)/2 + n l",
           "TV-LQR Riccati P and closed-loop sensitivity S: -P' = A'P + PA - P B R^-1 B'P "
           "+ Q, S' = (A - B K) S + f_p", "replay"),
)}


def register(method: Method) -> Method:
    """Add a method to the registry (a file already validated keeps its method)."""
    return add(METHODS, method.name, method, "method")
