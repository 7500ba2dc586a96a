"""The control laws a problem file can name (`montecarlo.law`): a registry that needs no
CasADi (the schema reads it). An entry names its factory, `factory(signal, settings)` ->
`_numerics.control_law.ControlLaw` with the file's `montecarlo` block as settings, by
module and name, imported when first applied; `title` says what it applies."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .registry import add, imported


@dataclass(frozen=True)
class Law:
    """One control law of the registry."""

    name: str  # montecarlo.law
    title: str
    source: str | Callable[..., Any]  # "package.module:factory", or the factory

    def make(self, signal: Any, settings: Any) -> Any:
        """The law applied to the solved control `signal`."""
        factory = imported(self.source) if isinstance(self.source, str) else self.source
        return factory(signal, settings)


LAWS: dict[str, Law] = {law.name: law for law in (
    Law("open", "the solved control as it is (open loop)",
        "cdoc_cli._numerics.control_law:open_loop"),
    Law("hold", "the solved control sampled at montecarlo.hold_samples equal steps and held "
        "(zero-order hold)", "cdoc_cli._numerics.control_law:held"),
)}


def register(law: Law) -> Law:
    """Add a law to the registry (a file already validated keeps its law)."""
    return add(LAWS, law.name, law, "law")
