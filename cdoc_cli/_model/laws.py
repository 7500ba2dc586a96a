"""The control laws a problem file can name (`montecarlo.law`): a registry that needs no
CasADi (the schema reads it). An entry names its factory, `factory(signal, settings)` ->
`_numerics.control_law.ControlLaw` with the file's `montecarlo` block as settings, by
module and name, imported when first applied; `title` says what it applies."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Law:
    """One control law of the registry."""

    name: str  # montecarlo.law
    title: str
    source: str | Callable[..., Any]  # "package.module:factory", or the factory

    def make(self, signal: Any, settings: Any) -> Any:
        """The law applied to the solved control `signal`."""
        factory = self.source
        if isinstance(factory, str):
            module, _, name = factory.partition(":")
            factory = getattr(importlib.import_module(module), name)
        return factory(signal, settings)


LAWS: dict[str, Law] = {law.name: law for law in (
    Law("open", "the solved control as it is (open loop)",
        "cdoc_cli._numerics.control_law:open_loop"),
    Law("hold", "the solved control sampled at montecarlo.hold_samples equal steps and held "
        "(zero-order hold)", "cdoc_cli._numerics.control_law:held"),
)}


def register(law: Law) -> Law:
    """Add a law to the registry (a file already validated keeps its law)."""
    if law.name in LAWS:
        raise ValueError(f"a law named {law.name!r} is already registered")
    LAWS[law.name] = law
    return law
